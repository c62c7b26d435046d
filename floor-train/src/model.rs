//! The encoder on dense matrices: the forward pass of `floor_gcn::embed`, and its gradient by
//! hand. Products run on faer; everything else is plain loops.
//!
//! Per layer `l`: `P_l = H_l W_l`, `Z_l = Â P_l + 1 b_l^T`, `H_{l+1} = relu(Z_l)` (not after the
//! last layer); `U = Z_{L-1}`. Pooling: mean `m = 1^T U / n`, or SimGNN attention
//! `c = tanh(m W_att)`, `a_i = sigmoid(u_i . c)`, `h = sum_i a_i u_i`. Output: softmax, L2 or
//! nothing. Backward, for a gradient `g_e` of the embedding:
//!
//! - L2: `g_h = (g_e - e (e . g_e)) / |h|`; softmax: `g_h = e * (g_e - e . g_e)`;
//! - mean: `g_u_i = g_h / n`; attention: `g_u_i = a_i g_h + s_i c + g_m / n` with
//!   `s_i = (u_i . g_h) a_i (1 - a_i)`, `g_q = (sum_i s_i u_i) * (1 - c^2)`,
//!   `g_W_att = m^T g_q`, `g_m = W_att g_q`;
//! - layers: `g_Z = g_H * relu'(Z)`, `g_b = 1^T g_Z`, `g_P = Â g_Z` (`Â` is symmetric),
//!   `g_W = H^T g_P`, `g_H = g_P W^T`.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use floor_gcn::{Activation, ModelConfig, Output, Pooling};

use crate::graph::DenseGraph;

/// A model under training: its configuration and tensors in floor-gcn's layout.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// The configuration written to the weights file.
    pub config: ModelConfig,
    /// Tensor values, [`ModelConfig::tensor_len`] of them.
    pub tensors: Vec<f32>,
}

/// What the backward pass needs from the forward pass.
#[derive(Clone, Debug)]
pub struct Forward {
    /// `H_l` for `l >= 1` (index `l - 1`); `H_0` is the graph's `X`.
    hidden: Vec<Mat<f32>>,
    /// `Z_l` of every layer; the last is `U`.
    pre: Vec<Mat<f32>>,
    /// Attention pooling: `m`, `c`, `a`.
    attention: Option<(Vec<f32>, Vec<f32>, Vec<f32>)>,
    /// `|h|` (L2 output).
    norm: f32,
    /// The embedding.
    pub embedding: Vec<f32>,
}

fn sigmoid(x: f32) -> f32 {
    floor_graph::math::sigmoid(x)
}

impl Model {
    /// A model with `config` and Glorot-initialised tensors (floor-gcn's initialiser).
    ///
    /// # Errors
    /// [`floor_gcn::FormatError`] for an invalid configuration.
    pub fn init(
        config: ModelConfig,
        rng: &mut dyn rand_core::RngCore,
    ) -> Result<Self, floor_gcn::FormatError> {
        config.validate()?;
        let mut tensors = vec![0.0; config.tensor_len()?];
        floor_gcn::init_glorot(&config, rng, &mut tensors)?;
        Ok(Self { config, tensors })
    }

    /// The weights file of this model.
    ///
    /// # Errors
    /// The writer's [`floor_gcn::FormatError`] (non-finite tensors, bad configuration).
    pub fn to_fgcn(&self) -> Result<Vec<u8>, floor_gcn::FormatError> {
        floor_gcn::WeightsRepr::new(self.config, &self.tensors).to_vec()
    }

    fn dims(&self, l: usize) -> (usize, usize) {
        let w = self.config.widths();
        (w[l] as usize, w[l + 1] as usize)
    }

    fn weight(&self, l: usize) -> MatRef<'_, f32> {
        let (i, o) = self.dims(l);
        let r = self.config.weight_range(l).unwrap_or_default();
        MatRef::from_row_major_slice(&self.tensors[r], i, o)
    }

    fn bias(&self, l: usize) -> &[f32] {
        &self.tensors[self.config.bias_range(l).unwrap_or_default()]
    }

    fn attention(&self) -> &[f32] {
        &self.tensors[self.config.attention_range().unwrap_or_default()]
    }

    /// Runs the encoder on `g`.
    pub fn forward(&self, g: &DenseGraph) -> Forward {
        let layers = self.config.layers();
        let n = g.n;
        let mut hidden: Vec<Mat<f32>> = Vec::with_capacity(layers);
        let mut pre: Vec<Mat<f32>> = Vec::with_capacity(layers);
        for l in 0..layers {
            let (_, o) = self.dims(l);
            let input = if l == 0 {
                g.x.as_ref()
            } else {
                hidden[l - 1].as_ref()
            };
            let mut p = Mat::<f32>::zeros(n, o);
            matmul(
                p.as_mut(),
                Accum::Replace,
                input,
                self.weight(l),
                1.0,
                Par::Seq,
            );
            let mut z = Mat::<f32>::zeros(n, o);
            matmul(
                z.as_mut(),
                Accum::Replace,
                g.adj.as_ref(),
                p.as_ref(),
                1.0,
                Par::Seq,
            );
            let b = self.bias(l);
            for (j, &bj) in b.iter().enumerate() {
                for v in z.col_as_slice_mut(j) {
                    *v += bj;
                }
            }
            if l + 1 < layers {
                let mut h = z.clone();
                if self.config.activation == Activation::Relu {
                    for j in 0..o {
                        for v in h.col_as_slice_mut(j) {
                            *v = v.max(0.0);
                        }
                    }
                }
                hidden.push(h);
            }
            pre.push(z);
        }
        let u = &pre[layers - 1];
        let d = u.ncols();
        let inv_n = 1.0 / n.max(1) as f32;
        let m: Vec<f32> = (0..d)
            .map(|j| u.col_as_slice(j).iter().sum::<f32>() * inv_n)
            .collect();
        let (mut h, attention) = match self.config.pooling {
            Pooling::Attention => {
                let w = self.attention();
                let c: Vec<f32> = (0..d)
                    .map(|o| {
                        let q: f32 = (0..d).map(|i| m[i] * w[i * d + o]).sum();
                        floor_graph::math::tanh(q)
                    })
                    .collect();
                let mut a = vec![0.0f32; n];
                let mut h = vec![0.0f32; d];
                for (i, ai) in a.iter_mut().enumerate() {
                    let s: f32 = (0..d).map(|j| u[(i, j)] * c[j]).sum();
                    *ai = sigmoid(s);
                    for (j, hj) in h.iter_mut().enumerate() {
                        *hj += *ai * u[(i, j)];
                    }
                }
                (h, Some((m, c, a)))
            }
            _ => (m, None),
        };
        let mut norm = 0.0;
        match self.config.output {
            Output::Softmax => {
                let max = h.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                let mut sum = 0.0;
                for v in h.iter_mut() {
                    *v = floor_graph::math::exp(*v - max);
                    sum += *v;
                }
                h.iter_mut().for_each(|v| *v /= sum);
            }
            Output::L2 => {
                norm = h.iter().map(|v| v * v).sum::<f32>().sqrt();
                let inv = 1.0 / norm.max(1e-12);
                h.iter_mut().for_each(|v| *v *= inv);
            }
            _ => {}
        }
        Forward {
            hidden,
            pre,
            attention,
            norm,
            embedding: h,
        }
    }

    /// Adds the gradient of `g_e . embedding` with respect to every tensor value to `grad`
    /// (same layout as the tensors).
    pub fn backward(&self, g: &DenseGraph, fwd: &Forward, g_e: &[f32], grad: &mut [f32]) {
        let layers = self.config.layers();
        let n = g.n;
        let e = &fwd.embedding;
        let d = e.len();
        let dot: f32 = e.iter().zip(g_e).map(|(a, b)| a * b).sum();
        let g_h: Vec<f32> = match self.config.output {
            Output::Softmax => e.iter().zip(g_e).map(|(ei, gi)| ei * (gi - dot)).collect(),
            Output::L2 if fwd.norm > 1e-12 => e
                .iter()
                .zip(g_e)
                .map(|(ei, gi)| (gi - ei * dot) / fwd.norm)
                .collect(),
            Output::L2 => g_e.iter().map(|v| v * 1e12).collect(),
            _ => g_e.to_vec(),
        };
        let inv_n = 1.0 / n.max(1) as f32;
        let u = &fwd.pre[layers - 1];
        let mut g_z = Mat::<f32>::zeros(n, d);
        match (&fwd.attention, self.config.pooling) {
            (Some((m, c, a)), Pooling::Attention) => {
                let mut g_c = vec![0.0f32; d];
                for i in 0..n {
                    let ug: f32 = (0..d).map(|j| u[(i, j)] * g_h[j]).sum();
                    let s = ug * a[i] * (1.0 - a[i]);
                    for j in 0..d {
                        g_z[(i, j)] = a[i] * g_h[j] + s * c[j];
                        g_c[j] += s * u[(i, j)];
                    }
                }
                let g_q: Vec<f32> = g_c
                    .iter()
                    .zip(c)
                    .map(|(gc, ci)| gc * (1.0 - ci * ci))
                    .collect();
                let w = self.attention();
                let range = self.config.attention_range().unwrap_or_default();
                let g_w = &mut grad[range];
                let mut g_m = vec![0.0f32; d];
                for i in 0..d {
                    for o in 0..d {
                        g_w[i * d + o] += m[i] * g_q[o];
                        g_m[i] += w[i * d + o] * g_q[o];
                    }
                }
                for (j, &gm) in g_m.iter().enumerate() {
                    let add = gm * inv_n;
                    for v in g_z.col_as_slice_mut(j) {
                        *v += add;
                    }
                }
            }
            _ => {
                for (j, &gj) in g_h.iter().enumerate() {
                    g_z.col_as_slice_mut(j).fill(gj * inv_n);
                }
            }
        }
        for l in (0..layers).rev() {
            let (i_dim, o) = self.dims(l);
            if l + 1 < layers && self.config.activation == Activation::Relu {
                let z = &fwd.pre[l];
                for j in 0..o {
                    for (gv, &zv) in g_z.col_as_slice_mut(j).iter_mut().zip(z.col_as_slice(j)) {
                        if zv <= 0.0 {
                            *gv = 0.0;
                        }
                    }
                }
            }
            let b_range = self.config.bias_range(l).unwrap_or_default();
            for (j, gb) in grad[b_range].iter_mut().enumerate() {
                *gb += g_z.col_as_slice(j).iter().sum::<f32>();
            }
            let mut g_p = Mat::<f32>::zeros(n, o);
            matmul(
                g_p.as_mut(),
                Accum::Replace,
                g.adj.as_ref(),
                g_z.as_ref(),
                1.0,
                Par::Seq,
            );
            let input = if l == 0 {
                g.x.as_ref()
            } else {
                fwd.hidden[l - 1].as_ref()
            };
            let w_range = self.config.weight_range(l).unwrap_or_default();
            let g_w = MatMut::from_row_major_slice_mut(&mut grad[w_range], i_dim, o);
            matmul(
                g_w,
                Accum::Add,
                input.transpose(),
                g_p.as_ref(),
                1.0,
                Par::Seq,
            );
            if l > 0 {
                let mut g_in = Mat::<f32>::zeros(n, i_dim);
                matmul(
                    g_in.as_mut(),
                    Accum::Replace,
                    g_p.as_ref(),
                    self.weight(l).transpose(),
                    1.0,
                    Par::Seq,
                );
                g_z = g_in;
            }
        }
    }
}
