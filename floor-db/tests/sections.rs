//! The optional sections of minor 1 (PCA basis, descriptor index, spatial cells, inverted
//! file) and compressed keypoints: round trips against brute force, and refusal of damaged
//! sections with valid CRCs (each naming the section).
#![cfg(feature = "alloc")]

use floor_db::{
    CompressOptions, FORMAT, Map, MapBuilder, MapError, MapImage, Quantization, Selection,
    VERSION_MINOR, VoteOptions, tag,
};
use floor_graph::Camera;
use floor_graph::container::{Container, ContainerError, Tag, Writer, encoded_len};
use floor_graph::{Descriptor, Keypoint};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

const CAMERA: Camera = Camera::ideal(404, 304, 0.000_27);

struct Image {
    pose: [f64; 3],
    embedding: Vec<f32>,
    keypoints: Vec<Keypoint>,
    descriptors: Vec<Descriptor>,
}

fn images(rng: &mut TestRng, n: usize, dim: usize, max_kp: usize) -> Vec<Image> {
    (0..n)
        .map(|_| {
            let count = rng.random_range(0..=max_kp);
            Image {
                pose: [
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-3.0..3.0),
                ],
                embedding: (0..dim).map(|_| rng.random_range(-1.0..1.0f32)).collect(),
                keypoints: (0..count)
                    .map(|_| {
                        Keypoint::at(
                            rng.random_range(0.0..=403.0),
                            rng.random_range(0.0..=303.0),
                            rng.random_range(0.0..1.0),
                        )
                    })
                    .collect(),
                descriptors: (0..count)
                    .map(|_| Descriptor(core::array::from_fn(|_| rng.random_range(0..120u8))))
                    .collect(),
            }
        })
        .collect()
}

fn builder(images: &[Image], dim: usize) -> MapBuilder {
    let mut b = MapBuilder::new(CAMERA, 9, 128, dim, Quantization::SymmetricI8).unwrap();
    for im in images {
        b.add(&MapImage {
            pose: im.pose,
            embedding: &im.embedding,
            keypoints: &im.keypoints,
            descriptors: &im.descriptors,
        })
        .unwrap();
    }
    b
}

fn strongest(im: &Image, count: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..im.keypoints.len()).collect();
    order.sort_by(|&a, &b| {
        im.keypoints[b]
            .response
            .total_cmp(&im.keypoints[a].response)
            .then(a.cmp(&b))
    });
    order.truncate(count);
    order
}

#[test]
fn optional_sections_round_trip() {
    let mut runner = TestRunner::new_with_rng(
        Config::with_cases(48),
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    let strategy = (
        1usize..30,
        1usize..=32,
        (1usize..4, 1usize..4),
        1usize..6,
        any::<bool>(),
        any::<u64>(),
    );
    runner
        .run(
            &strategy,
            |(n, vote_dims, (per_image, leaf), lists, compress, seed)| {
                let mut rng =
                    TestRng::from_seed(RngAlgorithm::ChaCha, &seed.to_le_bytes().repeat(4));
                let dim = 8;
                let ims = images(&mut rng, n, dim, 8);
                let mut b = builder(&ims, dim);
                b.vote_index(VoteOptions {
                    dims: vote_dims,
                    per_image,
                    leaf,
                })
                .unwrap();
                b.spatial_cells(0.1).unwrap();
                b.inverted_file(lists, seed).unwrap();
                let code_dims = 1 + (seed as usize % 32);
                if compress {
                    b.compress_keypoints(CompressOptions {
                        dims: code_dims,
                        max_keypoints: 3,
                        selection: Selection::Strongest,
                    })
                    .unwrap();
                }
                let bytes = b.build().unwrap();
                let map = Map::parse(&bytes).unwrap();
                prop_assert_eq!(map.version(), (1, VERSION_MINOR));

                // PCA: orthonormal components.
                let pca = map.pca().unwrap();
                prop_assert_eq!(
                    pca.dims(),
                    vote_dims.max(if compress { code_dims } else { 0 })
                );
                for i in 0..pca.dims() {
                    for j in 0..pca.dims() {
                        let d: f32 = (0..128)
                            .map(|t| pca.component(i, t).unwrap() * pca.component(j, t).unwrap())
                            .sum();
                        let want = if i == j { 1.0 } else { 0.0 };
                        prop_assert!((d - want).abs() < 1e-3, "{} {} {}", i, j, d);
                    }
                }

                // Descriptor index: each image's strongest keypoints, and exact search (every
                // leaf visited) equal to brute force over the entries.
                let index = map.vote_index().unwrap();
                let expected: usize = ims.iter().map(|im| im.keypoints.len().min(per_image)).sum();
                prop_assert_eq!(index.len(), expected);
                let mut per = vec![0usize; n];
                for e in 0..index.len() {
                    per[index.entry(e).unwrap().1 as usize] += 1;
                }
                for (im, &c) in ims.iter().zip(&per) {
                    prop_assert_eq!(c, im.keypoints.len().min(per_image));
                }
                let all_leaves = 1usize << index.depth();
                for _ in 0..5 {
                    let q: Vec<u8> = (0..vote_dims).map(|_| rng.random()).collect();
                    let hits = index.nearest(&q, 4, all_leaves);
                    let mut brute: Vec<u32> = (0..index.len())
                        .map(|e| {
                            let c = index.entry(e).unwrap().0;
                            c.iter()
                                .zip(&q)
                                .map(|(&a, &b)| (i32::from(a) - i32::from(b)).pow(2) as u32)
                                .sum()
                        })
                        .collect();
                    brute.sort_unstable();
                    let got: Vec<u32> = hits.iter().map(|h| h.distance).collect();
                    prop_assert_eq!(&got[..], &brute[..brute.len().min(4)]);
                }

                // Cells: a radius query equals the brute-force filter.
                for _ in 0..5 {
                    let c = [rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6)];
                    let r = rng.random_range(0.0..0.5);
                    let mut got = Vec::new();
                    map.for_each_near(c, r, |i| got.push(i));
                    got.sort_unstable();
                    let want: Vec<u32> = (0..n as u32)
                        .filter(|&i| {
                            let p = ims[i as usize].pose;
                            (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) <= r * r
                        })
                        .collect();
                    prop_assert_eq!(got, want);
                }

                // Inverted file: every image in one list; every list probed = exact search.
                let ivf = map.inverted_file().unwrap();
                let mut seen: Vec<u32> = (0..ivf.lists()).flat_map(|l| ivf.list(l)).collect();
                seen.sort_unstable();
                prop_assert_eq!(seen, (0..n as u32).collect::<Vec<_>>());
                // Every list probed: every image scored by its residual code, so each distance
                // is within the residual quantization of the f32 distance.
                let q: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0..1.0f32)).collect();
                let approx = map.search_ivf(&q, n.min(32), ivf.lists()).unwrap();
                prop_assert_eq!(approx.len(), n.min(32));
                prop_assert!(approx.windows(2).all(|w| w[0].distance <= w[1].distance));
                let half_step = 0.5 * ivf.residual_scale() * (dim as f32).sqrt() + 1e-5;
                for h in &approx {
                    let e = &ims[h.image as usize].embedding;
                    let truth: f32 = e.iter().zip(&q).map(|(a, b)| (a - b) * (a - b)).sum();
                    prop_assert!((h.distance.sqrt() - truth.sqrt()).abs() <= half_step);
                }

                // Keypoints: all with descriptors, or the strongest 3 with codes.
                for (i, im) in ims.iter().enumerate() {
                    let kps = map.keypoints(i).unwrap();
                    if compress {
                        prop_assert_eq!(map.keypoint_code_dims(), Some(code_dims));
                        let keep = strongest(im, 3);
                        prop_assert_eq!(kps.len(), keep.len());
                        for (j, &s) in keep.iter().enumerate() {
                            let [x, y] = kps.position(j).unwrap();
                            prop_assert!((x - im.keypoints[s].x).abs() < 0.01);
                            prop_assert!((y - im.keypoints[s].y).abs() < 0.01);
                            prop_assert_eq!(kps.code(j).unwrap().len(), code_dims);
                            prop_assert!(kps.descriptor(j).is_none());
                        }
                    } else {
                        prop_assert_eq!(kps.len(), im.keypoints.len());
                        prop_assert!(kps.code(0).is_none());
                    }
                }
                Ok(())
            },
        )
        .unwrap();
}

fn full_map() -> Vec<u8> {
    full_map_with(false)
}

/// `full_map`, with the inverted file in minor 1's `ivfl` layout when `minor1`.
fn full_map_with(minor1: bool) -> Vec<u8> {
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let ims = images(&mut rng, 6, 4, 5);
    let mut b = builder(&ims, 4);
    b.vote_index(VoteOptions {
        dims: 4,
        per_image: 2,
        leaf: 2,
    })
    .unwrap();
    b.spatial_cells(0.3).unwrap();
    if minor1 {
        b.inverted_file_global_scale(2, 1).unwrap();
    } else {
        b.inverted_file(2, 1).unwrap();
    }
    b.compress_keypoints(CompressOptions {
        dims: 4,
        max_keypoints: 3,
        ..CompressOptions::default()
    })
    .unwrap();
    b.build().unwrap()
}

/// The file with section `target`'s body replaced by `edit(body)`, CRCs recomputed.
fn rewrite(bytes: &[u8], target: Tag, edit: impl Fn(&mut Vec<u8>)) -> Vec<u8> {
    let c = Container::parse(bytes, &FORMAT).unwrap();
    let bodies: Vec<(Tag, Vec<u8>)> = c
        .sections()
        .map(|(t, b)| {
            let mut b = b.to_vec();
            if t == target {
                edit(&mut b);
            }
            (t, b)
        })
        .collect();
    let layout: Vec<(Tag, usize)> = bodies.iter().map(|(t, b)| (*t, b.len())).collect();
    let mut out = vec![0u8; encoded_len(layout.iter().map(|l| l.1)).unwrap()];
    let mut w = Writer::new(&mut out, &FORMAT, VERSION_MINOR, &layout).unwrap();
    for (i, (_, b)) in bodies.iter().enumerate() {
        w.body_mut(i).unwrap().copy_from_slice(b);
    }
    w.finish();
    out
}

/// A change to one section body.
type Edit = Box<dyn Fn(&mut Vec<u8>)>;

fn names(e: &MapError, t: Tag) -> bool {
    match *e {
        MapError::SectionLength { tag, .. }
        | MapError::BadField { tag, .. }
        | MapError::BadEntry { tag, .. } => tag == t,
        MapError::Container(ContainerError::MissingSection { tag }) => tag == t,
        _ => false,
    }
}

#[test]
fn damaged_optional_sections_are_refused_by_name() {
    let bytes = full_map();
    let map = Map::parse(&bytes).unwrap();
    assert!(map.cells().is_some() && map.inverted_file().is_some());
    assert!(map.inverted_file().unwrap().per_list_codes());
    // The `ivfl` cases are applied to the same map with a minor-1 inverted file.
    let old = full_map_with(true);
    assert!(
        !Map::parse(&old)
            .unwrap()
            .inverted_file()
            .unwrap()
            .per_list_codes()
    );
    let set_u32 =
        |at: usize, v: u32| move |b: &mut Vec<u8>| b[at..at + 4].copy_from_slice(&v.to_le_bytes());
    let cases: Vec<(Tag, Edit)> = vec![
        (
            tag::PCAB,
            Box::new(|b: &mut Vec<u8>| b.truncate(b.len() - 1)),
        ),
        (tag::PCAB, Box::new(|b: &mut Vec<u8>| b[0] = 0)),
        (tag::PCAB, Box::new(|b: &mut Vec<u8>| b[0] = 33)),
        (tag::PCAB, Box::new(set_u32(4, f32::NAN.to_bits()))),
        (tag::PCAB, Box::new(set_u32(20, f32::INFINITY.to_bits()))),
        (tag::VIDX, Box::new(|b: &mut Vec<u8>| b.push(0))),
        (tag::VIDX, Box::new(set_u32(0, 1_000))),
        (tag::VIDX, Box::new(|b: &mut Vec<u8>| b[4] = 5)),
        (tag::VIDX, Box::new(|b: &mut Vec<u8>| b[6] = 30)),
        (tag::VIDX, Box::new(|b: &mut Vec<u8>| b[8] = 4)),
        (
            tag::VIDX,
            Box::new(|b: &mut Vec<u8>| {
                let n = b.len();
                b[n - 4..].copy_from_slice(&6u32.to_le_bytes());
            }),
        ),
        (
            tag::CELL,
            Box::new(|b: &mut Vec<u8>| b.truncate(b.len() - 4)),
        ),
        (
            tag::CELL,
            Box::new(|b: &mut Vec<u8>| b[16..24].copy_from_slice(&(-1.0f64).to_le_bytes())),
        ),
        (tag::CELL, Box::new(set_u32(24, 0))),
        (tag::CELL, Box::new(set_u32(40, 1))),
        (
            tag::CELL,
            Box::new(|b: &mut Vec<u8>| {
                let n = b.len();
                b[n - 4..].copy_from_slice(&99u32.to_le_bytes());
            }),
        ),
        (tag::IVFL, Box::new(set_u32(0, 0))),
        (tag::IVFL, Box::new(set_u32(4, 5))),
        (tag::IVFL, Box::new(set_u32(16, f32::NAN.to_bits()))),
        (
            tag::IVFL,
            Box::new(|b: &mut Vec<u8>| b.pop().map(|_| ()).unwrap_or(())),
        ),
        (tag::IVFL, Box::new(set_u32(8, 0))),
        (tag::IVFL, Box::new(set_u32(12, 1))),
        // The last image index (6 images of 4 residual bytes follow it).
        (
            tag::IVFL,
            Box::new(|b: &mut Vec<u8>| {
                let at = b.len() - 6 * 4 - 4;
                b[at..at + 4].copy_from_slice(&6u32.to_le_bytes());
            }),
        ),
        (tag::IVFQ, Box::new(set_u32(0, 0))),
        (tag::IVFQ, Box::new(set_u32(4, 5))),
        (tag::IVFQ, Box::new(set_u32(8, 1))),
        (tag::IVFQ, Box::new(set_u32(12, 1))),
        (tag::IVFQ, Box::new(set_u32(16, f32::NAN.to_bits()))),
        // 2 lists of 4 values: `lo` starts at 48, the steps at 80.
        (tag::IVFQ, Box::new(set_u32(48, f32::INFINITY.to_bits()))),
        (tag::IVFQ, Box::new(set_u32(80, 0))),
        (tag::IVFQ, Box::new(set_u32(84, (-1.0f32).to_bits()))),
        (
            tag::IVFQ,
            Box::new(|b: &mut Vec<u8>| b.pop().map(|_| ()).unwrap_or(())),
        ),
        // The last image index (6 images of 2 x 4 residual bytes follow it).
        (
            tag::IVFQ,
            Box::new(|b: &mut Vec<u8>| {
                let at = b.len() - 6 * 8 - 4;
                b[at..at + 4].copy_from_slice(&6u32.to_le_bytes());
            }),
        ),
        (tag::KCOD, Box::new(|b: &mut Vec<u8>| b[0] = 0)),
        (tag::KCOD, Box::new(|b: &mut Vec<u8>| b[0] = 9)),
        (tag::KCOD, Box::new(|b: &mut Vec<u8>| b[2] = 1)),
        (
            tag::KCOD,
            Box::new(|b: &mut Vec<u8>| b.truncate(b.len() - 1)),
        ),
    ];
    for (i, (t, edit)) in cases.iter().enumerate() {
        let base = if *t == tag::IVFL { &old } else { &bytes };
        let damaged = rewrite(base, *t, edit);
        let e = Map::parse(&damaged).expect_err("damage must be refused");
        assert!(names(&e, *t), "case {i} ({t}): {e}");
    }
    // Both layouts together are refused.
    let c = Container::parse(&old, &FORMAT).unwrap();
    let ivfl = c.section(tag::IVFL).unwrap().to_vec();
    let both = {
        let mut bodies: Vec<(Tag, Vec<u8>)> = Container::parse(&bytes, &FORMAT)
            .unwrap()
            .sections()
            .map(|(t, b)| (t, b.to_vec()))
            .collect();
        bodies.push((tag::IVFL, ivfl));
        let layout: Vec<(Tag, usize)> = bodies.iter().map(|(t, b)| (*t, b.len())).collect();
        let mut out = vec![0u8; encoded_len(layout.iter().map(|l| l.1)).unwrap()];
        let mut w = Writer::new(&mut out, &FORMAT, VERSION_MINOR, &layout).unwrap();
        for (i, (_, b)) in bodies.iter().enumerate() {
            w.body_mut(i).unwrap().copy_from_slice(b);
        }
        w.finish();
        out
    };
    assert!(names(&Map::parse(&both).unwrap_err(), tag::IVFQ));
    // Every truncation and bit flip of the whole file is refused too.
    for file in [&bytes, &old] {
        for len in 0..file.len() {
            assert!(Map::parse(&file[..len]).is_err());
        }
        for bit in 0..file.len() * 8 {
            let mut d = file.clone();
            d[bit / 8] ^= 1 << (bit % 8);
            assert!(Map::parse(&d).is_err());
        }
    }
}

#[test]
fn a_minor_0_reader_layout_still_parses_and_kcod_needs_the_basis() {
    // A map without the optional sections is the minor-0 layout (only the header minor
    // differs): it parses, and has none of them.
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let ims = images(&mut rng, 3, 4, 4);
    let plain = builder(&ims, 4).build().unwrap();
    let mut minor0 = rewrite(&plain, tag::INFO, |_| {});
    minor0[6..8].copy_from_slice(&0u16.to_le_bytes());
    // The header CRC covers the minor: recompute by rewriting through the Writer at minor 0.
    let c = Container::parse(&plain, &FORMAT).unwrap();
    let layout: Vec<(Tag, usize)> = c.sections().map(|(t, b)| (t, b.len())).collect();
    let mut out = vec![0u8; encoded_len(layout.iter().map(|l| l.1)).unwrap()];
    let mut w = Writer::new(&mut out, &FORMAT, 0, &layout).unwrap();
    for (i, (_, b)) in c.sections().enumerate() {
        w.body_mut(i).unwrap().copy_from_slice(b);
    }
    w.finish();
    let map = Map::parse(&out).unwrap();
    assert_eq!(map.version(), (1, 0));
    assert!(map.pca().is_none() && map.vote_index().is_none());
    assert!(map.cells().is_none() && map.inverted_file().is_none());
    assert!(map.search_ivf(&[0.0; 4], 1, 1).is_err());
    drop(minor0);

    // KCOD without its basis, or next to DESC, is refused.
    let bytes = full_map();
    let c = Container::parse(&bytes, &FORMAT).unwrap();
    let without: Vec<(Tag, Vec<u8>)> = c
        .sections()
        .filter(|(t, _)| *t != tag::PCAB && *t != tag::VIDX)
        .map(|(t, b)| (t, b.to_vec()))
        .collect();
    let layout: Vec<(Tag, usize)> = without.iter().map(|(t, b)| (*t, b.len())).collect();
    let mut out = vec![0u8; encoded_len(layout.iter().map(|l| l.1)).unwrap()];
    let mut w = Writer::new(&mut out, &FORMAT, VERSION_MINOR, &layout).unwrap();
    for (i, (_, b)) in without.iter().enumerate() {
        w.body_mut(i).unwrap().copy_from_slice(b);
    }
    w.finish();
    let e = Map::parse(&out).unwrap_err();
    assert!(names(&e, tag::PCAB), "{e}");
}

#[test]
fn a_minor_1_inverted_file_is_still_read() {
    // `ivfl` (one residual scale, i8 codes) in a file whose header says minor 1.
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let dim = 8;
    let ims = images(&mut rng, 40, dim, 2);
    let mut b = builder(&ims, dim);
    b.inverted_file_global_scale(5, 3).unwrap();
    let current = b.build().unwrap();
    let c = Container::parse(&current, &FORMAT).unwrap();
    let layout: Vec<(Tag, usize)> = c.sections().map(|(t, b)| (t, b.len())).collect();
    let mut old = vec![0u8; encoded_len(layout.iter().map(|l| l.1)).unwrap()];
    let mut w = Writer::new(&mut old, &FORMAT, 1, &layout).unwrap();
    for (i, (_, b)) in c.sections().enumerate() {
        w.body_mut(i).unwrap().copy_from_slice(b);
    }
    w.finish();
    let map = Map::parse(&old).unwrap();
    assert_eq!(map.version(), (1, 1));
    let ivf = map.inverted_file().unwrap();
    assert!(!ivf.per_list_codes());
    for _ in 0..10 {
        let q: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0..1.0f32)).collect();
        let hits = map.search_ivf(&q, 10, ivf.lists()).unwrap();
        assert_eq!(hits.len(), 10);
        let half_step = 0.5 * ivf.residual_scale() * (dim as f32).sqrt() + 1e-5;
        for h in &hits {
            let e = &ims[h.image as usize].embedding;
            let truth: f32 = e.iter().zip(&q).map(|(a, b)| (a - b) * (a - b)).sum();
            assert!((h.distance.sqrt() - truth.sqrt()).abs() <= half_step);
        }
    }
}
