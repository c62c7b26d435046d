//! The GCN-normalised adjacency `D^-1/2 (A + I) D^-1/2` of a graph, applied without storing it.

use crate::cpu::{Isa, Kernel, dispatch};
use crate::{EdgeWeight, Graph, GraphError};

/// The normalised adjacency `Â = D^-1/2 (A + I) D^-1/2` of a [`Graph`], as PyTorch Geometric's
/// `gcn_norm` computes it: self-loops of weight 1, `D_ii` the row sum of `A + I`, padding slots
/// neither counted in degrees nor given any coefficient.
///
/// Only `O(N)` numbers are stored (positions, `D^-1/2`, k-NN radii); the `N x N` weights are
/// recomputed from positions four rows at a time whenever `Â` is applied, so applying it
/// needs no buffer beyond five rows (`20 N` bytes) on the stack.
/// [`fill_dense`](Self::fill_dense) and [`apply_dense`](Self::apply_dense) trade `4 N^2`
/// bytes of caller memory for not recomputing.
///
/// Feature matrices are row-major `f32` slices with one row per slot: row `i` starts at
/// `i * stride` and its first `cols` entries are used. Rows of padding slots are written as zero.
#[derive(Clone, Debug, PartialEq)]
pub struct NormalizedAdjacency<const N: usize> {
    /// Node coordinates in the edge function's unit (pixels, or diagonal units).
    xs: [f32; N],
    ys: [f32; N],
    /// `1 / sqrt(D_ii)`; zero for padding.
    inv_sqrt_degree: [f32; N],
    /// Squared distance to the k-th nearest other node (k-NN graphs), else unused.
    knn_radius_sq: [f32; N],
    len: usize,
    weight: EdgeWeight,
    inv_two_sigma_sq: f32,
}

impl<const N: usize> NormalizedAdjacency<N> {
    /// Computes degrees (and k-NN radii) of `graph` under `weight`.
    ///
    /// # Errors
    /// [`GraphError::BadEdgeWeight`] if `weight`'s parameters are out of range.
    pub fn new(graph: &Graph<N>, weight: EdgeWeight) -> Result<Self, GraphError> {
        weight.validate()?;
        Ok(dispatch(New { graph, weight }))
    }

    /// [`new`](Self::new) with a valid `weight`, compiled for `isa`.
    #[inline(always)]
    fn new_valid<I: Isa>(graph: &Graph<N>, weight: EdgeWeight, _isa: I) -> Self {
        let len = graph.len();
        let scale = if weight.normalises_coordinates() {
            1.0 / graph.image().diagonal()
        } else {
            1.0
        };
        let mut adj = Self {
            xs: [0.0; N],
            ys: [0.0; N],
            inv_sqrt_degree: [0.0; N],
            knn_radius_sq: [f32::INFINITY; N],
            len,
            weight,
            inv_two_sigma_sq: weight.inv_two_sigma_sq(),
        };
        for (i, kp) in graph.keypoints().iter().enumerate() {
            adj.xs[i] = kp.x * scale;
            adj.ys[i] = kp.y * scale;
        }
        let mut row = [0.0f32; N];
        if let EdgeWeight::Knn { k, .. } = weight {
            let k = usize::from(k);
            if k < len.saturating_sub(1) {
                for i in 0..len {
                    adj.distances_sq(i, &mut row);
                    // Row i holds 0 at i itself, so the k-th nearest other node is element k.
                    let used = &mut row[..len];
                    let (_, kth, _) = used.select_nth_unstable_by(k, f32::total_cmp);
                    adj.knn_radius_sq[i] = *kth;
                }
            }
        }
        // Degrees from the upper triangle only (the weights are symmetric): each weight is
        // computed once and added to both of its nodes.
        let mut degree = [1.0f32; N];
        for i in 0..len {
            adj.weight_row_from(i, i + 1, &mut row);
            let upper = &row[i + 1..len];
            degree[i] += upper.iter().sum::<f32>();
            for (d, &w) in degree[i + 1..len].iter_mut().zip(upper) {
                *d += w;
            }
        }
        for (s, &d) in adj.inv_sqrt_degree[..len].iter_mut().zip(&degree[..len]) {
            // The vectorising square root: libm's is legacy-SSE inline assembly, and one call per
            // node inside AVX code cost more than the whole loop should.
            *s = 1.0 / crate::math::sqrt(d);
        }
        adj
    }

    /// Number of nodes.
    pub const fn len(&self) -> usize {
        self.len
    }

    /// Always `false` for an adjacency built from a [`Graph`].
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The edge-weight function.
    pub const fn edge_weight(&self) -> EdgeWeight {
        self.weight
    }

    /// The degree `D_ii` of node `i` (including its self-loop); `0` for padding.
    pub fn degree(&self, i: usize) -> f32 {
        match self.inv_sqrt_degree.get(i) {
            Some(&d) if d > 0.0 => 1.0 / (d * d),
            _ => 0.0,
        }
    }

    /// The coefficient `Â_ij`; `0` if either index is padding or out of range.
    pub fn coefficient(&self, i: usize, j: usize) -> f32 {
        if i >= self.len || j >= self.len {
            return 0.0;
        }
        let mut row = [0.0f32; N];
        self.coefficient_row(i, &mut row);
        row[j]
    }

    /// Squared distances from node `i` to every slot (padding gets +inf, `i` itself 0).
    #[inline(always)]
    fn distances_sq(&self, i: usize, row: &mut [f32; N]) {
        let (xi, yi) = (self.xs[i], self.ys[i]);
        let len = self.len;
        for ((r, &x), &y) in row[..len]
            .iter_mut()
            .zip(&self.xs[..len])
            .zip(&self.ys[..len])
        {
            let (dx, dy) = (x - xi, y - yi);
            *r = dx * dx + dy * dy;
        }
        row[len..].fill(f32::INFINITY);
    }

    /// The raw weights `w_ij` of row `i` of `A` for `j` in `start..len` (no self-loop:
    /// `row[i] = 0` if `i >= start`); the rest of `row` is left as it was.
    #[inline(always)]
    fn weight_row_from(&self, i: usize, start: usize, row: &mut [f32; N]) {
        self.row_from::<false>(i, start, row);
    }

    /// Row `i` of `Â` (padding 0).
    #[inline(always)]
    fn coefficient_row(&self, i: usize, row: &mut [f32; N]) {
        self.row_from::<true>(i, 0, row);
        row[self.len..].fill(0.0);
    }

    /// Weights of row `i` for `j` in `start..len`, times `D_ii^-1/2 D_jj^-1/2` if `SCALED`
    /// (and then with the self-loop coefficient `1 / D_ii` at `i`), else with `0` at `i`.
    /// One loop per edge function, so that each vectorises with its scaling fused in.
    #[inline(always)]
    fn row_from<const SCALED: bool>(&self, i: usize, start: usize, row: &mut [f32; N]) {
        let len = self.len;
        if start >= len {
            return;
        }
        let (xi, yi) = (self.xs[i], self.ys[i]);
        let a = self.inv_two_sigma_sq;
        let di = self.inv_sqrt_degree[i];
        // `w * (di * dj)`, or `w` unscaled.
        let scale = |w: f32, dj: f32| if SCALED { w * (di * dj) } else { w };
        let pairs = row[start..len]
            .iter_mut()
            .zip(self.xs[start..len].iter().zip(&self.ys[start..len]))
            .zip(&self.inv_sqrt_degree[start..len]);
        match self.weight {
            EdgeWeight::Distance => {
                for ((r, (&x, &y)), &dj) in pairs {
                    let (dx, dy) = (x - xi, y - yi);
                    *r = scale(crate::math::sqrt(dx * dx + dy * dy), dj);
                }
            }
            EdgeWeight::Gaussian { .. } => {
                for ((r, (&x, &y)), &dj) in pairs {
                    let (dx, dy) = (x - xi, y - yi);
                    *r = scale(crate::math::exp_nonpositive(-(dx * dx + dy * dy) * a), dj);
                }
            }
            EdgeWeight::Knn { .. } => {
                let ri = self.knn_radius_sq[i];
                for (((r, (&x, &y)), &dj), &rj) in pairs.zip(&self.knn_radius_sq[start..len]) {
                    let (dx, dy) = (x - xi, y - yi);
                    let d2 = dx * dx + dy * dy;
                    let w = crate::math::exp_nonpositive(-d2 * a);
                    *r = if d2 <= ri || d2 <= rj {
                        scale(w, dj)
                    } else {
                        0.0
                    };
                }
            }
        }
        if i >= start {
            row[i] = if SCALED { di * di } else { 0.0 };
        }
    }

    /// `output = Â input`, recomputing the weights from positions.
    ///
    /// # Errors
    /// [`GraphError::BadMatrix`] if `stride < cols` or a buffer is shorter than `N * stride`.
    pub fn apply(
        &self,
        input: &[f32],
        output: &mut [f32],
        cols: usize,
        stride: usize,
    ) -> Result<(), GraphError> {
        check_matrix::<N>(input.len(), cols, stride)?;
        check_matrix::<N>(output.len(), cols, stride)?;
        dispatch(Apply {
            adjacency: self,
            dense: None,
            input,
            output,
            cols,
            stride,
        });
        Ok(())
    }

    /// [`apply`](Self::apply) on checked buffers, compiled for `isa`.
    #[inline(always)]
    fn apply_checked<I: Isa>(
        &self,
        input: &[f32],
        output: &mut [f32],
        cols: usize,
        stride: usize,
        isa: I,
    ) {
        let mut row = [0.0f32; N];
        let mut block = [[0.0f32; N]; ROW_BLOCK];
        for (b, rows) in output
            .chunks_exact_mut(stride * ROW_BLOCK)
            .take(N / ROW_BLOCK)
            .enumerate()
        {
            let i0 = b * ROW_BLOCK;
            if i0 >= self.len {
                for out in rows.chunks_exact_mut(stride) {
                    out[..cols].fill(0.0);
                }
                continue;
            }
            for (r, coefficients) in block.iter_mut().enumerate() {
                if i0 + r < self.len {
                    self.coefficient_row(i0 + r, coefficients);
                } else {
                    coefficients.fill(0.0);
                }
            }
            propagate_rows(rows, &block, self.len, input, cols, stride, isa);
        }
        // N not a multiple of ROW_BLOCK: the last rows one at a time.
        for i in (N / ROW_BLOCK) * ROW_BLOCK..N {
            let Some(out) = output.get_mut(i * stride..(i + 1) * stride) else {
                break;
            };
            if i < self.len {
                self.coefficient_row(i, &mut row);
                accumulate_row(&mut out[..cols], &row[..self.len], input, stride, isa);
            } else {
                out[..cols].fill(0.0);
            }
        }
    }

    /// Writes `Â` as a dense row-major `N x N` matrix (padding rows and columns zero).
    ///
    /// # Errors
    /// [`GraphError::BadMatrix`] if `dense` holds fewer than `N * N` elements.
    pub fn fill_dense(&self, dense: &mut [f32]) -> Result<(), GraphError> {
        check_matrix::<N>(dense.len(), N, N)?;
        let mut row = [0.0f32; N];
        for (i, out) in dense.chunks_exact_mut(N).take(N).enumerate() {
            if i < self.len {
                self.coefficient_row(i, &mut row);
                out.copy_from_slice(&row);
            } else {
                out.fill(0.0);
            }
        }
        Ok(())
    }

    /// `output = Â input` with `Â` from [`fill_dense`](Self::fill_dense).
    ///
    /// # Errors
    /// [`GraphError::BadMatrix`] if a buffer is too small or `stride < cols`.
    pub fn apply_dense(
        &self,
        dense: &[f32],
        input: &[f32],
        output: &mut [f32],
        cols: usize,
        stride: usize,
    ) -> Result<(), GraphError> {
        check_matrix::<N>(dense.len(), N, N)?;
        check_matrix::<N>(input.len(), cols, stride)?;
        check_matrix::<N>(output.len(), cols, stride)?;
        dispatch(Apply {
            adjacency: self,
            dense: Some(dense),
            input,
            output,
            cols,
            stride,
        });
        Ok(())
    }

    /// [`apply_dense`](Self::apply_dense) on checked buffers, compiled for `isa`.
    #[inline(always)]
    fn apply_dense_checked<I: Isa>(
        &self,
        dense: &[f32],
        input: &[f32],
        output: &mut [f32],
        cols: usize,
        stride: usize,
        isa: I,
    ) {
        for (i, (out, row)) in output
            .chunks_exact_mut(stride)
            .zip(dense.chunks_exact(N))
            .enumerate()
        {
            let out = &mut out[..cols];
            if i < self.len {
                accumulate_row(out, &row[..self.len], input, stride, isa);
            } else {
                out.fill(0.0);
            }
        }
    }
}

/// [`NormalizedAdjacency::new`] as a [`Kernel`].
struct New<'a, const N: usize> {
    graph: &'a Graph<N>,
    weight: EdgeWeight,
}

impl<const N: usize> Kernel for New<'_, N> {
    type Output = NormalizedAdjacency<N>;

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) -> Self::Output {
        NormalizedAdjacency::new_valid(self.graph, self.weight, isa)
    }
}

/// [`NormalizedAdjacency::apply`] (or, with `dense`, `apply_dense`) as a [`Kernel`].
struct Apply<'a, const N: usize> {
    adjacency: &'a NormalizedAdjacency<N>,
    dense: Option<&'a [f32]>,
    input: &'a [f32],
    output: &'a mut [f32],
    cols: usize,
    stride: usize,
}

impl<const N: usize> Kernel for Apply<'_, N> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        let Self {
            adjacency,
            dense,
            input,
            output,
            cols,
            stride,
        } = self;
        match dense {
            Some(dense) => {
                adjacency.apply_dense_checked(dense, input, output, cols, stride, isa);
            }
            None => adjacency.apply_checked(input, output, cols, stride, isa),
        }
    }
}

/// Output rows per register block of [`propagate_rows`].
const ROW_BLOCK: usize = 4;
/// Output columns per register block of [`propagate_rows`]: two AVX registers.
const COL_BLOCK: usize = 16;

/// `rows[r][..cols] = sum_{j < len} block[r][j] * input[j][..cols]` for the [`ROW_BLOCK`]
/// rows of `rows` (row `r` at `r * stride`). Rows whose coefficients are all zero (padding)
/// come out zero.
///
/// A register block of [`ROW_BLOCK`] x [`COL_BLOCK`] accumulators (8 AVX registers) runs
/// down the input rows: each loaded input segment is used by four output rows, so the input
/// is streamed a quarter as often as row by row, and the eight independent accumulators keep
/// both floating-point units busy. Each sum runs over `j` in order.
#[inline(always)]
fn propagate_rows<const N: usize, I: Isa>(
    rows: &mut [f32],
    block: &[[f32; N]; ROW_BLOCK],
    len: usize,
    input: &[f32],
    cols: usize,
    stride: usize,
    isa: I,
) {
    let len = len.min(N);
    let mut c0 = 0;
    while c0 + COL_BLOCK <= cols {
        propagate_block::<N, COL_BLOCK, I>(rows, block, len, input, stride, c0, isa);
        c0 += COL_BLOCK;
    }
    while c0 + 8 <= cols {
        propagate_block::<N, 8, I>(rows, block, len, input, stride, c0, isa);
        c0 += 8;
    }
    while c0 < cols {
        propagate_block::<N, 1, I>(rows, block, len, input, stride, c0, isa);
        c0 += 1;
    }
}

#[inline(always)]
fn propagate_block<const N: usize, const C: usize, I: Isa>(
    rows: &mut [f32],
    block: &[[f32; N]; ROW_BLOCK],
    len: usize,
    input: &[f32],
    stride: usize,
    c0: usize,
    isa: I,
) {
    let mut acc = [[0.0f32; C]; ROW_BLOCK];
    let [b0, b1, b2, b3] = block;
    let coefficients = b0[..len]
        .iter()
        .zip(&b1[..len])
        .zip(&b2[..len])
        .zip(&b3[..len]);
    for ((((&w0, &w1), &w2), &w3), x) in coefficients.zip(input.chunks_exact(stride)) {
        // Always `Some`: `c0 + C <= cols <= stride`.
        let Some(x) = x
            .get(c0..c0 + C)
            .and_then(|x| <&[f32; C]>::try_from(x).ok())
        else {
            continue;
        };
        for (acc, w) in acc.iter_mut().zip([w0, w1, w2, w3]) {
            for (a, &v) in acc.iter_mut().zip(x) {
                *a = isa.mul_add(w, v, *a);
            }
        }
    }
    for (r, acc) in acc.iter().enumerate() {
        if let Some(out) = rows.get_mut(r * stride + c0..r * stride + c0 + C) {
            out.copy_from_slice(acc);
        }
    }
}

/// `out = sum_j row[j] * input[j]` over the first `out.len()` columns.
///
/// Columns go in blocks whose accumulators stay in registers for the whole sum, and four
/// coefficients are taken at a time into separate accumulators, so that the multiply-adds of
/// one block do not wait on each other: enough independent chains to keep both FMA units of
/// an x86-64-v3 core busy even at 8 columns.
#[inline(always)]
fn accumulate_row<I: Isa>(out: &mut [f32], row: &[f32], input: &[f32], stride: usize, isa: I) {
    let cols = out.len();
    let mut c0 = 0;
    while c0 + 32 <= cols {
        accumulate_block::<32, I>(out, row, input, stride, c0, isa);
        c0 += 32;
    }
    while c0 + 16 <= cols {
        accumulate_block::<16, I>(out, row, input, stride, c0, isa);
        c0 += 16;
    }
    while c0 + 8 <= cols {
        accumulate_block::<8, I>(out, row, input, stride, c0, isa);
        c0 += 8;
    }
    while c0 < cols {
        accumulate_block::<1, I>(out, row, input, stride, c0, isa);
        c0 += 1;
    }
}

/// Coefficients taken at a time, each into its own accumulator.
const UNROLL: usize = 4;

#[inline(always)]
fn accumulate_block<const C: usize, I: Isa>(
    out: &mut [f32],
    row: &[f32],
    input: &[f32],
    stride: usize,
    c0: usize,
    isa: I,
) {
    // Always `Some` where called: `c0 + C <= cols <= stride` and `input` holds `N` rows.
    #[inline(always)]
    fn block<const C: usize>(x: &[f32], at: usize) -> Option<&[f32; C]> {
        x.get(at..at + C)
            .and_then(|x| <&[f32; C]>::try_from(x).ok())
    }
    let mut acc = [[0.0f32; C]; UNROLL];
    let rows = input.chunks_exact(stride * UNROLL);
    let full = row.len() / UNROLL;
    for (w, x) in row.chunks_exact(UNROLL).zip(rows) {
        for (u, (acc, &w)) in acc.iter_mut().zip(w).enumerate() {
            let Some(x) = block::<C>(x, u * stride + c0) else {
                continue;
            };
            for (a, &v) in acc.iter_mut().zip(x) {
                *a = isa.mul_add(w, v, *a);
            }
        }
    }
    let tail = input.get(full * UNROLL * stride..).unwrap_or_default();
    for (u, &w) in row
        .get(full * UNROLL..)
        .unwrap_or_default()
        .iter()
        .enumerate()
    {
        let Some(x) = block::<C>(tail, u * stride + c0) else {
            continue;
        };
        for (a, &v) in acc[0].iter_mut().zip(x) {
            *a = isa.mul_add(w, v, *a);
        }
    }
    let [a0, a1, a2, a3] = acc;
    if let Some(out) = out.get_mut(c0..c0 + C) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = (a0[k] + a1[k]) + (a2[k] + a3[k]);
        }
    }
}

fn check_matrix<const N: usize>(
    given: usize,
    cols: usize,
    stride: usize,
) -> Result<(), GraphError> {
    let needed = N.saturating_mul(stride);
    if stride < cols || stride == 0 || given < needed {
        return Err(GraphError::BadMatrix { needed, given });
    }
    Ok(())
}
