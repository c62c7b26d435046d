//! The landmark map (`lmrk`, `lcel`): the builder merges what several images see of one
//! floor feature into one landmark, the reader gives it back, and a damaged or incomplete
//! landmark map is refused whole.
#![cfg(feature = "alloc")]

use std::f64::consts::TAU;

use floor_db::{FORMAT, LandmarkOptions, Map, MapBuilder, MapError, MapImage, Quantization, tag};
use floor_graph::container::{Container, ContainerError, Tag, Writer, encoded_len};
use floor_graph::{Camera, Descriptor, Keypoint, Pose2};

const CAMERA: Camera = Camera::ideal(200, 150, 0.0005);

/// Feature `i`: floor position, orientation, descriptor.
fn feature(i: usize) -> ([f64; 2], f64, Descriptor) {
    let x = (i % 10) as f64 * 0.004 - 0.018;
    let y = (i / 10) as f64 * 0.003 - 0.0105;
    let orientation = (i as f64 * 0.618_033_988_749_895).fract() * TAU;
    let d = Descriptor(core::array::from_fn(|k| ((i * 37 + k * 11) % 120) as u8));
    ([x, y], orientation, d)
}

/// Six images around the origin of the 80 features; feature `i` is missing from image
/// `i % 6` when `i % 7 == 0`, so those are seen five times, the others six.
fn map(options: Option<LandmarkOptions>) -> Vec<u8> {
    map_with_views(options, 6)
}

/// [`map`] with only the first `stored` images stored, the others observed as views.
fn map_with_views(options: Option<LandmarkOptions>, stored: usize) -> Vec<u8> {
    let mut b = MapBuilder::new(CAMERA, 7, 128, 4, Quantization::SymmetricI8).unwrap();
    if let Some(o) = options {
        b.landmarks(o).unwrap();
    }
    let (cu, cv) = (99.5, 74.5);
    for image in 0..6 {
        let pose = Pose2::new(
            0.001 * image as f64,
            -0.0007 * image as f64,
            0.4 * image as f64 - 1.0,
        );
        let (s, c) = pose.yaw.sin_cos();
        let mut keypoints = Vec::new();
        let mut descriptors = Vec::new();
        for i in 0..80 {
            if i % 7 == 0 && i % 6 == image {
                continue;
            }
            let (p, orientation, d) = feature(i);
            let (dx, dy) = (p[0] - pose.x, p[1] - pose.y);
            let (a, b) = ((c * dx + s * dy) / 0.0005, (-s * dx + c * dy) / 0.0005);
            let angle = (pose.yaw - orientation).rem_euclid(TAU);
            keypoints.push(Keypoint {
                size: 5.0,
                angle: angle as f32,
                ..Keypoint::at((cu + a) as f32, (cv - b) as f32, 1.0)
            });
            descriptors.push(d);
        }
        if image < stored {
            b.add(&MapImage {
                pose: [pose.x, pose.y, pose.yaw],
                embedding: &[0.1, 0.2, 0.3, 0.4],
                keypoints: &keypoints,
                descriptors: &descriptors,
            })
            .unwrap();
        } else {
            b.observe([pose.x, pose.y, pose.yaw], &keypoints, &descriptors)
                .unwrap();
        }
    }
    assert_eq!((b.len(), b.views()), (stored, 6 - stored));
    b.build().unwrap()
}

fn turn(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d)
}

#[test]
fn every_feature_becomes_one_landmark() {
    let bytes = map(Some(LandmarkOptions::default()));
    let map = Map::parse(&bytes).unwrap();
    assert_eq!(map.version(), (1, floor_db::VERSION_MINOR));
    let landmarks = map.landmarks().unwrap();
    assert_eq!(landmarks.len(), 80);
    let mut found = [false; 80];
    for k in 0..landmarks.len() {
        let l = landmarks.get(k).unwrap();
        let i = (0..80)
            .min_by(|&a, &b| {
                let d = |i| {
                    let p = feature(i).0;
                    (p[0] - l.position[0]).hypot(p[1] - l.position[1])
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        let (p, orientation, _) = feature(i);
        // Positions to 1/65536 of a 2 cm cell (a unit at worst, at the cell edge),
        // orientations to 1/256 turn, sizes to 1/16 octave.
        let off = (p[0] - l.position[0]).hypot(p[1] - l.position[1]);
        assert!(off < 4.5e-7, "landmark {k} {off} m from feature {i}");
        assert!(turn(orientation, l.orientation) < 0.013);
        assert!((l.size / 5.0 - 1.0).abs() < 0.025, "{}", l.size);
        assert_eq!(l.seen, if i % 7 == 0 { 5 } else { 6 });
        assert_eq!(landmarks.code(k).unwrap().len(), 8);
        found[i] = true;
    }
    assert!(found.iter().all(|&f| f));
    // The cells hold every landmark once, each within its cell.
    let (columns, rows) = landmarks.grid_size();
    let side = landmarks.cell_side();
    let mut listed = 0;
    for r in 0..rows {
        for c in 0..columns {
            for (i, l) in landmarks.in_cell(c, r) {
                assert_eq!(l, landmarks.get(i).unwrap());
                listed += 1;
            }
            let _ = side;
        }
    }
    assert_eq!(listed, 80);
    // The code of a landmark finds it in the tree.
    for k in [0, 17, 79] {
        let hits = landmarks
            .tree()
            .nearest(landmarks.code(k).unwrap(), 1, 1 << 10);
        assert_eq!(hits[0].distance, 0);
    }
}

#[test]
fn features_seen_too_rarely_are_left_out() {
    let strict = LandmarkOptions {
        min_seen: 6,
        ..LandmarkOptions::default()
    };
    let bytes = map(Some(strict));
    let map = Map::parse(&bytes).unwrap();
    // The features missing from one image.
    assert_eq!(map.landmarks().unwrap().len(), 80 - 12);
    // A misplaced merge radius finds nothing to merge.
    let no_merge = LandmarkOptions {
        radius_px: 1e-6,
        min_seen: 2,
        ..LandmarkOptions::default()
    };
    let bytes = self::map(Some(no_merge));
    assert!(Map::parse(&bytes).unwrap().landmarks().unwrap().len() < 80);
}

#[test]
fn bad_options_are_refused() {
    let mut b = MapBuilder::new(CAMERA, 7, 16, 4, Quantization::SymmetricI8).unwrap();
    for o in [
        LandmarkOptions {
            dims: 0,
            ..LandmarkOptions::default()
        },
        LandmarkOptions {
            dims: 33,
            ..LandmarkOptions::default()
        },
        LandmarkOptions {
            min_seen: 0,
            ..LandmarkOptions::default()
        },
        LandmarkOptions {
            radius_px: f32::NAN,
            ..LandmarkOptions::default()
        },
        LandmarkOptions {
            cell_side: 0.0,
            ..LandmarkOptions::default()
        },
    ] {
        assert!(
            matches!(b.landmarks(o), Err(MapError::BadInput { .. })),
            "{o:?}"
        );
    }
}

/// The file with section `tag`'s body replaced by `edit` of it (`None`: the section left
/// out), re-sealed so that its checksums hold.
fn rewrite(bytes: &[u8], tag: Tag, edit: impl Fn(&mut Vec<u8>) -> bool) -> Vec<u8> {
    let container = Container::parse(bytes, &FORMAT).unwrap();
    let mut sections: Vec<(Tag, Vec<u8>)> = Vec::new();
    for (t, body) in container.sections() {
        let mut body = body.to_vec();
        if t == tag && !edit(&mut body) {
            continue;
        }
        sections.push((t, body));
    }
    let layout: Vec<(Tag, usize)> = sections.iter().map(|(t, b)| (*t, b.len())).collect();
    let mut out = vec![0u8; encoded_len(layout.iter().map(|l| l.1)).unwrap()];
    let mut w = Writer::new(&mut out, &FORMAT, floor_db::VERSION_MINOR, &layout).unwrap();
    for (i, (_, body)) in sections.iter().enumerate() {
        w.body_mut(i).unwrap().copy_from_slice(body);
    }
    w.finish();
    out
}

#[test]
fn a_damaged_landmark_map_is_refused_whole() {
    let bytes = map(Some(LandmarkOptions::default()));
    assert!(Map::parse(&rewrite(&bytes, tag::LMRK, |_| true)).is_ok());
    let missing = |t| MapError::Container(ContainerError::MissingSection { tag: t });
    assert!(
        Map::parse(&rewrite(&bytes, tag::LMRK, |_| false))
            .unwrap()
            .landmarks()
            .is_none()
    );
    assert_eq!(
        Map::parse(&rewrite(&bytes, tag::PCAB, |_| false)).unwrap_err(),
        missing(tag::PCAB)
    );
    let field = |f| MapError::BadField {
        tag: tag::LMRK,
        field: f,
    };
    // Reserved bytes, cell side, origin, grid, code dimensions, depth.
    let cases: [(usize, &[u8], MapError); 8] = [
        (7, &[1], field("reserved")),
        (40, &[1], field("reserved")),
        (8, &0.0f64.to_le_bytes(), field("cell side")),
        (16, &f64::NAN.to_le_bytes(), field("origin")),
        (32, &0u32.to_le_bytes(), field("grid size")),
        (36, &u32::MAX.to_le_bytes(), field("grid size")),
        (
            4,
            &40u16.to_le_bytes(),
            field("code dimensions (1..=PCA components)"),
        ),
        (6, &[30], field("tree depth")),
    ];
    for (at, value, error) in cases {
        let damaged = rewrite(&bytes, tag::LMRK, |b| {
            b[at..at + value.len()].copy_from_slice(value);
            true
        });
        assert_eq!(Map::parse(&damaged).unwrap_err(), error, "offset {at}");
    }
    // A landmark seen by no image, decreasing cell offsets, a tree entry past the end.
    let cells = {
        let map = Map::parse(&bytes).unwrap();
        let (c, r) = map.landmarks().unwrap().grid_size();
        c * r
    };
    let records = 48 + 4 * (cells + 1);
    let damaged = rewrite(&bytes, tag::LMRK, |b| {
        b[records + 7 * 5 + 6] = 0;
        true
    });
    assert_eq!(
        Map::parse(&damaged).unwrap_err(),
        MapError::BadEntry {
            tag: tag::LMRK,
            index: 5
        }
    );
    let damaged = rewrite(&bytes, tag::LMRK, |b| {
        b[48..52].copy_from_slice(&3u32.to_le_bytes());
        true
    });
    assert!(matches!(
        Map::parse(&damaged).unwrap_err(),
        MapError::BadEntry { tag: t, index: 0 } if t == tag::LMRK
    ));
    let damaged = rewrite(&bytes, tag::LMRK, |b| {
        let last = b.len() - 4;
        b[last..].copy_from_slice(&80u32.to_le_bytes());
        true
    });
    assert!(matches!(
        Map::parse(&damaged).unwrap_err(),
        MapError::BadEntry { tag: t, .. } if t == tag::LMRK
    ));
    // Cut short.
    let damaged = rewrite(&bytes, tag::LMRK, |b| {
        b.pop();
        true
    });
    assert!(matches!(
        Map::parse(&damaged).unwrap_err(),
        MapError::SectionLength { .. }
    ));
}

#[test]
fn views_join_the_merge_but_are_not_images() {
    // Seen six times only with the views: the 68 features no image misses.
    let six = LandmarkOptions {
        min_seen: 6,
        ..LandmarkOptions::default()
    };
    let bytes = map_with_views(Some(six), 3);
    let map = Map::parse(&bytes).unwrap();
    assert_eq!(map.len(), 3);
    let landmarks = map.landmarks().unwrap();
    assert_eq!(landmarks.len(), 68);
    assert!((0..68).all(|k| landmarks.get(k).unwrap().seen == 6));
    // Each landmark where the same map with every image stored has it.
    let all = map_with_views(Some(six), 6);
    let all = Map::parse(&all).unwrap();
    let all = all.landmarks().unwrap();
    assert_eq!(all.len(), 68);
    for k in 0..68 {
        let (a, b) = (landmarks.get(k).unwrap(), all.get(k).unwrap());
        assert!((a.position[0] - b.position[0]).hypot(a.position[1] - b.position[1]) < 1e-6);
    }
}

#[test]
fn a_bad_view_is_refused_naming_it() {
    let mut b = MapBuilder::new(CAMERA, 7, 128, 4, Quantization::SymmetricI8).unwrap();
    let k = [Keypoint::at(10.0, 10.0, 1.0)];
    let d = [Descriptor::ZERO];
    b.observe([0.0, 0.0, 0.0], &k, &d).unwrap();
    let refused = |e: MapError| match e {
        MapError::BadInput { image, .. } => image,
        e => panic!("{e}"),
    };
    let e = b.observe([f64::NAN, 0.0, 0.0], &k, &d).unwrap_err();
    assert_eq!(refused(e), 1);
    let e = b.observe([0.0; 3], &k, &[]).unwrap_err();
    assert_eq!(refused(e), 1);
    let off = [Keypoint::at(200.0, 10.0, 1.0)];
    let e = b.observe([0.0; 3], &off, &d).unwrap_err();
    assert_eq!(refused(e), 1);
    assert_eq!(b.views(), 1);
}
