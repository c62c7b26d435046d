//! The optimised encoder against the dense f64 textbook reference in `common`.

mod common;

use common::*;
use floor_gcn::{Output, Pooling, Scratch, Weights, embed};
use floor_graph::EdgeWeight;

/// Largest allowed difference, relative to the largest magnitude (at least 1) of the
/// reference's node features or embedding. f32 sums over up to 256 neighbours and 128 inputs
/// lose about 1e-7 relative per term in the worst case; the polynomial `exp`/`tanh`/`sigmoid`
/// add up to 1e-6 absolute. Observed worst case: 2.7e-7 for node features, 4.9e-7 for
/// embeddings (`cargo test -p floor-gcn --test reference -- --nocapture`).
const NODE_TOLERANCE: f64 = 1e-5;
const EMBEDDING_TOLERANCE: f64 = 1e-5;

const EDGES: [EdgeWeight; 4] = [
    EdgeWeight::Distance,
    EdgeWeight::Gaussian { sigma: 0.1 },
    EdgeWeight::Gaussian { sigma: 0.5 },
    EdgeWeight::Knn { k: 5, sigma: 0.15 },
];
const POOLINGS: [Pooling; 2] = [Pooling::Attention, Pooling::Mean];
const OUTPUTS: [Output; 3] = [Output::Softmax, Output::L2, Output::Identity];

fn check_all<const N: usize>(count: usize, widths: &[usize], seed: u64) {
    let mut rng = rng(seed);
    let graph = graph::<N>(&mut rng, count);
    let mut scratch = Box::new(Scratch::<N>::new());
    for edge in EDGES {
        for pooling in POOLINGS {
            for output in OUTPUTS {
                let config = config(widths, edge, pooling, output);
                let t = tensors(&config, &mut rng);
                let bytes = file(config, &t);
                let weights = Weights::parse(&bytes).unwrap();
                let e = embed(&weights, graph.view(), &mut scratch).unwrap();
                let (nodes, expected) = reference(&config, &t, &graph);
                let what = format!("N={N} len={} {edge:?} {pooling:?} {output:?}", graph.len());

                assert_eq!(scratch.node_features().len(), nodes.len(), "{what}");
                let mut worst = 0.0f64;
                let mut mag = 0.0f64;
                for (ours, theirs) in scratch.node_features().zip(&nodes) {
                    let (d, m) = max_diff(ours.iter().map(|&v| f64::from(v)), theirs);
                    worst = worst.max(d);
                    mag = mag.max(m);
                }
                assert!(
                    worst <= NODE_TOLERANCE * mag.max(1.0),
                    "{what}: node features differ by {worst} (magnitude {mag})"
                );
                let (d, emag) = max_diff(e.as_slice().iter().map(|&v| f64::from(v)), &expected);
                let (node_rel, emb_rel) = (worst / mag.max(1.0), d / emag.max(1.0));
                println!("{what}: node {node_rel:.1e}, embedding {emb_rel:.1e} relative");
                assert!(
                    d <= EMBEDDING_TOLERANCE * emag.max(1.0),
                    "{what}: embedding differs by {d}: {:?} vs {expected:?}",
                    e.as_slice()
                );
            }
        }
    }
}

#[test]
fn default_widths_full_graphs() {
    check_all::<64>(200, &[128, 64, 32, 16], 1);
    check_all::<256>(300, &[128, 64, 32, 16], 2);
}

#[test]
fn padded_graphs() {
    check_all::<3>(3, &[128, 64, 32, 16], 3);
    check_all::<16>(7, &[128, 64, 32, 16], 4);
    check_all::<128>(77, &[128, 64, 32, 16], 5);
}

#[test]
fn other_widths() {
    check_all::<32>(20, &[128, 8], 6);
    check_all::<32>(32, &[128, 48, 40, 24, 20, 12], 7);
    check_all::<32>(25, &[128, 1, 1, 1], 8);
}
