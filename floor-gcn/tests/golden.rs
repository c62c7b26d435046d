//! Parity with PyTorch Geometric `GCNConv` semantics: vectors computed by
//! `tests/data/make_golden.py` (numpy, message passing over an edge list, float64).

use floor_gcn::{ModelConfig, Output, Pooling, Scratch, Weights, WeightsRepr, embed};
use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint};

const GOLDEN: &str = include_str!("data/golden.txt");

/// Largest allowed absolute difference of an embedding value. The golden side is float64 on
/// the same float32 inputs; ours accumulates in f32 (about 1e-7 relative per step) and uses
/// polynomial `exp`/`tanh`/`sigmoid` (within 1e-6), over at most 40 nodes and 128 inputs.
const TOLERANCE: f64 = 1e-5;

#[derive(Default)]
struct Case {
    name: String,
    capacity: usize,
    image: (u32, u32),
    config: Option<ModelConfig>,
    edge: Option<EdgeWeight>,
    pooling: Option<Pooling>,
    output: Option<Output>,
    input_scale: f32,
    widths: Vec<usize>,
    keypoints: Vec<Keypoint>,
    descriptors: Vec<Descriptor>,
    tensors: Vec<f32>,
    embedding: Vec<f64>,
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    let mut case = Case::default();
    for line in GOLDEN.lines().filter(|l| !l.starts_with('#')) {
        let mut words = line.split_whitespace();
        let key = words.next().unwrap();
        let rest: Vec<&str> = words.collect();
        let f32s = |v: &[&str]| -> Vec<f32> { v.iter().map(|s| s.parse().unwrap()).collect() };
        match key {
            "case" => case.name = rest[0].to_string(),
            "capacity" => case.capacity = rest[0].parse().unwrap(),
            "image" => case.image = (rest[0].parse().unwrap(), rest[1].parse().unwrap()),
            "edge" => {
                case.edge = Some(match rest[0] {
                    "distance" => EdgeWeight::Distance,
                    "gaussian" => EdgeWeight::Gaussian {
                        sigma: rest[1].parse().unwrap(),
                    },
                    "knn" => EdgeWeight::Knn {
                        k: rest[1].parse().unwrap(),
                        sigma: rest[2].parse().unwrap(),
                    },
                    other => panic!("unknown edge {other}"),
                })
            }
            "pooling" => {
                case.pooling = Some(match rest[0] {
                    "attention" => Pooling::Attention,
                    "mean" => Pooling::Mean,
                    other => panic!("unknown pooling {other}"),
                })
            }
            "output" => {
                case.output = Some(match rest[0] {
                    "softmax" => Output::Softmax,
                    "l2" => Output::L2,
                    "identity" => Output::Identity,
                    other => panic!("unknown output {other}"),
                })
            }
            "input_scale" => case.input_scale = rest[0].parse().unwrap(),
            "widths" => case.widths = rest.iter().map(|s| s.parse().unwrap()).collect(),
            "keypoints" => {}
            "kp" => {
                let v = f32s(&rest);
                case.keypoints.push(Keypoint::at(v[0], v[1], v[2]));
            }
            "desc" => {
                let mut d = [0u8; 128];
                assert_eq!(rest.len(), 128);
                for (b, s) in d.iter_mut().zip(&rest) {
                    *b = s.parse().unwrap();
                }
                case.descriptors.push(Descriptor(d));
            }
            "tensors" => {
                case.tensors = f32s(&rest[1..]);
                assert_eq!(case.tensors.len(), rest[0].parse::<usize>().unwrap());
            }
            "embedding" => {
                case.embedding = rest[1..].iter().map(|s| s.parse().unwrap()).collect();
                assert_eq!(case.embedding.len(), rest[0].parse::<usize>().unwrap());
            }
            "end" => {
                let mut c = ModelConfig::with_widths(&case.widths).unwrap();
                c.edge_weight = case.edge.unwrap();
                c.pooling = case.pooling.unwrap();
                c.output = case.output.unwrap();
                c.input_scale = case.input_scale;
                case.config = Some(c);
                out.push(std::mem::take(&mut case));
            }
            other => panic!("unknown line {other}"),
        }
    }
    out
}

fn run<const N: usize>(case: &Case) -> Vec<f32> {
    let image = ImageSize::new(case.image.0, case.image.1);
    let graph = Graph::<N>::from_features(image, &case.keypoints, &case.descriptors).unwrap();
    let repr = WeightsRepr::new(case.config.unwrap(), &case.tensors);
    let mut bytes = vec![0u8; repr.buffer_len().unwrap()];
    repr.emit(&mut bytes).unwrap();
    let weights = Weights::parse(&bytes).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    embed(&weights, graph.view(), &mut scratch)
        .unwrap()
        .as_slice()
        .to_vec()
}

#[test]
fn matches_numpy_gcnconv() {
    let cases = cases();
    assert_eq!(cases.len(), 5, "golden file holds five cases");
    let mut worst = 0.0f64;
    for case in &cases {
        let ours = match case.capacity {
            16 => run::<16>(case),
            20 => run::<20>(case),
            24 => run::<24>(case),
            32 => run::<32>(case),
            other => panic!("no instantiation for capacity {other}"),
        };
        assert_eq!(ours.len(), case.embedding.len(), "{}", case.name);
        for (i, (&a, &b)) in ours.iter().zip(&case.embedding).enumerate() {
            let d = (f64::from(a) - b).abs();
            worst = worst.max(d);
            assert!(
                d <= TOLERANCE,
                "{}: value {i} is {a}, numpy says {b} (difference {d:e})",
                case.name
            );
        }
    }
    println!("largest difference from numpy: {worst:e} (tolerance {TOLERANCE:e})");
}
