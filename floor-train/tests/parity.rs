//! The trainer's forward pass gives what `floor_gcn::embed` gives on the exported weights.

mod common;

use floor_gcn::{Activation, ModelConfig, Output, Pooling, Scratch, Weights};
use floor_graph::{EdgeWeight, Graph};
use floor_train::graph::dense_graph;
use floor_train::model::Model;
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

/// Largest difference allowed between the two forward passes (different summation order).
const TOLERANCE: f32 = 1e-5;

fn configs() -> Vec<ModelConfig> {
    let mut out = vec![ModelConfig::paper()];
    for (edge, pooling, output, activation) in [
        (
            EdgeWeight::Gaussian { sigma: 0.1 },
            Pooling::Mean,
            Output::L2,
            Activation::Relu,
        ),
        (
            EdgeWeight::Knn { k: 5, sigma: 0.2 },
            Pooling::Attention,
            Output::L2,
            Activation::Relu,
        ),
        (
            EdgeWeight::Gaussian { sigma: 0.3 },
            Pooling::Mean,
            Output::Softmax,
            Activation::Identity,
        ),
        (
            EdgeWeight::Distance,
            Pooling::Mean,
            Output::Identity,
            Activation::Relu,
        ),
    ] {
        let mut c = ModelConfig::with_widths(&[128, 64, 64, 32]).unwrap();
        c.edge_weight = edge;
        c.pooling = pooling;
        c.output = output;
        c.activation = activation;
        out.push(c);
    }
    out
}

fn check<const N: usize>(keypoints: usize, seed: u64) {
    let f = common::features(keypoints, seed);
    let graph = Graph::<N>::from_features(common::SIZE, &f.keypoints, &f.descriptors).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    for (i, config) in configs().into_iter().enumerate() {
        let mut config = config;
        config.trained_nodes = N as u32;
        let model = Model::init(config, &mut Pcg64::seed_from_u64(seed + i as u64)).unwrap();
        let bytes = model.to_fgcn().unwrap();
        let weights = Weights::parse(&bytes).unwrap();
        let expected = floor_gcn::embed(&weights, graph.view(), &mut scratch).unwrap();
        let g = dense_graph(&f, common::SIZE, N, config.edge_weight, config.input_scale).unwrap();
        let ours = model.forward(&g).embedding;
        assert_eq!(ours.len(), expected.len());
        for (a, b) in ours.iter().zip(expected.as_slice()) {
            assert!(
                (a - b).abs() <= TOLERANCE,
                "config {i}, N = {N}, {keypoints} keypoints: {a} vs {b}"
            );
        }
    }
}

#[test]
fn forward_matches_floor_gcn_full_graph() {
    check::<64>(200, 1);
}

#[test]
fn forward_matches_floor_gcn_padded_graph() {
    check::<32>(20, 2);
}
