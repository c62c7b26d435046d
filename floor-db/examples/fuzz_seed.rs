//! Writes a small valid map with every optional section (minor 2: `pcab`, `vidx`, `cell`,
//! `ivfq`, and compressed keypoints `KCOD`) as a seed for the `map_parse` fuzz target.
//!
//! ```sh
//! cargo run -p floor-db --example fuzz_seed -- fuzz/corpus/map_parse/seed-minor2-all-sections
//! ```
#![allow(missing_docs)]

use floor_db::{CompressOptions, Map, MapBuilder, MapImage, Quantization, VoteOptions};
use floor_graph::Camera;
use floor_graph::{Descriptor, Keypoint};

fn main() {
    let out = std::env::args().nth(1).expect("usage: fuzz_seed OUT");
    let camera = Camera::ideal(64, 48, 0.001);
    let mut b = MapBuilder::new(camera, 7, 16, 4, Quantization::SymmetricI8).unwrap();
    for i in 0..4u8 {
        let f = f32::from(i);
        let keypoints: Vec<Keypoint> = (0..3)
            .map(|j| {
                Keypoint::at(
                    3.0 + 9.0 * j as f32 + f,
                    5.0 + 2.0 * f,
                    1.0 - 0.1 * j as f32,
                )
            })
            .collect();
        let descriptors: Vec<Descriptor> = (0..3u8)
            .map(|j| {
                Descriptor(core::array::from_fn(|t| {
                    (t as u8).wrapping_mul(i + j + 1) % 97
                }))
            })
            .collect();
        let embedding = [0.5 - 0.25 * f, 0.1 * f, -0.3, 0.2 * f - 0.4];
        b.add(&MapImage {
            pose: [0.03 * f64::from(i), 0.01 * f64::from(i % 2), 0.2],
            embedding: &embedding,
            keypoints: &keypoints,
            descriptors: &descriptors,
        })
        .unwrap();
    }
    b.vote_index(VoteOptions {
        dims: 4,
        per_image: 2,
        leaf: 2,
    })
    .unwrap();
    b.spatial_cells(0.05).unwrap();
    b.inverted_file(2, 1).unwrap();
    b.compress_keypoints(CompressOptions {
        dims: 4,
        max_keypoints: 2,
        ..CompressOptions::default()
    })
    .unwrap();
    let bytes = b.build().unwrap();
    let map = Map::parse(&bytes).unwrap();
    assert!(map.inverted_file().is_some_and(|f| f.per_list_codes()));
    std::fs::write(&out, &bytes).unwrap();
    eprintln!("{out}: {} bytes", bytes.len());
}
