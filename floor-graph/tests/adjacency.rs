//! `NormalizedAdjacency` against a dense textbook computation in `f64`.
#![allow(clippy::needless_range_loop)] // the reference reads like the formula, index by index

use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint, NormalizedAdjacency};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// Relative tolerance of `f32` kernels against the `f64` reference (sums of up to 512 terms).
const REL_TOL: f64 = 2e-5;

const IMAGE: ImageSize = ImageSize::new(808, 608);

/// Dense `D^-1/2 (A + I) D^-1/2` over the first `n` keypoints, straight from the definition.
fn dense_reference(kps: &[Keypoint], image: ImageSize, weight: EdgeWeight) -> Vec<Vec<f64>> {
    let n = kps.len();
    let diag = (f64::from(image.width).powi(2) + f64::from(image.height).powi(2)).sqrt();
    let dist = |i: usize, j: usize| {
        let dx = f64::from(kps[i].x) - f64::from(kps[j].x);
        let dy = f64::from(kps[i].y) - f64::from(kps[j].y);
        (dx * dx + dy * dy).sqrt()
    };
    let gauss = |d: f64, sigma: f32| (-(d / diag).powi(2) / (2.0 * f64::from(sigma).powi(2))).exp();
    let mut a = vec![vec![0.0f64; n]; n];
    match weight {
        EdgeWeight::Distance => {
            for i in 0..n {
                for j in 0..n {
                    if i != j {
                        a[i][j] = dist(i, j);
                    }
                }
            }
        }
        EdgeWeight::Gaussian { sigma } => {
            for i in 0..n {
                for j in 0..n {
                    if i != j {
                        a[i][j] = gauss(dist(i, j), sigma);
                    }
                }
            }
        }
        EdgeWeight::Knn { k, sigma } => {
            // j is a neighbour of i if fewer than k other nodes are strictly closer to i than j.
            let near = |i: usize, j: usize| {
                let d = dist(i, j);
                (0..n).filter(|&m| m != i && dist(i, m) < d).count() < usize::from(k)
            };
            for i in 0..n {
                for j in 0..n {
                    if i != j && (near(i, j) || near(j, i)) {
                        a[i][j] = gauss(dist(i, j), sigma);
                    }
                }
            }
        }
        _ => unreachable!(),
    }
    for (i, row) in a.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let deg: Vec<f64> = a.iter().map(|row| row.iter().sum()).collect();
    (0..n)
        .map(|i| (0..n).map(|j| a[i][j] / (deg[i] * deg[j]).sqrt()).collect())
        .collect()
}

fn random_keypoints(rng: &mut TestRng, n: usize) -> Vec<Keypoint> {
    (0..n)
        .map(|i| {
            let x = rng.random_range(0.0..807.0f32);
            let y = rng.random_range(0.0..607.0f32);
            Keypoint::at(x, y, 1000.0 - i as f32)
        })
        .collect()
}

fn close(got: f64, want: f64, scale: f64) -> bool {
    (got - want).abs() <= REL_TOL * scale.max(1e-30)
}

fn check_against_reference<const N: usize>(rng: &mut TestRng, n: usize, weight: EdgeWeight) {
    let kps = random_keypoints(rng, n);
    let descs = vec![Descriptor::ZERO; n];
    let graph = Graph::<N>::from_features(IMAGE, &kps, &descs).unwrap();
    assert_eq!(graph.len(), n.min(N));
    // Strongest first equals input order here, as responses decrease.
    let used = &kps[..graph.len()];
    let reference = dense_reference(used, IMAGE, weight);
    let mut buffer = vec![f32::NAN; NormalizedAdjacency::FLOATS_PER_NODE * N];
    let mut adj = NormalizedAdjacency::new(graph.view(), weight, &mut buffer).unwrap();
    let len = graph.len();

    for i in 0..N {
        for j in 0..N {
            let want = if i < len && j < len {
                reference[i][j]
            } else {
                0.0
            };
            let got = f64::from(adj.coefficient(i, j));
            assert!(
                close(got, want, reference[0][0].max(want.abs())),
                "{weight:?} Â[{i}][{j}] {got} vs {want}"
            );
        }
    }

    // Apply to a random feature matrix with padding columns in the stride.
    let (cols, stride) = (5, 7);
    let x: Vec<f32> = (0..N * stride)
        .map(|_| rng.random_range(-1.0..1.0f32))
        .collect();
    let mut y = vec![f32::NAN; N * stride];
    adj.apply(&x, &mut y, cols, stride).unwrap();
    let mut dense = vec![0.0; len * len];
    adj.fill_dense(&mut dense).unwrap();
    let mut y_dense = vec![f32::NAN; N * stride];
    adj.apply_dense(&dense, &x, &mut y_dense, cols, stride)
        .unwrap();
    for i in 0..N {
        for c in 0..cols {
            if i >= len {
                // Rows past the graph are neither read nor written.
                assert!(y[i * stride + c].is_nan() && y_dense[i * stride + c].is_nan());
                continue;
            }
            let want: f64 = (0..len)
                .map(|j| reference[i][j] * f64::from(x[j * stride + c]))
                .sum();
            let scale: f64 = (0..len).map(|j| reference[i][j].abs()).sum();
            for (name, got) in [
                ("apply", y[i * stride + c]),
                ("apply_dense", y_dense[i * stride + c]),
            ] {
                assert!(
                    close(f64::from(got), want, scale),
                    "{weight:?} {name} row {i} col {c}: {got} vs {want}"
                );
            }
        }
    }
}

const WEIGHTS: [EdgeWeight; 5] = [
    EdgeWeight::Distance,
    EdgeWeight::Gaussian { sigma: 0.1 },
    EdgeWeight::Gaussian { sigma: 0.02 },
    EdgeWeight::Knn { k: 8, sigma: 0.1 },
    EdgeWeight::Knn { k: 1, sigma: 0.05 },
];

#[test]
fn full_graphs_match_the_dense_reference() {
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    for weight in WEIGHTS {
        check_against_reference::<64>(&mut rng, 64, weight);
        check_against_reference::<32>(&mut rng, 100, weight);
    }
}

#[test]
fn padded_graphs_match_the_dense_reference() {
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    for weight in WEIGHTS {
        check_against_reference::<64>(&mut rng, 3, weight);
        check_against_reference::<64>(&mut rng, 41, weight);
    }
}

#[test]
fn knn_with_large_k_is_the_gaussian_graph() {
    let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let kps = random_keypoints(&mut rng, 20);
    let graph = Graph::<20>::from_features(IMAGE, &kps, &[Descriptor::ZERO; 20]).unwrap();
    let (mut gb, mut kb) = ([0.0; 160], [0.0; 160]);
    let gauss = EdgeWeight::Gaussian { sigma: 0.1 };
    let g = NormalizedAdjacency::new(graph.view(), gauss, &mut gb).unwrap();
    let knn = EdgeWeight::Knn { k: 19, sigma: 0.1 };
    let k = NormalizedAdjacency::new(graph.view(), knn, &mut kb).unwrap();
    for i in 0..20 {
        for j in 0..20 {
            assert_eq!(g.coefficient(i, j), k.coefficient(i, j));
        }
    }
}

#[test]
fn rows_of_degree_normalised_self_loops() {
    // Two coincident nodes and one far away under the Gaussian: degrees are 2 + tiny, 2 + tiny,
    // 1 + tiny, as gcn_norm gives with self-loops of weight 1.
    let kps = [
        Keypoint::at(0.0, 0.0, 3.0),
        Keypoint::at(0.0, 0.0, 2.0),
        Keypoint::at(807.0, 607.0, 1.0),
    ];
    let graph = Graph::<3>::from_features(IMAGE, &kps, &[Descriptor::ZERO; 3]).unwrap();
    let mut buffer = [0.0; 24];
    let weight = EdgeWeight::Gaussian { sigma: 0.05 };
    let adj = NormalizedAdjacency::new(graph.view(), weight, &mut buffer).unwrap();
    assert!((adj.degree(0) - 2.0).abs() < 1e-6);
    assert!((adj.degree(2) - 1.0).abs() < 1e-6);
    assert!((adj.coefficient(0, 1) - 0.5).abs() < 1e-6);
    assert_eq!(adj.degree(3), 0.0);
}

#[test]
fn bad_parameters_and_buffers_are_refused() {
    use floor_graph::GraphError;
    let kps = [
        Keypoint::at(1.0, 1.0, 3.0),
        Keypoint::at(5.0, 0.0, 2.0),
        Keypoint::at(8.0, 6.0, 1.0),
    ];
    let graph = Graph::<4>::from_features(IMAGE, &kps, &[Descriptor::ZERO; 3]).unwrap();
    for bad in [
        EdgeWeight::Gaussian { sigma: 0.0 },
        EdgeWeight::Gaussian { sigma: f32::NAN },
        EdgeWeight::Gaussian {
            sigma: f32::INFINITY,
        },
        EdgeWeight::Knn { k: 0, sigma: 0.1 },
        EdgeWeight::Knn { k: 3, sigma: -1.0 },
    ] {
        let mut buffer = [0.0; 24];
        assert_eq!(
            NormalizedAdjacency::new(graph.view(), bad, &mut buffer).err(),
            Some(GraphError::BadEdgeWeight)
        );
    }
    let mut short = [0.0; 23];
    assert_eq!(
        NormalizedAdjacency::new(graph.view(), EdgeWeight::Distance, &mut short).err(),
        Some(GraphError::BadMatrix {
            needed: 24,
            given: 23
        })
    );
    let mut buffer = [0.0; 24];
    let mut adj =
        NormalizedAdjacency::new(graph.view(), EdgeWeight::Distance, &mut buffer).unwrap();
    let x = [0.0f32; 16];
    let mut y = [0.0f32; 16];
    assert!(adj.apply(&x, &mut y, 4, 4).is_ok());
    assert_eq!(
        adj.apply(&x[..11], &mut y, 4, 4),
        Err(GraphError::BadMatrix {
            needed: 12,
            given: 11
        })
    );
    assert!(adj.apply(&x, &mut y, 5, 4).is_err());
    assert!(adj.apply(&x, &mut y, 0, 0).is_err());
    assert!(adj.fill_dense(&mut y[..8]).is_err());
}

#[test]
fn selection_equals_a_full_sort() {
    let mut runner = TestRunner::new_with_rng(
        Config::with_cases(256),
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    // Responses from a small set so that ties are common.
    let strategy = prop::collection::vec((0.0f32..807.0, 0.0f32..607.0, 0u8..6), 3..200);
    runner
        .run(&strategy, |points| {
            let kps: Vec<Keypoint> = points
                .iter()
                .map(|&(x, y, r)| Keypoint::at(x, y, f32::from(r)))
                .collect();
            let descs = vec![Descriptor::ZERO; kps.len()];
            let graph = Graph::<16>::from_features(IMAGE, &kps, &descs).unwrap();
            let mut order: Vec<u32> = (0..kps.len() as u32).collect();
            order.sort_by(|&a, &b| {
                kps[b as usize]
                    .response
                    .total_cmp(&kps[a as usize].response)
                    .then(a.cmp(&b))
            });
            order.truncate(16);
            prop_assert_eq!(graph.source_indices(), &order[..]);
            for (kp, &src) in graph.keypoints().iter().zip(graph.source_indices()) {
                prop_assert_eq!(*kp, kps[src as usize]);
            }
            Ok(())
        })
        .unwrap();
}
