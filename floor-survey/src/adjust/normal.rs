//! The normal equations of the adjustment: per-frame blocks accumulated from residuals,
//! priors and links, and their solve by faer's sparse Cholesky factorisation.

use std::collections::HashMap;

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};

use crate::SurveyError;

/// One `B x B` block of the normal matrix.
type Block<const B: usize> = [[f64; B]; B];

/// The normal equations `H delta = -g` of a step, `B` variables per frame with a block:
/// the lower triangle of `H` by block, and `g`.
pub(super) struct Normal<const B: usize> {
    index: Vec<Option<usize>>,
    blocks: HashMap<(usize, usize), Block<B>>,
    g: Vec<f64>,
}

impl<const B: usize> Normal<B> {
    /// Empty equations over the frames with a variable block (`index[f]`: frame `f`'s block,
    /// `n` blocks).
    pub(super) fn new(index: Vec<Option<usize>>, n: usize) -> Self {
        Self {
            index,
            blocks: HashMap::new(),
            g: vec![0.0; B * n],
        }
    }

    /// Adds `block` to `H[r][c]` (and implicitly its transpose), lower triangle only.
    fn add_block(&mut self, r: usize, c: usize, block: &Block<B>) {
        let (r, c, transpose) = if r >= c { (r, c, false) } else { (c, r, true) };
        let dst = self.blocks.entry((r, c)).or_insert([[0.0; B]; B]);
        for (p, row) in dst.iter_mut().enumerate() {
            for (q, v) in row.iter_mut().enumerate() {
                *v += if transpose { block[q][p] } else { block[p][q] };
            }
        }
    }

    /// Adds a residual `e` (rows) on the poses only, with Jacobians `jacs` (frame, rows x 3)
    /// and weight `w`: `w J^T J` to the blocks and `w J^T e` to the gradient.
    pub(super) fn residual(&mut self, e: &[f64], jacs: &[(usize, &[[f64; 3]])], w: f64) {
        let vars: Vec<(usize, &[[f64; 3]])> = jacs
            .iter()
            .filter_map(|&(f, j)| self.index[f].map(|v| (v, j)))
            .collect();
        for &(v, j) in &vars {
            for (row, &ek) in j.iter().zip(e) {
                for (p, &jp) in row.iter().enumerate() {
                    self.g[B * v + p] += w * jp * ek;
                }
            }
        }
        for (k, &(va, ja)) in vars.iter().enumerate() {
            for &(vb, jb) in &vars[..=k] {
                let mut block = [[0.0; B]; B];
                for (row_a, row_b) in ja.iter().zip(jb) {
                    for (p, out) in block.iter_mut().take(3).enumerate() {
                        for (q, v) in out.iter_mut().take(3).enumerate() {
                            *v += w * row_a[p] * row_b[q];
                        }
                    }
                }
                self.add_block(va, vb, &block);
            }
        }
    }

    /// A zero-mean prior of weight `w` on variable `k` (value `x`) of frame `f`.
    pub(super) fn prior(&mut self, f: usize, k: usize, x: f64, w: f64) {
        if let Some(v) = self.index[f] {
            let mut block = [[0.0; B]; B];
            block[k][k] = w;
            self.add_block(v, v, &block);
            self.g[B * v + k] += w * x;
        }
    }
}

/// The normal-equation terms of one link, accumulated over its correspondences before they
/// go into the sparse blocks: `H_ii`, `H_jj` (upper triangles), `H_ji`, `g_i`, `g_j`.
pub(super) struct LinkTerms<const B: usize> {
    hii: Block<B>,
    hjj: Block<B>,
    hji: Block<B>,
    gi: [f64; B],
    gj: [f64; B],
}

impl<const B: usize> LinkTerms<B> {
    pub(super) fn new() -> Self {
        Self {
            hii: [[0.0; B]; B],
            hjj: [[0.0; B]; B],
            hji: [[0.0; B]; B],
            gi: [0.0; B],
            gj: [0.0; B],
        }
    }

    /// One correspondence residual `e = F_i - F_j` with `dF_i = ji`, `dF_j = jj` (the
    /// Jacobian of `e` with respect to frame `j` is `-jj`) and weight `w`.
    #[inline]
    #[allow(clippy::needless_range_loop)]
    pub(super) fn add(&mut self, e: [f64; 2], ji: &[[f64; B]; 2], jj: &[[f64; B]; 2], w: f64) {
        for k in 0..2 {
            let (a, b) = (&ji[k], &jj[k]);
            let we = w * e[k];
            for p in 0..B {
                self.gi[p] += a[p] * we;
                self.gj[p] -= b[p] * we;
                let (wa, wb) = (w * a[p], w * b[p]);
                for q in p..B {
                    self.hii[p][q] += wa * a[q];
                    self.hjj[p][q] += wb * b[q];
                }
                for q in 0..B {
                    self.hji[p][q] -= wb * a[q];
                }
            }
        }
    }

    #[allow(clippy::needless_range_loop)]
    pub(super) fn commit(&mut self, normal: &mut Normal<B>, i: usize, j: usize) {
        for h in [&mut self.hii, &mut self.hjj] {
            for p in 0..B {
                for q in 0..p {
                    h[p][q] = h[q][p];
                }
            }
        }
        let (vi, vj) = (normal.index[i], normal.index[j]);
        if let Some(vi) = vi {
            normal.add_block(vi, vi, &self.hii);
            for p in 0..B {
                normal.g[B * vi + p] += self.gi[p];
            }
        }
        if let Some(vj) = vj {
            normal.add_block(vj, vj, &self.hjj);
            for p in 0..B {
                normal.g[B * vj + p] += self.gj[p];
            }
        }
        if let (Some(vi), Some(vj)) = (vi, vj) {
            normal.add_block(vj, vi, &self.hji);
        }
    }
}

/// Solves `H delta = -g`, with the `pinned` variables held at zero.
pub(super) fn solve<const B: usize>(
    normal: &Normal<B>,
    pinned: &[bool],
    n: usize,
) -> Result<Vec<f64>, SurveyError> {
    let mut triplets = Vec::with_capacity(normal.blocks.len() * B * B);
    for (&(r, c), block) in &normal.blocks {
        for (p, row) in block.iter().enumerate() {
            for (q, &v) in row.iter().enumerate() {
                let (gr, gc) = (B * r + p, B * c + q);
                if gr >= gc && v != 0.0 && !pinned[gr] && !pinned[gc] {
                    triplets.push(Triplet::new(gr, gc, v));
                }
            }
        }
    }
    for (i, _) in pinned.iter().enumerate().filter(|(_, p)| **p) {
        triplets.push(Triplet::new(i, i, 1.0));
    }
    let h = SparseColMat::<usize, f64>::try_new_from_triplets(B * n, B * n, &triplets)
        .map_err(|e| SurveyError::Solver(format!("{e:?}")))?;
    let llt = h.sp_cholesky(Side::Lower).map_err(|e| {
        SurveyError::Solver(format!(
            "the normal equations are not positive definite ({e:?}): a frame is tied to nothing"
        ))
    })?;
    let mut rhs = Mat::<f64>::from_fn(B * n, 1, |i, _| if pinned[i] { 0.0 } else { -normal.g[i] });
    llt.solve_in_place(rhs.as_mut());
    Ok((0..B * n).map(|i| rhs[(i, 0)]).collect())
}
