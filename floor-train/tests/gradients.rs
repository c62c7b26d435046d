//! Every hand-written gradient against central finite differences.

mod common;

use floor_gcn::{Activation, ModelConfig, Output, Pooling};
use floor_graph::EdgeWeight;
use floor_train::graph::{DenseGraph, dense_graph};
use floor_train::loss::{contrastive, infonce, triplet};
use floor_train::model::Model;
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

/// Finite-difference step (f32: large enough that rounding does not dominate).
const STEP: f32 = 5e-4;
/// Allowed difference: absolute plus relative to the larger magnitude.
const ABS_TOL: f32 = 1e-3;
const REL_TOL: f32 = 2e-2;

fn objective(model: &Model, g: &DenseGraph, r: &[f32]) -> f32 {
    model
        .forward(g)
        .embedding
        .iter()
        .zip(r)
        .map(|(e, w)| e * w)
        .sum()
}

// The index addresses the tensors, the gradient and the weight ranges at once.
#[allow(clippy::needless_range_loop)]
fn check(config: ModelConfig, seed: u64) {
    let f = common::features(14, seed);
    let g = dense_graph(&f, common::SIZE, 16, config.edge_weight, 1.0 / 128.0).unwrap();
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut model = Model::init(config, &mut rng).unwrap();
    // Larger weights than Glorot's so that every path carries signal.
    for v in model.tensors.iter_mut() {
        *v *= 2.0;
    }
    let d = config.embedding_len();
    let r: Vec<f32> = (0..d)
        .map(|_| (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32 - 0.5)
        .collect();
    let fwd = model.forward(&g);
    let mut grad = vec![0.0; model.tensors.len()];
    model.backward(&g, &fwd, &r, &mut grad);
    let mut checked = 0;
    for idx in 0..model.tensors.len() {
        // Every bias and attention value, every 7th weight.
        let is_weight =
            (0..config.layers()).any(|l| config.weight_range(l).unwrap().contains(&idx));
        if is_weight && idx % 7 != 0 {
            continue;
        }
        let orig = model.tensors[idx];
        model.tensors[idx] = orig + STEP;
        let up = objective(&model, &g, &r);
        model.tensors[idx] = orig - STEP;
        let down = objective(&model, &g, &r);
        model.tensors[idx] = orig;
        let fd = (up - down) / (2.0 * STEP);
        let an = grad[idx];
        assert!(
            (fd - an).abs() <= ABS_TOL + REL_TOL * fd.abs().max(an.abs()),
            "{config:?}: tensor value {idx}: finite difference {fd}, analytic {an}"
        );
        checked += 1;
    }
    assert!(checked > 50);
}

fn config(
    pooling: Pooling,
    output: Output,
    activation: Activation,
    edge: EdgeWeight,
) -> ModelConfig {
    let mut c = ModelConfig::with_widths(&[128, 8, 6, 5]).unwrap();
    c.pooling = pooling;
    c.output = output;
    c.activation = activation;
    c.edge_weight = edge;
    c.input_scale = 1.0 / 128.0;
    c
}

#[test]
fn mean_l2_gaussian() {
    check(
        config(
            Pooling::Mean,
            Output::L2,
            Activation::Relu,
            EdgeWeight::Gaussian { sigma: 0.2 },
        ),
        1,
    );
}

#[test]
fn attention_softmax_distance() {
    check(
        config(
            Pooling::Attention,
            Output::Softmax,
            Activation::Relu,
            EdgeWeight::Distance,
        ),
        2,
    );
}

#[test]
fn attention_l2_knn() {
    check(
        config(
            Pooling::Attention,
            Output::L2,
            Activation::Relu,
            EdgeWeight::Knn { k: 4, sigma: 0.3 },
        ),
        3,
    );
}

#[test]
fn mean_identity_linear() {
    check(
        config(
            Pooling::Mean,
            Output::Identity,
            Activation::Identity,
            EdgeWeight::Gaussian { sigma: 0.1 },
        ),
        4,
    );
}

#[test]
fn contrastive_loss_gradient() {
    let a = [0.3f32, -0.2, 0.5];
    let b = [0.1f32, 0.1, 0.2];
    for similar in [true, false] {
        let (mut ga, mut gb) = ([0.0; 3], [0.0; 3]);
        contrastive(&a, &b, similar, 1.0, 1.0, &mut ga, &mut gb);
        for i in 0..3 {
            let eps = 1e-3;
            let f = |x: &[f32; 3], y: &[f32; 3]| {
                contrastive(x, y, similar, 1.0, 1.0, &mut [0.0; 3], &mut [0.0; 3])
            };
            let (mut up, mut down) = (a, a);
            up[i] += eps;
            down[i] -= eps;
            let fd_a = (f(&up, &b) - f(&down, &b)) / (2.0 * eps);
            let (mut up, mut down) = (b, b);
            up[i] += eps;
            down[i] -= eps;
            let fd_b = (f(&a, &up) - f(&a, &down)) / (2.0 * eps);
            assert!(
                (fd_a - ga[i]).abs() < 1e-3,
                "{similar} a{i}: {fd_a} vs {}",
                ga[i]
            );
            assert!(
                (fd_b - gb[i]).abs() < 1e-3,
                "{similar} b{i}: {fd_b} vs {}",
                gb[i]
            );
        }
    }
    // Beyond the margin a negative costs nothing.
    let (mut ga, mut gb) = ([0.0; 3], [0.0; 3]);
    assert_eq!(contrastive(&a, &b, false, 0.1, 1.0, &mut ga, &mut gb), 0.0);
    assert_eq!(ga, [0.0; 3]);
}

type RankingLoss =
    fn(&[f32], &[f32], &[&[f32]], f32, &mut [f32], &mut [f32], &mut [Vec<f32>]) -> f32;

/// Central differences of a ranking loss in every coordinate of the anchor, the positive and
/// each negative.
fn check_ranking(loss: RankingLoss, param: f32) {
    let a = vec![0.3f32, -0.2, 0.5];
    let p = vec![0.1f32, 0.1, 0.2];
    let negs = [vec![0.25f32, -0.1, 0.45], vec![-0.4f32, 0.3, 0.1]];
    let eval = |a: &[f32], p: &[f32], n: &[Vec<f32>]| {
        let ns: Vec<&[f32]> = n.iter().map(Vec::as_slice).collect();
        let mut gn = vec![vec![0.0; 3]; n.len()];
        loss(a, p, &ns, param, &mut [0.0; 3], &mut [0.0; 3], &mut gn)
    };
    let ns: Vec<&[f32]> = negs.iter().map(Vec::as_slice).collect();
    let (mut ga, mut gp) = ([0.0f32; 3], [0.0f32; 3]);
    let mut gn = vec![vec![0.0f32; 3]; 2];
    let value = loss(&a, &p, &ns, param, &mut ga, &mut gp, &mut gn);
    assert!(value > 0.0);
    let eps = 1e-3;
    let close = |fd: f32, an: f32, what: &str| {
        assert!((fd - an).abs() < 2e-3, "{what}: {fd} vs {an}");
    };
    for i in 0..3 {
        let (mut up, mut down) = (a.clone(), a.clone());
        up[i] += eps;
        down[i] -= eps;
        close(
            (eval(&up, &p, &negs) - eval(&down, &p, &negs)) / (2.0 * eps),
            ga[i],
            "anchor",
        );
        let (mut up, mut down) = (p.clone(), p.clone());
        up[i] += eps;
        down[i] -= eps;
        close(
            (eval(&a, &up, &negs) - eval(&a, &down, &negs)) / (2.0 * eps),
            gp[i],
            "positive",
        );
        for j in 0..2 {
            let (mut up, mut down) = (negs.clone(), negs.clone());
            up[j][i] += eps;
            down[j][i] -= eps;
            close(
                (eval(&a, &p, &up) - eval(&a, &p, &down)) / (2.0 * eps),
                gn[j][i],
                "negative",
            );
        }
    }
}

#[test]
fn triplet_loss_gradient() {
    // Margin 0.3: the first negative violates it, the second does not.
    check_ranking(triplet, 0.3);
}

#[test]
fn infonce_loss_gradient() {
    check_ranking(infonce, 0.2);
}
