//! Every single-bit flip and every truncation of a small valid map file is refused, and the
//! error names the problem: the damaged section for a flip in a section body, the header for
//! a flip in the header or section table, and the section cut short for a truncation.
#![cfg(feature = "alloc")]

use floor_db::{FORMAT, Map, MapBuilder, MapError, MapImage, Quantization};
use floor_graph::container::{Container, ContainerError, Tag};
use floor_graph::{Camera, Descriptor, Keypoint, Pose2};

/// Three images of three keypoints each, 8-d embeddings: a complete file of about 1.5 KB.
fn small_map() -> Vec<u8> {
    let camera = Camera::ideal(64, 48, 0.001);
    let mut builder = MapBuilder::new(
        camera,
        0x1234_5678_9abc_def0,
        16,
        8,
        Quantization::SymmetricI8,
    )
    .expect("valid builder");
    builder
        .mount(Pose2::new(0.01, 0.0, 0.1))
        .expect("finite mount");
    for i in 0..3u8 {
        let f = f32::from(i);
        let keypoints: Vec<Keypoint> = (0..3)
            .map(|j| Keypoint::at(5.0 + 7.0 * j as f32 + f, 9.0 + f, 1.0))
            .collect();
        let descriptors: Vec<Descriptor> =
            (0..3u8).map(|j| Descriptor([i * 16 + j; 128])).collect();
        let embedding: Vec<f32> = (0..8).map(|k| (k as f32 - 3.5 + f) / 8.0).collect();
        builder
            .add(&MapImage {
                pose: [f64::from(i) * 0.02, 0.01, 0.3 * f64::from(i)],
                embedding: &embedding,
                keypoints: &keypoints,
                descriptors: &descriptors,
            })
            .expect("valid image");
    }
    builder.build().expect("builds")
}

/// `(tag, start, end)` of every section, in file order, and where the section table ends.
fn layout(bytes: &[u8]) -> (Vec<(Tag, usize, usize)>, usize) {
    let container = Container::parse(bytes, &FORMAT).expect("valid container");
    let base = bytes.as_ptr() as usize;
    let sections: Vec<_> = container
        .sections()
        .map(|(tag, body)| {
            let start = body.as_ptr() as usize - base;
            (tag, start, start + body.len())
        })
        .collect();
    let table_end = 16 + 16 * sections.len();
    (sections, table_end)
}

#[test]
fn the_sample_is_valid() {
    let bytes = small_map();
    let map = Map::parse(&bytes).expect("the unchanged file parses");
    assert_eq!(map.len(), 3);
}

#[test]
fn every_bit_flip_is_refused_naming_where() {
    let bytes = small_map();
    let (sections, table_end) = layout(&bytes);
    let mut flipped = bytes.clone();
    for i in 0..bytes.len() {
        for bit in 0..8 {
            flipped[i] ^= 1 << bit;
            let err = Map::parse(&flipped).expect_err("a flipped bit must be refused");
            flipped[i] ^= 1 << bit;
            let MapError::Container(c) = err else {
                panic!("byte {i} bit {bit}: {err:?} is not a damage report");
            };
            if i < table_end {
                assert!(
                    matches!(
                        c,
                        ContainerError::BadMagic { .. }
                            | ContainerError::UnsupportedVersion { .. }
                            | ContainerError::SectionCount { .. }
                            | ContainerError::Truncated { .. }
                            | ContainerError::HeaderCrc
                    ),
                    "byte {i} bit {bit} (header): {c:?}"
                );
            } else {
                let &(tag, ..) = sections
                    .iter()
                    .find(|&&(_, start, end)| (start..end).contains(&i))
                    .expect("sections cover the file after the table");
                assert_eq!(c, ContainerError::SectionCrc { tag }, "byte {i} bit {bit}");
                assert!(err.to_string().contains(&tag.to_string()), "{err}");
            }
        }
    }
}

#[test]
fn every_truncation_is_refused_naming_the_cut_section() {
    let bytes = small_map();
    let (sections, table_end) = layout(&bytes);
    for len in 0..bytes.len() {
        let err = Map::parse(&bytes[..len]).expect_err("a truncated file must be refused");
        let MapError::Container(c) = err else {
            panic!("length {len}: {err:?} is not a damage report");
        };
        if len < table_end {
            assert!(
                matches!(c, ContainerError::Truncated { .. }),
                "length {len}: {c:?}"
            );
        } else {
            let &(tag, ..) = sections
                .iter()
                .find(|&&(_, _, end)| end > len)
                .expect("some section runs past the cut");
            assert_eq!(c, ContainerError::SectionBounds { tag }, "length {len}");
            assert!(err.to_string().contains(&tag.to_string()), "{err}");
        }
    }
}
