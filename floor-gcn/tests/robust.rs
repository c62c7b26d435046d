//! `embed` never panics: arbitrary graphs and weights give a finite embedding or an error.

mod common;

use common::*;
use floor_gcn::{EmbedError, ModelConfig, Output, Pooling, Scratch, Weights, embed};
use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint};
use proptest::prelude::*;

#[test]
fn layer_wider_than_scratch_is_an_error() {
    let c = config(
        &[128, 8, 12, 4],
        EdgeWeight::Distance,
        Pooling::Mean,
        Output::L2,
    );
    let bytes = file(c, &tensors(&c, &mut rng(1)));
    let w = Weights::parse(&bytes).unwrap();
    let g = graph::<8>(&mut rng(2), 8);
    let mut narrow = Scratch::<8, 10>::new();
    assert_eq!(
        embed(&w, g.view(), &mut narrow),
        Err(EmbedError::LayerTooWide {
            layer: 2,
            width: 12,
            capacity: 10
        })
    );
    assert_eq!(narrow.node_features().len(), 0);
    let mut wide = Scratch::<8, 12>::new();
    assert_eq!(embed(&w, g.view(), &mut wide).unwrap().len(), 4);
    assert_eq!(wide.node_features().len(), 8);
}

#[test]
fn overflow_is_an_error_not_a_wrong_embedding() {
    let c = config(
        &[128, 4, 4, 4],
        EdgeWeight::Gaussian { sigma: 0.1 },
        Pooling::Attention,
        Output::Softmax,
    );
    let t = vec![3e37f32; c.tensor_len().unwrap()];
    let bytes = file(c, &t);
    let w = Weights::parse(&bytes).unwrap();
    let g = graph::<8>(&mut rng(3), 8);
    assert_eq!(
        embed(&w, g.view(), &mut Scratch::<8>::new()),
        Err(EmbedError::NonFinite)
    );
}

#[test]
fn scratch_for_256_nodes_fits_the_budget() {
    let size = core::mem::size_of::<Scratch<256>>();
    println!("size_of::<Scratch<256>>() = {size} bytes");
    assert!(size <= 160 * 1024, "{size} bytes");
    assert!(size >= 2 * 256 * 64 * 4);
}

#[test]
fn identical_nodes_and_zero_descriptors() {
    // All keypoints on one spot, all descriptors zero: degenerate but well defined.
    let kps = [Keypoint::at(5.0, 5.0, 1.0); 6];
    let descs = [Descriptor::ZERO; 6];
    let g = Graph::<8>::from_features(IMAGE, &kps, &descs).unwrap();
    for edge in [
        EdgeWeight::Distance,
        EdgeWeight::Gaussian { sigma: 0.1 },
        EdgeWeight::Knn { k: 2, sigma: 0.1 },
    ] {
        for output in [Output::Softmax, Output::L2, Output::Identity] {
            let c = config(&[128, 64, 32, 16], edge, Pooling::Attention, output);
            let t = tensors(&c, &mut rng(4));
            let bytes = file(c, &t);
            let w = Weights::parse(&bytes).unwrap();
            let e = embed(&w, g.view(), &mut Scratch::<8>::new()).unwrap();
            let (_, expected) = reference(&c, &t, &g);
            for (a, b) in e.as_slice().iter().zip(&expected) {
                assert!((f64::from(*a) - b).abs() < 1e-5, "{edge:?} {output:?}");
            }
        }
    }
}

/// Keypoints (x, y, response), one descriptor, the model, a weight seed and a weight scale.
type Case = (Vec<(f32, f32, f32)>, Vec<u8>, ModelConfig, u64, f32);

fn arbitrary_case() -> impl Strategy<Value = Case> {
    (
        prop::collection::vec((-0.5f32..807.4, -0.5f32..607.4, -1e30f32..1e30), 3..40),
        prop::collection::vec(any::<u8>(), 128),
        0u8..3,
        any::<bool>(),
        0u8..3,
        (1u16..60, 1e-6f32..1e6),
        any::<u64>(),
        prop_oneof![Just(1.0f32), Just(1e-30), Just(1e20), 1e-3f32..10.0],
    )
        .prop_map(
            |(points, desc, out, attention, edge, (k, sigma), seed, magnitude)| {
                let mut c = ModelConfig::with_widths(&[128, 16, 8, 4]).unwrap();
                c.pooling = if attention {
                    Pooling::Attention
                } else {
                    Pooling::Mean
                };
                c.output = [Output::Softmax, Output::L2, Output::Identity][out as usize];
                c.edge_weight = match edge {
                    0 => EdgeWeight::Distance,
                    1 => EdgeWeight::Gaussian { sigma },
                    _ => EdgeWeight::Knn { k, sigma },
                };
                (points, desc, c, seed, magnitude)
            },
        )
}

/// Recomputes every CRC that the (possibly damaged) table lets us find, so that the parser
/// gets past its CRC checks and has to judge the fields themselves (what a fuzzer sees under
/// `cfg(fuzzing)`).
fn reseal(file: &mut [u8]) {
    use crc::{CRC_32_ISCSI, Crc};
    const CRC32C: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);
    let Some(count) = file.get(8..12) else { return };
    let count = (u32::from_le_bytes(count.try_into().unwrap()) as usize).min(32);
    if file.len() < 16 + 16 * count {
        return;
    }
    for i in 0..count {
        let e = 16 + 16 * i;
        let off = u32::from_le_bytes(file[e + 4..e + 8].try_into().unwrap()) as usize;
        let len = u32::from_le_bytes(file[e + 8..e + 12].try_into().unwrap()) as usize;
        if let Some(body) = off.checked_add(len).and_then(|end| file.get(off..end)) {
            let crc = CRC32C.checksum(body);
            file[e + 12..e + 16].copy_from_slice(&crc.to_le_bytes());
        }
    }
    let mut digest = CRC32C.digest();
    digest.update(&file[..12]);
    digest.update(&file[16..16 + 16 * count]);
    let crc = digest.finalize();
    file[12..16].copy_from_slice(&crc.to_le_bytes());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn damaged_but_resealed_files_never_panic(
        edits in prop::collection::vec((0usize..2000, any::<u8>()), 1..6),
        seed in any::<u64>(),
    ) {
        let c = config(&[128, 3, 2], EdgeWeight::Knn { k: 3, sigma: 0.2 }, Pooling::Attention, Output::Softmax);
        let mut bytes = file(c, &tensors(&c, &mut rng(seed)));
        for (at, value) in edits {
            let at = at % bytes.len();
            bytes[at] = value;
        }
        reseal(&mut bytes);
        if let Ok(w) = Weights::parse(&bytes) {
            let g = graph::<16>(&mut rng(seed), 12);
            match embed(&w, g.view(), &mut Scratch::<16, 8>::new()) {
                Ok(e) => prop_assert!(e.as_slice().iter().all(|v| v.is_finite())),
                Err(EmbedError::NonFinite | EmbedError::LayerTooWide { .. }) => {}
                Err(other) => prop_assert!(false, "unexpected error {other}"),
            }
        }
    }

    #[test]
    fn never_panics((points, desc, config, seed, magnitude) in arbitrary_case()) {
        let kps: Vec<Keypoint> = points.iter().map(|&(x, y, r)| Keypoint::at(x, y, r)).collect();
        let descs: Vec<Descriptor> = (0..kps.len())
            .map(|i| {
                let mut d = [0u8; 128];
                d.copy_from_slice(&desc);
                d.rotate_left(i % 128);
                Descriptor(d)
            })
            .collect();
        let g = Graph::<32>::from_features(ImageSize::new(808, 608), &kps, &descs).unwrap();
        let t: Vec<f32> = tensors(&config, &mut rng(seed)).iter().map(|v| v * magnitude).collect();
        let bytes = file(config, &t);
        let w = Weights::parse(&bytes).unwrap();
        match embed(&w, g.view(), &mut Scratch::<32, 16>::new()) {
            Ok(e) => {
                prop_assert_eq!(e.len(), 4);
                prop_assert!(e.as_slice().iter().all(|v| v.is_finite()));
            }
            Err(EmbedError::NonFinite) => {}
            Err(other) => prop_assert!(false, "unexpected error {other}"),
        }
    }
}
