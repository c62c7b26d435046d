//! Workloads shared by the criterion bench and the CPU-time bench.
#![allow(dead_code, clippy::unwrap_used)]

use floor_gcn::{ModelConfig, WeightsRepr, init_glorot};
use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint};
use rand_core::RngCore;
use rand_pcg::Pcg64;

pub const IMAGE: ImageSize = ImageSize::new(808, 608);

pub fn unit(rng: &mut Pcg64) -> f32 {
    (rng.next_u32() >> 8) as f32 / 16_777_216.0
}

/// A full graph of `N` random keypoints with sparse-ish SIFT-like descriptors.
pub fn graph<const N: usize>(rng: &mut Pcg64) -> Box<Graph<N>> {
    let kps: Vec<Keypoint> = (0..N)
        .map(|_| Keypoint::at(unit(rng) * 807.0, unit(rng) * 607.0, unit(rng)))
        .collect();
    let descs: Vec<Descriptor> = (0..N)
        .map(|_| {
            let mut d = [0u8; 128];
            for b in &mut d {
                if unit(rng) > 0.4 {
                    *b = (rng.next_u32() % 161) as u8;
                }
            }
            Descriptor(d)
        })
        .collect();
    Box::new(Graph::from_features(IMAGE, &kps, &descs).unwrap())
}

/// A weights file of the paper's widths with Glorot-initialised tensors and edge weight `edge`.
pub fn weights_file(edge: EdgeWeight, rng: &mut Pcg64) -> Vec<u8> {
    let mut config = ModelConfig::paper();
    config.edge_weight = edge;
    let mut t = vec![0.0; config.tensor_len().unwrap()];
    init_glorot(&config, rng, &mut t).unwrap();
    let repr = WeightsRepr::new(config, &t);
    let mut buf = vec![0u8; repr.buffer_len().unwrap()];
    repr.emit(&mut buf).unwrap();
    buf
}
