//! Compressed maps keep the keypoints that overlapping images detect again
//! ([`Selection::Repeatable`]), not the strongest, and refuse a bad radius.
#![cfg(feature = "alloc")]

use floor_db::{CompressOptions, Map, MapBuilder, MapError, MapImage, Quantization, Selection};
use floor_graph::Camera;
use floor_graph::{Descriptor, Keypoint};

const CAMERA: Camera = Camera::ideal(404, 304, 0.000_27);

/// Pixel of world point `p` in the image at `pose` (docs/ARCHITECTURE.md, "Pixels and the
/// ideal camera").
fn pixel(pose: [f64; 3], p: [f64; 2]) -> [f32; 2] {
    let (s, c) = pose[2].sin_cos();
    let (dx, dy) = (p[0] - pose[0], p[1] - pose[1]);
    let (a, b) = (
        (c * dx + s * dy) / CAMERA.metres_per_pixel,
        (-s * dx + c * dy) / CAMERA.metres_per_pixel,
    );
    [(a + 201.5) as f32, (151.5 - b) as f32]
}

fn descriptor(seed: u8) -> Descriptor {
    Descriptor(core::array::from_fn(|i| {
        (u32::from(seed)
            .wrapping_mul(2_654_435_761)
            .wrapping_add(i as u32 * 40_503)
            >> 25) as u8
    }))
}

/// Three overlapping images: four floor points seen by all (weak), four points each that
/// only one image has (strong).
fn builder() -> MapBuilder {
    let poses = [[0.0, 0.0, 0.0], [0.004, 0.002, 0.3], [-0.003, 0.004, -0.5]];
    let shared: Vec<[f64; 2]> = (0..4)
        .map(|k| [0.002 * f64::from(k) - 0.003, 0.001 * f64::from(k) - 0.001])
        .collect();
    let mut b = MapBuilder::new(CAMERA, 1, 16, 2, Quantization::SymmetricI8).unwrap();
    for (i, &pose) in poses.iter().enumerate() {
        let mut keypoints = Vec::new();
        let mut descriptors = Vec::new();
        for (k, &p) in shared.iter().enumerate() {
            let [x, y] = pixel(pose, p);
            keypoints.push(Keypoint::at(x + 0.3, y - 0.2, 0.1 + 0.01 * k as f32));
            descriptors.push(descriptor(k as u8));
        }
        for k in 0..4 {
            let [x, y] = [40.0 + 90.0 * k as f32, 20.0 + 60.0 * i as f32];
            keypoints.push(Keypoint::at(x, y, 1.0 + k as f32));
            descriptors.push(descriptor(100 + 10 * i as u8 + k as u8));
        }
        b.add(&MapImage {
            pose,
            embedding: &[0.5, -0.5],
            keypoints: &keypoints,
            descriptors: &descriptors,
        })
        .unwrap();
    }
    b
}

fn kept(selection: Selection) -> Vec<Vec<[f32; 2]>> {
    let mut b = builder();
    b.compress_keypoints(CompressOptions {
        dims: 4,
        max_keypoints: 4,
        selection,
    })
    .unwrap();
    let bytes = b.build().unwrap();
    let map = Map::parse(&bytes).unwrap();
    (0..map.len())
        .map(|i| {
            let kps = map.keypoints(i).unwrap();
            (0..kps.len()).map(|j| kps.position(j).unwrap()).collect()
        })
        .collect()
}

#[test]
fn repeatable_keeps_what_neighbours_detect_again() {
    let strongest = kept(Selection::Strongest);
    let repeatable = kept(Selection::Repeatable { radius: 1.5 });
    for i in 0..3 {
        // The strongest are the image's own points (x = 40 + 90 k), strongest first.
        let xs: Vec<f32> = strongest[i].iter().map(|p| p[0]).collect();
        let want = [310.0, 220.0, 130.0, 40.0];
        assert!(
            xs.iter().zip(want).all(|(x, w)| (x - w).abs() < 0.01),
            "{xs:?}"
        );
        // The repeatable ones are the shared points, strongest first (ties by response).
        assert_eq!(repeatable[i].len(), 4);
        assert!(
            repeatable[i]
                .iter()
                .all(|p| !want.iter().any(|w| (p[0] - w).abs() < 0.01)),
            "image {i}: {:?}",
            repeatable[i]
        );
    }
}

#[test]
fn a_tiny_radius_finds_no_repeats_and_falls_back_to_response() {
    // The shared points are detected 0.36 px off: a 0.1 px radius sees no repeat, so every
    // score is 0 and the order is the response order.
    assert_eq!(
        kept(Selection::Repeatable { radius: 0.1 }),
        kept(Selection::Strongest)
    );
}

#[test]
fn bad_radius_is_refused() {
    for radius in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let mut b = builder();
        let r = b.compress_keypoints(CompressOptions {
            dims: 4,
            max_keypoints: 4,
            selection: Selection::Repeatable { radius },
        });
        assert!(matches!(r, Err(MapError::BadInput { .. })), "{radius}");
    }
}
