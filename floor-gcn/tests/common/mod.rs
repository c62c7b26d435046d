//! Shared test helpers: seeded inputs and a dense f64 textbook reference of the encoder.
#![allow(dead_code)]

use floor_gcn::{Activation, ModelConfig, Output, Pooling, WeightsRepr, init_glorot};
use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

pub const IMAGE: ImageSize = ImageSize::new(808, 608);

pub fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

/// Uniform in [0, 1).
pub fn unit(rng: &mut Pcg64) -> f32 {
    (rng.next_u32() >> 8) as f32 / 16_777_216.0
}

/// `count` keypoints spread over the image with SIFT-like descriptors (about 40 % zeros).
pub fn features(rng: &mut Pcg64, count: usize) -> (Vec<Keypoint>, Vec<Descriptor>) {
    let mut kps = Vec::new();
    let mut descs = Vec::new();
    for _ in 0..count {
        let x = unit(rng) * (IMAGE.width as f32 - 1.0);
        let y = unit(rng) * (IMAGE.height as f32 - 1.0);
        kps.push(Keypoint::at(x, y, unit(rng)));
        let mut d = [0u8; 128];
        for b in &mut d {
            if unit(rng) > 0.4 {
                *b = (rng.next_u32() % 161) as u8;
            }
        }
        descs.push(Descriptor(d));
    }
    (kps, descs)
}

pub fn graph<const N: usize>(rng: &mut Pcg64, count: usize) -> Box<Graph<N>> {
    let (kps, descs) = features(rng, count);
    Box::new(Graph::<N>::from_features(IMAGE, &kps, &descs).unwrap())
}

pub fn config(
    widths: &[usize],
    edge_weight: EdgeWeight,
    pooling: Pooling,
    output: Output,
) -> ModelConfig {
    let mut c = ModelConfig::with_widths(widths).unwrap();
    c.edge_weight = edge_weight;
    c.pooling = pooling;
    c.output = output;
    c
}

/// Glorot weights and random (non-zero) biases.
pub fn tensors(config: &ModelConfig, rng: &mut Pcg64) -> Vec<f32> {
    let mut t = vec![0.0; config.tensor_len().unwrap()];
    init_glorot(config, rng, &mut t).unwrap();
    for l in 0..config.layers() {
        for v in &mut t[config.bias_range(l).unwrap()] {
            *v = (unit(rng) - 0.5) * 0.2;
        }
    }
    t
}

pub fn file(config: ModelConfig, tensors: &[f32]) -> Vec<u8> {
    let repr = WeightsRepr::new(config, tensors);
    let mut buf = vec![0u8; repr.buffer_len().unwrap()];
    assert_eq!(repr.emit(&mut buf), Ok(buf.len()));
    buf
}

/// Dense `Â = D^-1/2 (A + I) D^-1/2` in f64, straight from the definitions.
pub fn dense_adjacency(kps: &[Keypoint], image: ImageSize, edge: EdgeWeight) -> Vec<Vec<f64>> {
    let n = kps.len();
    let diag = (f64::from(image.width).powi(2) + f64::from(image.height).powi(2)).sqrt();
    let scale = if matches!(edge, EdgeWeight::Distance) {
        1.0
    } else {
        1.0 / diag
    };
    let p: Vec<(f64, f64)> = kps
        .iter()
        .map(|k| (f64::from(k.x) * scale, f64::from(k.y) * scale))
        .collect();
    let d2 = |i: usize, j: usize| (p[i].0 - p[j].0).powi(2) + (p[i].1 - p[j].1).powi(2);
    let radius: Vec<f64> = (0..n)
        .map(|i| match edge {
            EdgeWeight::Knn { k, .. } if usize::from(k) < n - 1 => {
                let mut others: Vec<f64> = (0..n).filter(|&j| j != i).map(|j| d2(i, j)).collect();
                others.sort_by(f64::total_cmp);
                others[usize::from(k) - 1]
            }
            _ => f64::INFINITY,
        })
        .collect();
    let mut a = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..n {
            a[i][j] = if i == j {
                1.0
            } else {
                match edge {
                    EdgeWeight::Distance => d2(i, j).sqrt(),
                    EdgeWeight::Gaussian { sigma } => {
                        (-d2(i, j) / (2.0 * f64::from(sigma).powi(2))).exp()
                    }
                    EdgeWeight::Knn { sigma, .. } => {
                        if d2(i, j) <= radius[i] || d2(i, j) <= radius[j] {
                            (-d2(i, j) / (2.0 * f64::from(sigma).powi(2))).exp()
                        } else {
                            0.0
                        }
                    }
                    _ => unreachable!(),
                }
            };
        }
    }
    let deg: Vec<f64> = a.iter().map(|row| row.iter().sum()).collect();
    for i in 0..n {
        for j in 0..n {
            a[i][j] /= (deg[i] * deg[j]).sqrt();
        }
    }
    a
}

/// The encoder in f64 with textbook loops: node features of the last layer and the embedding.
pub fn reference<const N: usize>(
    config: &ModelConfig,
    tensors: &[f32],
    graph: &Graph<N>,
) -> (Vec<Vec<f64>>, Vec<f64>) {
    let t: Vec<f64> = tensors.iter().map(|&v| f64::from(v)).collect();
    let adj = dense_adjacency(graph.keypoints(), graph.image(), config.edge_weight);
    let n = graph.len();
    let mut h: Vec<Vec<f64>> = graph
        .descriptors()
        .iter()
        .map(|d| {
            d.0.iter()
                .map(|&b| f64::from(b) * f64::from(config.input_scale))
                .collect()
        })
        .collect();
    let widths = config.widths();
    for l in 0..config.layers() {
        let (fi, fo) = (widths[l] as usize, widths[l + 1] as usize);
        let w = &t[config.weight_range(l).unwrap()];
        let b = &t[config.bias_range(l).unwrap()];
        let mut hw = vec![vec![0.0; fo]; n];
        for v in 0..n {
            for o in 0..fo {
                for i in 0..fi {
                    hw[v][o] += h[v][i] * w[i * fo + o];
                }
            }
        }
        let mut next = vec![vec![0.0; fo]; n];
        for v in 0..n {
            for o in 0..fo {
                let mut s = b[o];
                for u in 0..n {
                    s += adj[v][u] * hw[u][o];
                }
                next[v][o] = if l + 1 < config.layers() && config.activation == Activation::Relu {
                    s.max(0.0)
                } else {
                    s
                };
            }
        }
        h = next;
    }
    let d = config.embedding_len();
    let mean: Vec<f64> = (0..d)
        .map(|o| h.iter().map(|r| r[o]).sum::<f64>() / n as f64)
        .collect();
    let mut e = match config.pooling {
        Pooling::Attention => {
            let w = &t[config.attention_range().unwrap()];
            let c: Vec<f64> = (0..d)
                .map(|o| (0..d).map(|i| mean[i] * w[i * d + o]).sum::<f64>().tanh())
                .collect();
            let mut pooled = vec![0.0; d];
            for row in &h {
                let score: f64 = row.iter().zip(&c).map(|(a, b)| a * b).sum();
                let a = 1.0 / (1.0 + (-score).exp());
                for o in 0..d {
                    pooled[o] += a * row[o];
                }
            }
            pooled
        }
        _ => mean,
    };
    match config.output {
        Output::Softmax => {
            let m = e.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let s: f64 = e.iter().map(|v| (v - m).exp()).sum();
            e = e.iter().map(|v| (v - m).exp() / s).collect();
        }
        Output::L2 => {
            let norm = e.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
            e = e.iter().map(|v| v / norm).collect();
        }
        _ => {}
    }
    (h, e)
}

/// Largest absolute difference between `a` and `b`, and the largest magnitude in `b`.
pub fn max_diff(a: impl IntoIterator<Item = f64>, b: &[f64]) -> (f64, f64) {
    let mut diff = 0.0f64;
    let mut mag = 0.0f64;
    let mut count = 0;
    for (x, &y) in a.into_iter().zip(b) {
        diff = diff.max((x - y).abs());
        mag = mag.max(y.abs());
        count += 1;
    }
    assert_eq!(count, b.len(), "length mismatch");
    (diff, mag)
}
