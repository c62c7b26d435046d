//! The GCN-normalised adjacency `D^-1/2 (A + I) D^-1/2` of a graph, applied without storing it.

use crate::cpu::{Isa, Kernel, dispatch};
use crate::propagate::{ROW_BLOCK, accumulate_row, propagate_rows};
use crate::{EdgeWeight, GraphError, GraphView};

/// The normalised adjacency `Â = D^-1/2 (A + I) D^-1/2` of a graph, as PyTorch Geometric's
/// `gcn_norm` computes it: self-loops of weight 1, `D_ii` the row sum of `A + I`.
///
/// Only `O(len)` numbers are kept (positions, `D^-1/2`, k-NN radii), in memory the caller
/// lends: [`FLOATS_PER_NODE`](Self::FLOATS_PER_NODE) `f32` per node (`32 len` bytes), which
/// also holds the four coefficient rows [`apply`](Self::apply) works on. The `len x len`
/// weights are recomputed from positions four rows at a time whenever `Â` is applied.
/// [`fill_dense`](Self::fill_dense) and [`apply_dense`](Self::apply_dense) trade `4 len^2`
/// bytes of caller memory for not recomputing.
///
/// Everything runs over the graph's `len()` nodes, a run-time value: one compiled kernel
/// serves graphs of every capacity. Feature matrices are row-major `f32` slices with one row
/// per node: row `i` starts at `i * stride` and its first `cols` entries are used; rows past
/// `len()` are neither read nor written.
#[derive(Debug)]
pub struct NormalizedAdjacency<'a> {
    /// Node coordinates in the edge function's unit (pixels, or diagonal units).
    xs: &'a [f32],
    ys: &'a [f32],
    /// `1 / sqrt(D_ii)`.
    inv_sqrt_degree: &'a [f32],
    /// Squared distance to the k-th nearest other node (k-NN graphs), else `+inf`.
    knn_radius_sq: &'a [f32],
    /// [`ROW_BLOCK`] rows of `len` coefficients, for [`apply`](Self::apply).
    block: &'a mut [f32],
    weight: EdgeWeight,
    inv_two_sigma_sq: f32,
}

/// The per-node arrays of an adjacency, read by the row kernels.
#[derive(Clone, Copy)]
struct Nodes<'a> {
    xs: &'a [f32],
    ys: &'a [f32],
    inv_sqrt_degree: &'a [f32],
    knn_radius_sq: &'a [f32],
    weight: EdgeWeight,
    inv_two_sigma_sq: f32,
}

impl<'a> NormalizedAdjacency<'a> {
    /// `f32` values of the caller's buffer per graph node: positions, `D^-1/2`, k-NN radius
    /// and [`ROW_BLOCK`] coefficient rows.
    pub const FLOATS_PER_NODE: usize = 4 + ROW_BLOCK;

    /// Computes degrees (and k-NN radii) of `graph` under `weight`, in `buffer`, which must
    /// hold at least [`FLOATS_PER_NODE`](Self::FLOATS_PER_NODE)` * graph.len()` values (its
    /// contents do not matter; a `static` or a slice of a larger arena will do).
    ///
    /// # Errors
    /// [`GraphError::BadEdgeWeight`] if `weight`'s parameters are out of range;
    /// [`GraphError::BadMatrix`] if `buffer` is too short.
    pub fn new(
        graph: GraphView<'_>,
        weight: EdgeWeight,
        buffer: &'a mut [f32],
    ) -> Result<Self, GraphError> {
        weight.validate()?;
        let needed = Self::FLOATS_PER_NODE.saturating_mul(graph.len());
        let given = buffer.len();
        let Some(buffer) = buffer.get_mut(..needed) else {
            return Err(GraphError::BadMatrix { needed, given });
        };
        Ok(dispatch(New {
            graph,
            weight,
            buffer,
        }))
    }

    /// [`new`](Self::new) with a valid `weight` and a buffer of exactly
    /// `FLOATS_PER_NODE * len` values, compiled for `isa`.
    #[inline(always)]
    fn new_valid<I: Isa>(
        graph: GraphView<'_>,
        weight: EdgeWeight,
        buffer: &'a mut [f32],
        _isa: I,
    ) -> Self {
        let len = graph.len();
        let scale = if weight.normalises_coordinates() {
            1.0 / graph.image().diagonal()
        } else {
            1.0
        };
        let (xs, rest) = buffer.split_at_mut(len);
        let (ys, rest) = rest.split_at_mut(len);
        let (inv_sqrt_degree, rest) = rest.split_at_mut(len);
        let (knn_radius_sq, block) = rest.split_at_mut(len);
        let (row, rest) = block.split_at_mut(len);
        let degree = rest.get_mut(..len).unwrap_or_default();
        for ((x, y), kp) in xs.iter_mut().zip(ys.iter_mut()).zip(graph.keypoints()) {
            *x = kp.x * scale;
            *y = kp.y * scale;
        }
        knn_radius_sq.fill(f32::INFINITY);
        // Read by the unscaled rows below only as an unused factor.
        inv_sqrt_degree.fill(0.0);
        let inv_two_sigma_sq = weight.inv_two_sigma_sq();
        if let EdgeWeight::Knn { k, .. } = weight {
            let k = usize::from(k);
            if k < len.saturating_sub(1) {
                for (i, radius) in knn_radius_sq.iter_mut().enumerate() {
                    distances_sq(xs, ys, i, row);
                    // Row i holds 0 at i itself, so the k-th nearest other node is element k.
                    let (_, kth, _) = row.select_nth_unstable_by(k, f32::total_cmp);
                    *radius = *kth;
                }
            }
        }
        // Degrees from the upper triangle only (the weights are symmetric): each weight is
        // computed once and added to both of its nodes.
        degree.fill(1.0);
        let nodes = Nodes {
            xs,
            ys,
            inv_sqrt_degree,
            knn_radius_sq,
            weight,
            inv_two_sigma_sq,
        };
        for i in 0..len {
            nodes.row_from::<false>(i, i + 1, row);
            let upper = &row[i + 1..len];
            degree[i] += upper.iter().sum::<f32>();
            for (d, &w) in degree[i + 1..len].iter_mut().zip(upper) {
                *d += w;
            }
        }
        for (s, &d) in inv_sqrt_degree.iter_mut().zip(&*degree) {
            // The vectorising square root: libm's is legacy-SSE inline assembly, and one call per
            // node inside AVX code cost more than the whole loop should.
            *s = 1.0 / crate::math::sqrt(d);
        }
        Self {
            xs,
            ys,
            inv_sqrt_degree,
            knn_radius_sq,
            block,
            weight,
            inv_two_sigma_sq,
        }
    }

    /// The per-node arrays, for the row kernels.
    #[inline(always)]
    fn nodes(&self) -> Nodes<'_> {
        Nodes {
            xs: self.xs,
            ys: self.ys,
            inv_sqrt_degree: self.inv_sqrt_degree,
            knn_radius_sq: self.knn_radius_sq,
            weight: self.weight,
            inv_two_sigma_sq: self.inv_two_sigma_sq,
        }
    }

    /// Number of nodes.
    pub const fn len(&self) -> usize {
        self.xs.len()
    }

    /// Always `false` for an adjacency built from a graph.
    pub const fn is_empty(&self) -> bool {
        self.xs.is_empty()
    }

    /// The edge-weight function.
    pub const fn edge_weight(&self) -> EdgeWeight {
        self.weight
    }

    /// The degree `D_ii` of node `i` (including its self-loop); `0` past the last node.
    pub fn degree(&self, i: usize) -> f32 {
        match self.inv_sqrt_degree.get(i) {
            Some(&d) if d > 0.0 => 1.0 / (d * d),
            _ => 0.0,
        }
    }

    /// The coefficient `Â_ij`; `0` if either index is past the last node.
    pub fn coefficient(&self, i: usize, j: usize) -> f32 {
        let len = self.len();
        if i >= len || j >= len {
            return 0.0;
        }
        // Row `i` from `j` on, as the kernels compute it; the first value is `Â_ij`.
        let mut one = [0.0f32; 1];
        let nodes = self.nodes();
        if i == j {
            return nodes.inv_sqrt_degree[i] * nodes.inv_sqrt_degree[i];
        }
        nodes.row_range::<true>(i, j, j + 1, &mut one);
        one[0]
    }

    /// `output = Â input`, recomputing the weights from positions.
    ///
    /// # Errors
    /// [`GraphError::BadMatrix`] if `stride < cols` or a buffer is shorter than
    /// `len() * stride`.
    pub fn apply(
        &mut self,
        input: &[f32],
        output: &mut [f32],
        cols: usize,
        stride: usize,
    ) -> Result<(), GraphError> {
        let len = self.len();
        let input = check_matrix(input, len, cols, stride)?;
        let output = check_matrix_mut(output, len, cols, stride)?;
        dispatch(Apply {
            adjacency: self,
            input,
            output,
            cols,
            stride,
        });
        Ok(())
    }

    /// [`apply`](Self::apply) on buffers of exactly `len * stride` values, compiled for `isa`.
    #[inline(always)]
    fn apply_checked<I: Isa>(
        &mut self,
        input: &[f32],
        output: &mut [f32],
        cols: usize,
        stride: usize,
        isa: I,
    ) {
        let len = self.len();
        let nodes = Nodes {
            xs: self.xs,
            ys: self.ys,
            inv_sqrt_degree: self.inv_sqrt_degree,
            knn_radius_sq: self.knn_radius_sq,
            weight: self.weight,
            inv_two_sigma_sq: self.inv_two_sigma_sq,
        };
        let Some(block) = self.block.get_mut(..ROW_BLOCK * len) else {
            return;
        };
        let (b0, rest) = block.split_at_mut(len);
        let (b1, rest) = rest.split_at_mut(len);
        let (b2, b3) = rest.split_at_mut(len);
        let mut block = [b0, b1, b2, b3];
        for (b, rows) in output.chunks_mut(stride * ROW_BLOCK).enumerate() {
            let i0 = b * ROW_BLOCK;
            for (r, coefficients) in block.iter_mut().enumerate() {
                if i0 + r < len {
                    nodes.coefficient_row(i0 + r, coefficients);
                } else {
                    coefficients.fill(0.0);
                }
            }
            propagate_rows(rows, &block, len, input, cols, stride, isa);
        }
    }

    /// Writes `Â` as a dense row-major `len() x len()` matrix.
    ///
    /// # Errors
    /// [`GraphError::BadMatrix`] if `dense` holds fewer than `len() * len()` elements.
    pub fn fill_dense(&self, dense: &mut [f32]) -> Result<(), GraphError> {
        let len = self.len();
        let dense = check_matrix_mut(dense, len, len, len)?;
        let nodes = self.nodes();
        for (i, out) in dense.chunks_exact_mut(len.max(1)).enumerate() {
            nodes.coefficient_row(i, out);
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
        let len = self.len();
        let dense = check_matrix(dense, len, len, len)?;
        let input = check_matrix(input, len, cols, stride)?;
        let output = check_matrix_mut(output, len, cols, stride)?;
        dispatch(ApplyDense {
            len,
            dense,
            input,
            output,
            cols,
            stride,
        });
        Ok(())
    }
}

impl Nodes<'_> {
    /// Row `i` of `Â` into `row` (`len` values).
    #[inline(always)]
    fn coefficient_row(&self, i: usize, row: &mut [f32]) {
        self.row_from::<true>(i, 0, row);
    }

    /// Weights of row `i` for `j` in `start..len` into `row[start..len]` (`row` holds `len`
    /// values; the rest is left as it was), times `D_ii^-1/2 D_jj^-1/2` if `SCALED` (and then
    /// with the self-loop coefficient `1 / D_ii` at `i`), else with `0` at `i`.
    #[inline(always)]
    fn row_from<const SCALED: bool>(&self, i: usize, start: usize, row: &mut [f32]) {
        let len = self.xs.len();
        if start >= len {
            return;
        }
        let Some(row) = row.get_mut(..len) else {
            return;
        };
        self.row_range::<SCALED>(i, start, len, &mut row[start..]);
        if i >= start {
            let di = self.inv_sqrt_degree[i];
            row[i] = if SCALED { di * di } else { 0.0 };
        }
    }

    /// Weights of row `i` for `j` in `start..end` into `out` (`end - start` values; `j == i`
    /// gets the plain weight formula, the callers overwrite it). One loop per edge function,
    /// so that each vectorises with its scaling fused in.
    #[inline(always)]
    fn row_range<const SCALED: bool>(&self, i: usize, start: usize, end: usize, out: &mut [f32]) {
        let (xi, yi) = (self.xs[i], self.ys[i]);
        let a = self.inv_two_sigma_sq;
        let di = self.inv_sqrt_degree[i];
        // `w * (di * dj)`, or `w` unscaled.
        let scale = |w: f32, dj: f32| if SCALED { w * (di * dj) } else { w };
        let pairs = out
            .iter_mut()
            .zip(self.xs[start..end].iter().zip(&self.ys[start..end]))
            .zip(&self.inv_sqrt_degree[start..end]);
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
                for (((r, (&x, &y)), &dj), &rj) in pairs.zip(&self.knn_radius_sq[start..end]) {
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
    }
}

/// Squared distances from node `i` to every node (`i` itself 0) into `row` (`xs.len()`
/// values).
#[inline(always)]
fn distances_sq(xs: &[f32], ys: &[f32], i: usize, row: &mut [f32]) {
    let (xi, yi) = (xs[i], ys[i]);
    for ((r, &x), &y) in row.iter_mut().zip(xs).zip(ys) {
        let (dx, dy) = (x - xi, y - yi);
        *r = dx * dx + dy * dy;
    }
}

/// [`NormalizedAdjacency::new`] as a [`Kernel`].
struct New<'g, 'a> {
    graph: GraphView<'g>,
    weight: EdgeWeight,
    buffer: &'a mut [f32],
}

impl<'a> Kernel for New<'_, 'a> {
    type Output = NormalizedAdjacency<'a>;

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) -> Self::Output {
        NormalizedAdjacency::new_valid(self.graph, self.weight, self.buffer, isa)
    }
}

/// [`NormalizedAdjacency::apply`] as a [`Kernel`].
struct Apply<'s, 'a> {
    adjacency: &'s mut NormalizedAdjacency<'a>,
    input: &'s [f32],
    output: &'s mut [f32],
    cols: usize,
    stride: usize,
}

impl Kernel for Apply<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        let Self {
            adjacency,
            input,
            output,
            cols,
            stride,
        } = self;
        adjacency.apply_checked(input, output, cols, stride, isa);
    }
}

/// [`NormalizedAdjacency::apply_dense`] as a [`Kernel`].
struct ApplyDense<'s> {
    len: usize,
    dense: &'s [f32],
    input: &'s [f32],
    output: &'s mut [f32],
    cols: usize,
    stride: usize,
}

impl Kernel for ApplyDense<'_> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        let Self {
            len,
            dense,
            input,
            output,
            cols,
            stride,
        } = self;
        for (out, row) in output
            .chunks_exact_mut(stride)
            .zip(dense.chunks_exact(len.max(1)))
        {
            accumulate_row(&mut out[..cols], row, input, stride, isa);
        }
    }
}

/// `matrix` cut to `rows * stride` values.
///
/// # Errors
/// [`GraphError::BadMatrix`] if it is shorter or `stride` is zero or below `cols`.
fn check_matrix(
    matrix: &[f32],
    rows: usize,
    cols: usize,
    stride: usize,
) -> Result<&[f32], GraphError> {
    let needed = rows.saturating_mul(stride);
    let given = matrix.len();
    match matrix.get(..needed) {
        Some(m) if stride >= cols && stride > 0 => Ok(m),
        _ => Err(GraphError::BadMatrix { needed, given }),
    }
}

/// [`check_matrix`] for an output.
fn check_matrix_mut(
    matrix: &mut [f32],
    rows: usize,
    cols: usize,
    stride: usize,
) -> Result<&mut [f32], GraphError> {
    let needed = rows.saturating_mul(stride);
    let given = matrix.len();
    match matrix.get_mut(..needed) {
        Some(m) if stride >= cols && stride > 0 => Ok(m),
        _ => Err(GraphError::BadMatrix { needed, given }),
    }
}
