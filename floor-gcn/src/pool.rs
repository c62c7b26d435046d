//! Pooling node features into one vector, and the output normalisation.

use floor_graph::math::{exp, sigmoid, tanh};
use floor_graph::wire::values;

use crate::{EMBEDDING_CAPACITY, Output, Pooling, Tensor};

/// Pools the first `d` columns of the first `len` rows into `out[..d]`.
pub(crate) fn pool<const W: usize>(
    rows: &[[f32; W]],
    len: usize,
    d: usize,
    pooling: Pooling,
    attention: Option<Tensor<'_>>,
    out: &mut [f32; EMBEDDING_CAPACITY],
) {
    let rows = rows.get(..len).unwrap_or_default();
    let mut mean = [0.0f32; EMBEDDING_CAPACITY];
    let m = mean.get_mut(..d).unwrap_or_default();
    for row in rows {
        for (s, &v) in m.iter_mut().zip(row) {
            *s += v;
        }
    }
    let inv_len = 1.0 / len.max(1) as f32;
    for s in m.iter_mut() {
        *s *= inv_len;
    }
    let h = out.get_mut(..d).unwrap_or_default();
    match (pooling, attention) {
        (Pooling::Attention, Some(w_att)) => {
            // c = tanh(mean W_att), row-major by input.
            let mut context = [0.0f32; EMBEDDING_CAPACITY];
            let c = context.get_mut(..d).unwrap_or_default();
            for (&mi, w_row) in m.iter().zip(w_att.as_bytes().chunks_exact(d * 4)) {
                for (ci, w) in c.iter_mut().zip(values::<f32>(w_row)) {
                    *ci += mi * w;
                }
            }
            for ci in c.iter_mut() {
                *ci = tanh(*ci);
            }
            h.fill(0.0);
            for row in rows {
                let u = row.get(..d).unwrap_or_default();
                let score: f32 = u.iter().zip(c.iter()).map(|(a, b)| a * b).sum();
                let a = sigmoid(score);
                for (hi, &ui) in h.iter_mut().zip(u) {
                    *hi += a * ui;
                }
            }
        }
        _ => h.copy_from_slice(m),
    }
}

/// Applies the output normalisation to `v` in place.
pub(crate) fn normalise(v: &mut [f32], output: Output) {
    match output {
        Output::Softmax => {
            let max = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let mut sum = 0.0f32;
            for x in v.iter_mut() {
                *x = exp(*x - max);
                sum += *x;
            }
            let inv = 1.0 / sum;
            for x in v.iter_mut() {
                *x *= inv;
            }
        }
        Output::L2 => {
            // Scaled by the largest magnitude first, so the sum of squares cannot overflow.
            let big = v.iter().fold(0.0f32, |m, x| m.max(x.abs()));
            let inv_big = if big > 0.0 { 1.0 / big } else { 0.0 };
            let scaled: f32 = v.iter().map(|x| (x * inv_big) * (x * inv_big)).sum();
            let norm = big * libm::sqrtf(scaled);
            let inv = 1.0 / norm.max(1e-12);
            for x in v.iter_mut() {
                *x *= inv;
            }
        }
        Output::Identity => {}
    }
}
