//! What the builder trains (feature `alloc`): the descriptor PCA, the k-means coarse
//! quantizer, the kd-tree of the descriptor index. Deterministic: every random choice draws
//! from a SplitMix64 stream seeded by the caller.

use alloc::vec;
use alloc::vec::Vec;

use crate::section::keypoints::DESC_LEN;
use crate::section::pca::code;

/// SplitMix64: a small seeded generator, enough for sampling and initialisation.
pub(crate) struct SplitMix(pub(crate) u64);

impl SplitMix {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`), with negligible bias for the sizes used here.
    pub(crate) fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next()) * n as u128) >> 64) as usize
    }

    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A trained PCA: mean, `dims` orthonormal components (strongest first), code scale.
pub(crate) struct TrainedPca {
    pub(crate) mean: [f32; DESC_LEN],
    pub(crate) basis: Vec<[f32; DESC_LEN]>,
    pub(crate) scale: f32,
}

/// Most descriptors the covariance is estimated from (an even subsample beyond).
const PCA_SAMPLE: usize = 200_000;
const PCA_ITERATIONS: usize = 80;

/// Principal components of `descriptors` by orthogonal (subspace) iteration on the 128 x 128
/// covariance. The code scale maps 3.5 standard deviations of the strongest component to
/// 127 code steps.
pub(crate) fn train_pca(descriptors: &[[u8; DESC_LEN]], dims: usize) -> TrainedPca {
    let n = descriptors.len();
    let step = n.div_ceil(PCA_SAMPLE).max(1);
    let sample = || descriptors.iter().step_by(step);
    let count = sample().count().max(1) as f64;
    let mut mean = [0.0f64; DESC_LEN];
    for d in sample() {
        for (m, &v) in mean.iter_mut().zip(d) {
            *m += f64::from(v);
        }
    }
    for m in &mut mean {
        *m /= count;
    }
    let mut cov = vec![0.0f64; DESC_LEN * DESC_LEN];
    let mut centred = [0.0f64; DESC_LEN];
    for d in sample() {
        for ((c, &v), &m) in centred.iter_mut().zip(d).zip(&mean) {
            *c = f64::from(v) - m;
        }
        for (i, &ci) in centred.iter().enumerate() {
            let row = &mut cov[i * DESC_LEN..(i + 1) * DESC_LEN];
            for (r, &cj) in row.iter_mut().zip(&centred) {
                *r += ci * cj;
            }
        }
    }
    for c in &mut cov {
        *c /= count;
    }
    let mut rng = SplitMix(0x0005_eed0_f9ca);
    let mut q: Vec<[f64; DESC_LEN]> = (0..dims)
        .map(|_| core::array::from_fn(|_| rng.unit() - 0.5))
        .collect();
    orthonormalise(&mut q);
    for _ in 0..PCA_ITERATIONS {
        for v in q.iter_mut() {
            *v = mat_vec(&cov, v);
        }
        orthonormalise(&mut q);
    }
    let mut ranked: Vec<(f64, [f64; DESC_LEN])> = q
        .into_iter()
        .map(|v| (dot(&v, &mat_vec(&cov, &v)), v))
        .collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    let top = ranked.first().map_or(0.0, |r| r.0.max(0.0));
    let scale = (3.5 * libm::sqrt(top) / 127.0) as f32;
    TrainedPca {
        mean: core::array::from_fn(|j| mean[j] as f32),
        basis: ranked
            .iter()
            .map(|(_, v)| core::array::from_fn(|j| v[j] as f32))
            .collect(),
        scale: if scale.is_finite() && scale > 0.0 {
            scale
        } else {
            1.0
        },
    }
}

impl TrainedPca {
    /// The first `dims` codes of `d`, as the reader's `Projector` computes them (the same
    /// `f32` arithmetic order is not guaranteed, so a code may differ by one step at a
    /// rounding boundary).
    pub(crate) fn project(&self, d: &[u8; DESC_LEN], dims: usize, out: &mut Vec<u8>) {
        for b in self.basis.iter().take(dims) {
            let v: f32 = b
                .iter()
                .zip(d)
                .zip(&self.mean)
                .map(|((&b, &x), &m)| b * (f32::from(x) - m))
                .sum();
            out.push(code(v / self.scale + 128.5));
        }
    }
}

fn mat_vec(m: &[f64], v: &[f64; DESC_LEN]) -> [f64; DESC_LEN] {
    core::array::from_fn(|i| dot_slice(&m[i * DESC_LEN..(i + 1) * DESC_LEN], v))
}

fn dot(a: &[f64; DESC_LEN], b: &[f64; DESC_LEN]) -> f64 {
    dot_slice(a, b)
}

fn dot_slice(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Modified Gram-Schmidt; a column that vanishes (rank-deficient data) is replaced by the
/// first axis vector that is independent of the columns before it.
fn orthonormalise(q: &mut [[f64; DESC_LEN]]) {
    for i in 0..q.len() {
        let (before, rest) = q.split_at_mut(i);
        let v = &mut rest[0];
        if !orthogonal_unit(v, before) {
            for axis in 0..DESC_LEN {
                *v = [0.0; DESC_LEN];
                v[axis] = 1.0;
                if orthogonal_unit(v, before) {
                    break;
                }
            }
        }
    }
}

/// Makes `v` a unit vector orthogonal to `basis` (twice, for round-off); false if it
/// (nearly) lies in their span.
fn orthogonal_unit(v: &mut [f64; DESC_LEN], basis: &[[f64; DESC_LEN]]) -> bool {
    let start = libm::sqrt(dot(v, v));
    for _ in 0..2 {
        for b in basis {
            let p = dot(v, b);
            for (a, x) in v.iter_mut().zip(b) {
                *a -= p * x;
            }
        }
    }
    let norm = libm::sqrt(dot(v, v));
    if norm <= 1e-9 * start.max(1e-300) || norm == 0.0 {
        return false;
    }
    for a in v.iter_mut() {
        *a /= norm;
    }
    true
}

/// Lloyd's k-means on rows of `dim` values: `lists` centroids trained on a seeded subsample
/// of at most `64 * lists` rows, random rows as the start, empty clusters restarted at a
/// random row. Returns the centroids (row-major) and every row's nearest centroid.
pub(crate) fn kmeans(
    rows: &[f32],
    dim: usize,
    lists: usize,
    iterations: usize,
    seed: u64,
) -> (Vec<f32>, Vec<u32>) {
    let n = rows.len() / dim.max(1);
    let mut rng = SplitMix(seed);
    let row = |i: usize| &rows[i * dim..(i + 1) * dim];
    let sample: Vec<usize> = if n <= 64 * lists {
        (0..n).collect()
    } else {
        (0..64 * lists).map(|_| rng.below(n)).collect()
    };
    let mut centroids: Vec<f32> = (0..lists)
        .flat_map(|_| row(sample[rng.below(sample.len())]).iter().copied())
        .collect();
    let mut assigned = vec![0u32; sample.len()];
    for _ in 0..iterations {
        let blocks = Blocks::new(&centroids, dim);
        for (a, &i) in assigned.iter_mut().zip(&sample) {
            *a = blocks.nearest(row(i));
        }
        let mut sums = vec![0.0f64; lists * dim];
        let mut counts = vec![0usize; lists];
        for (&a, &i) in assigned.iter().zip(&sample) {
            let a = a as usize;
            counts[a] += 1;
            for (s, &v) in sums[a * dim..(a + 1) * dim].iter_mut().zip(row(i)) {
                *s += f64::from(v);
            }
        }
        for l in 0..lists {
            let c = &mut centroids[l * dim..(l + 1) * dim];
            if counts[l] == 0 {
                c.copy_from_slice(row(sample[rng.below(sample.len())]));
            } else {
                for (c, &s) in c.iter_mut().zip(&sums[l * dim..(l + 1) * dim]) {
                    *c = (s / counts[l] as f64) as f32;
                }
            }
        }
    }
    let blocks = Blocks::new(&centroids, dim);
    let all = (0..n).map(|i| blocks.nearest(row(i))).collect();
    (centroids, all)
}

/// Centroids transposed in blocks of [`LANES`]: value `j` of centroids `LANES b..LANES (b + 1)`
/// side by side, so that one row meets a whole block in each vector operation. The last
/// block is padded with far-away centroids that never win.
struct Blocks {
    values: Vec<[f32; LANES]>,
    dim: usize,
    count: usize,
}

const LANES: usize = 8;

impl Blocks {
    fn new(centroids: &[f32], dim: usize) -> Self {
        let count = centroids.len() / dim.max(1);
        let blocks = count.div_ceil(LANES);
        let mut values = vec![[1e18f32; LANES]; blocks * dim];
        for (l, c) in centroids.chunks_exact(dim).enumerate() {
            for (j, &v) in c.iter().enumerate() {
                values[(l / LANES) * dim + j][l % LANES] = v;
            }
        }
        Self { values, dim, count }
    }

    /// The nearest centroid to `v` (the first of equals).
    fn nearest(&self, v: &[f32]) -> u32 {
        let mut best = (f32::INFINITY, 0usize);
        for (b, block) in self.values.chunks_exact(self.dim.max(1)).enumerate() {
            let mut d = [0.0f32; LANES];
            for (column, &x) in block.iter().zip(v) {
                for (d, &c) in d.iter_mut().zip(column) {
                    let e = x - c;
                    *d += e * e;
                }
            }
            for (lane, &d) in d.iter().enumerate() {
                if d < best.0 {
                    best = (d, b * LANES + lane);
                }
            }
        }
        best.1.min(self.count.saturating_sub(1)) as u32
    }
}

/// Builds the implicit kd-tree over `codes` (rows of `dims`): returns the split nodes in
/// heap order and the permutation that puts the entries in leaf order.
pub(crate) fn kd_tree(codes: &[u8], dims: usize, depth: u8) -> (Vec<[u8; 2]>, Vec<u32>) {
    let n = codes.len() / dims.max(1);
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut nodes = vec![[0u8; 2]; (1usize << depth) - 1];
    for level in 0..u32::from(depth) {
        for pos in 0..(1usize << level) {
            let lo = ((pos as u64 * n as u64) >> level) as usize;
            let hi = (((pos as u64 + 1) * n as u64) >> level) as usize;
            let mid = (((2 * pos as u64 + 1) * n as u64) >> (level + 1)) as usize;
            let range = &mut order[lo..hi];
            // Split on the dimension of widest spread (variance).
            let mut best = (-1.0f64, 0usize);
            for d in 0..dims {
                let (mut s, mut s2) = (0.0f64, 0.0f64);
                for &e in range.iter() {
                    let v = f64::from(codes[e as usize * dims + d]);
                    s += v;
                    s2 += v * v;
                }
                let len = range.len().max(1) as f64;
                let var = s2 / len - (s / len) * (s / len);
                if var > best.0 {
                    best = (var, d);
                }
            }
            let dim = best.1;
            let threshold = if mid > lo && mid < hi {
                range.select_nth_unstable_by_key(mid - lo, |&e| codes[e as usize * dims + dim]);
                codes[range[mid - lo] as usize * dims + dim]
            } else {
                0
            };
            nodes[(1usize << level) - 1 + pos] = [dim as u8, threshold];
        }
    }
    (nodes, order)
}

/// The depth giving leaves of about `leaf` entries (each leaf keeps at least one).
pub(crate) fn kd_depth(entries: usize, leaf: usize) -> u8 {
    let mut depth = 0u8;
    while depth < crate::section::kd::MAX_DEPTH && (entries >> (depth + 1)) >= leaf.max(1) {
        depth += 1;
    }
    depth
}
