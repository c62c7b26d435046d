//! Separable Gaussian blur with OpenCV's kernel size and reflect-101 border.

use alloc::vec::Vec;

use floor_graph::cpu::{Isa, dispatch};

/// One half of a symmetric Gaussian kernel: `half[0]` is the centre tap, `half[k]` the weight
/// at offsets `+k` and `-k`.
#[derive(Clone, Debug, Default)]
pub(crate) struct Kernel {
    pub(crate) half: Vec<f32>,
}

impl Kernel {
    /// OpenCV's kernel for a float image: `ksize = round(8 sigma + 1) | 1`, weights
    /// `exp(-x^2 / (2 sigma^2))` normalised to sum 1 (computed in `f64`).
    #[cfg(test)]
    pub(crate) fn gaussian(sigma: f32) -> Self {
        Self::gaussian_extent(sigma, 4.0)
    }

    /// OpenCV's kernel reaching `extent` sigmas on each side: `ksize = round(2 extent sigma
    /// + 1) | 1` (OpenCV uses `extent` 4 for float images, 3 for 8-bit ones), weights
    /// `exp(-x^2 / (2 sigma^2))` normalised to sum 1 (computed in `f64`).
    pub(crate) fn gaussian_extent(sigma: f32, extent: f32) -> Self {
        let sigma = f64::from(sigma);
        let ksize = (libm::rint(sigma * 2.0 * f64::from(extent) + 1.0) as usize) | 1;
        let radius = ksize / 2;
        let scale = -0.5 / (sigma * sigma);
        let mut w: Vec<f64> = (0..=radius)
            .map(|k| libm::exp(scale * (k * k) as f64))
            .collect();
        let sum: f64 = w[0] + 2.0 * w[1..].iter().sum::<f64>();
        for v in &mut w {
            *v /= sum;
        }
        Self {
            half: w.into_iter().map(|v| v as f32).collect(),
        }
    }

    pub(crate) fn radius(&self) -> usize {
        self.half.len() - 1
    }
}

/// Index `i` folded into `0..n` as OpenCV's `BORDER_REFLECT_101` folds it (`-1 -> 1`,
/// `n -> n - 2`), repeatedly for offsets longer than the image.
pub(crate) fn reflect101(i: isize, n: usize) -> usize {
    if n <= 1 {
        return 0;
    }
    let last = n as isize - 1;
    let mut i = i;
    loop {
        if i < 0 {
            i = -i;
        } else if i > last {
            i = 2 * last - i;
        } else {
            return i as usize;
        }
    }
}

/// Reusable row buffer for [`blur`].
#[derive(Clone, Debug, Default)]
pub(crate) struct BlurScratch {
    row: Vec<f32>,
    pairs: Vec<(usize, usize)>,
}

/// Lanes accumulated in registers per step of the wide inner loop (eight AVX registers).
const LANES: usize = 64;
/// Lanes per step of the narrow loop, for rows shorter than [`LANES`] (one AVX register).
const NARROW: usize = 8;

/// Largest kernel radius (`sigma <= 16` gives at most 64).
const MAX_RADIUS: usize = 64;

/// `out[x..x + L]` of [`symmetric_sum`], the sums kept in registers.
#[inline(always)]
fn block<const L: usize>(
    out: &mut [f32],
    base: &[f32],
    centre: usize,
    k: &[f32],
    pairs: &[(usize, usize)],
    x: usize,
) {
    let mut acc = [0.0f32; L];
    for (a, &c) in acc.iter_mut().zip(&base[centre + x..centre + x + L]) {
        *a = k[0] * c;
    }
    for (&kt, &(pa, pb)) in k[1..].iter().zip(pairs) {
        let (ra, rb) = (&base[pa + x..pa + x + L], &base[pb + x..pb + x + L]);
        for ((a, &p), &q) in acc.iter_mut().zip(ra).zip(rb) {
            *a += kt * (p + q);
        }
    }
    out[x..x + L].copy_from_slice(&acc);
}

/// `out[x..x + L]` of [`symmetric_sum`] with fused multiply-adds where `isa` has them
/// (x86-64-v3, chosen at run time: [`floor_graph::cpu`]), else [`block`].
#[inline(always)]
fn fast_block<const L: usize, I: Isa>(
    isa: I,
    out: &mut [f32],
    base: &[f32],
    centre: usize,
    k: &[f32],
    pairs: &[(usize, usize)],
    x: usize,
) {
    #[cfg(target_arch = "x86_64")]
    if L.is_multiple_of(8) && isa.x86_v3().is_some() {
        // SAFETY: the `X86V3` token exists only on a CPU with AVX2 and FMA (it is made by
        // asking the CPU), a superset of the AVX and FMA that `fma::block` requires.
        #[allow(unsafe_code)]
        unsafe {
            fma::block::<L>(out, base, centre, k, pairs, x);
        }
        return;
    }
    let _ = isa;
    block::<L>(out, base, centre, k, pairs, x);
}

/// The AVX + FMA block: per tap one `vaddps` and one `vfmadd` per eight lanes instead of
/// an add, a multiply and an add (a third fewer floating-point operations in the blur).
/// Bit for bit [`block`] with every `acc += k * s` rounded once, as `libm::fmaf` rounds
/// it (tested against that reference). Compiled on every x86-64 build; run only where
/// the CPU has AVX and FMA ([`fast_block`]).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod fma {
    use core::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps,
        _mm256_setzero_ps, _mm256_storeu_ps,
    };

    /// Eight floats from `s[at..at + 8]`.
    #[inline]
    #[target_feature(enable = "avx")]
    fn load(s: &[f32], at: usize) -> __m256 {
        let s = &s[at..at + 8];
        // SAFETY: `s` is a bounds-checked slice of exactly eight floats; `loadu` has no
        // alignment requirement.
        unsafe { _mm256_loadu_ps(s.as_ptr()) }
    }

    /// `v` into `s[at..at + 8]`.
    #[inline]
    #[target_feature(enable = "avx")]
    fn store(s: &mut [f32], at: usize, v: __m256) {
        let s = &mut s[at..at + 8];
        // SAFETY: `s` is a bounds-checked, exclusively borrowed slice of exactly eight
        // floats; `storeu` has no alignment requirement.
        unsafe { _mm256_storeu_ps(s.as_mut_ptr(), v) }
    }

    /// `out[x..x + L]` of `symmetric_sum`, `L` a multiple of 8 (at most 64: eight
    /// accumulators in registers).
    #[inline]
    #[target_feature(enable = "avx,fma")]
    pub(super) fn block<const L: usize>(
        out: &mut [f32],
        base: &[f32],
        centre: usize,
        k: &[f32],
        pairs: &[(usize, usize)],
        x: usize,
    ) {
        let mut acc = [_mm256_setzero_ps(); 8];
        let acc = &mut acc[..L / 8];
        let centre = &base[centre + x..centre + x + L];
        let k0 = _mm256_set1_ps(k[0]);
        for (v, a) in acc.iter_mut().enumerate() {
            *a = _mm256_mul_ps(k0, load(centre, 8 * v));
        }
        for (&kt, &(pa, pb)) in k[1..].iter().zip(pairs) {
            let (ra, rb) = (&base[pa + x..pa + x + L], &base[pb + x..pb + x + L]);
            let kv = _mm256_set1_ps(kt);
            for (v, a) in acc.iter_mut().enumerate() {
                let sum = _mm256_add_ps(load(ra, 8 * v), load(rb, 8 * v));
                *a = _mm256_fmadd_ps(kv, sum, *a);
            }
        }
        let out = &mut out[x..x + L];
        for (v, &a) in acc.iter().enumerate() {
            store(out, 8 * v, a);
        }
    }
}

/// `out[x] = k[0] * c[x] + sum_t k[t] * (a_t[x] + b_t[x])` over whole rows, where `c`,
/// `a_t` and `b_t` are the rows of `base` starting at `centre` and `pairs[t - 1] = (a, b)`,
/// each at least `out.len()` long. The sums stay in registers per block of [`LANES`]
/// columns. A row that is not a multiple of the block ends with one block flush with its
/// end, overlapping the one before: every output is computed by the same operations in the
/// same order wherever its block starts, so the overlap rewrites identical values, and no
/// column runs in the slow scalar loop (only rows shorter than [`NARROW`] do).
#[inline(always)]
fn symmetric_sum<I: Isa>(
    isa: I,
    out: &mut [f32],
    base: &[f32],
    centre: usize,
    k: &[f32],
    pairs: &[(usize, usize)],
) {
    let w = out.len();
    if w >= LANES {
        for b in 0..w / LANES {
            fast_block::<LANES, I>(isa, out, base, centre, k, pairs, b * LANES);
        }
        if !w.is_multiple_of(LANES) {
            fast_block::<LANES, I>(isa, out, base, centre, k, pairs, w - LANES);
        }
    } else if w >= NARROW {
        for b in 0..w / NARROW {
            fast_block::<NARROW, I>(isa, out, base, centre, k, pairs, b * NARROW);
        }
        if !w.is_multiple_of(NARROW) {
            fast_block::<NARROW, I>(isa, out, base, centre, k, pairs, w - NARROW);
        }
    } else {
        for x in 0..w {
            block::<1>(out, base, centre, k, pairs, x);
        }
    }
}

/// Rows blurred per [`blur_rows`] call by the scale-space pipeline: the vertical pass runs
/// them strip by strip, so that the `2 r + ROWS` source rows of a 64-column strip are read
/// from L2 once and then `ROWS - 1` more times from L1 (one row at a time, each source row
/// would be fetched `2 r + 1` times from L2).
pub(crate) const ROWS: usize = 4;

/// Rows `y0 .. y0 + n` of the packed `w x h` image `src` blurred with `kernel` in both
/// directions, into `out` (`n` rows of `w` pixels): the vertical pass into padded rows,
/// then the horizontal pass. Reads rows `y0 - r ..= y0 + n - 1 + r` of `src` (reflected at
/// the borders), so that an image can be blurred a few rows at a time as soon as the rows
/// it needs exist. Every output is computed by the same operations in the same order
/// whatever `y0` and `n` are (bit-identical to one row at a time).
///
/// Compiled for the best instruction set this CPU has ([`floor_graph::cpu::dispatch`]): on an
/// x86-64 CPU with FMA every `acc += k * s` of a block of at least 8 columns is rounded once,
/// elsewhere twice, so the last bits of the result depend on the CPU.
#[allow(clippy::too_many_arguments)]
pub(crate) fn blur_rows(
    src: &[f32],
    out: &mut [f32],
    y0: usize,
    n: usize,
    w: usize,
    h: usize,
    kernel: &Kernel,
    scratch: &mut BlurScratch,
) {
    dispatch(BlurRows {
        src,
        out,
        y0,
        n,
        w,
        h,
        kernel,
        scratch,
    });
}

/// [`blur_rows`] as a [`floor_graph::cpu::Kernel`].
struct BlurRows<'a> {
    src: &'a [f32],
    out: &'a mut [f32],
    y0: usize,
    n: usize,
    w: usize,
    h: usize,
    kernel: &'a Kernel,
    scratch: &'a mut BlurScratch,
}

impl floor_graph::cpu::Kernel for BlurRows<'_> {
    type Output = ();

    #[inline(always)]
    fn run<I: Isa>(self, isa: I) {
        let Self {
            src,
            out,
            y0,
            n,
            w,
            h,
            kernel,
            scratch,
        } = self;
        blur_rows_with(isa, src, out, y0, n, w, h, kernel, scratch);
    }
}

/// [`blur_rows`] compiled for `isa`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn blur_rows_with<I: Isa>(
    isa: I,
    src: &[f32],
    out: &mut [f32],
    y0: usize,
    n: usize,
    w: usize,
    h: usize,
    kernel: &Kernel,
    scratch: &mut BlurScratch,
) {
    let r = radius(kernel);
    let k = &kernel.half[..=r];
    let ws = w + 2 * r;
    if scratch.row.len() < n * ws {
        scratch.row.resize(n * ws, 0.0);
    }
    let rows = &mut scratch.row[..n * ws];
    let pairs = &mut scratch.pairs;
    pairs.clear();
    for y in y0..y0 + n {
        pairs.extend((1..=r).map(|t| {
            let ya = reflect101(y as isize - t as isize, h);
            let yb = reflect101((y + t) as isize, h);
            (ya * w, yb * w)
        }));
    }
    if w >= LANES {
        // Strip by strip (the same blocks as `symmetric_sum`), each strip through every row.
        let last = w - LANES;
        let mut x = 0;
        loop {
            let x_at = x.min(last);
            for (j, row) in rows.chunks_exact_mut(ws).enumerate() {
                let p = &pairs[j * r..(j + 1) * r];
                fast_block::<LANES, I>(isa, &mut row[r..r + w], src, (y0 + j) * w, k, p, x_at);
            }
            if x_at == last {
                break;
            }
            x += LANES;
        }
    } else {
        for (j, row) in rows.chunks_exact_mut(ws).enumerate() {
            let p = &pairs[j * r..(j + 1) * r];
            symmetric_sum(isa, &mut row[r..r + w], src, (y0 + j) * w, k, p);
        }
    }
    pairs.clear();
    pairs.extend((1..=r).map(|t| (r - t, r + t)));
    for (row, out) in rows.chunks_exact_mut(ws).zip(out.chunks_exact_mut(w)) {
        for t in 1..=r {
            row[r - t] = row[r + reflect101(-(t as isize), w)];
            row[r + w - 1 + t] = row[r + reflect101((w - 1 + t) as isize, w)];
        }
        symmetric_sum(isa, out, row, r, k, pairs);
    }
}

/// Row `y` of `src` blurred, as [`blur_rows`] with one row.
#[cfg(test)]
pub(crate) fn blur_row(
    src: &[f32],
    out: &mut [f32],
    y: usize,
    w: usize,
    h: usize,
    kernel: &Kernel,
    scratch: &mut BlurScratch,
) {
    blur_rows(src, &mut out[..w], y, 1, w, h, kernel, scratch);
}

/// The radius [`blur_rows`] uses for `kernel` (at most [`MAX_RADIUS`]).
pub(crate) fn radius(kernel: &Kernel) -> usize {
    kernel.radius().min(MAX_RADIUS)
}

/// Blurs the packed `w x h` image `src` into `dst` (same size), row by row.
#[cfg(test)]
pub(crate) fn blur(
    src: &[f32],
    dst: &mut [f32],
    w: usize,
    h: usize,
    kernel: &Kernel,
    scratch: &mut BlurScratch,
) {
    for (y, out) in dst.chunks_exact_mut(w).take(h).enumerate() {
        blur_row(src, out, y, w, h, kernel, scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_matches_opencv_size_and_sums_to_one() {
        // OpenCV: ksize = cvRound(sigma * 8 + 1) | 1 for float images.
        for (sigma, ksize) in [(1.6f32, 15usize), (1.2262735, 11), (3.0887, 27), (0.8, 7)] {
            let k = Kernel::gaussian(sigma);
            assert_eq!(2 * k.radius() + 1, ksize, "sigma {sigma}");
            let sum: f32 = k.half[0] + 2.0 * k.half[1..].iter().sum::<f32>();
            assert!((sum - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn reflect101_folds_like_opencv() {
        assert_eq!(reflect101(-1, 5), 1);
        assert_eq!(reflect101(-2, 5), 2);
        assert_eq!(reflect101(5, 5), 3);
        assert_eq!(reflect101(6, 5), 2);
        assert_eq!(reflect101(-7, 3), 1); // -7 -> 7 -> -3 -> 3 -> 1
        assert_eq!(reflect101(4, 1), 0);
    }

    /// The separable blur against a direct 2-D sum with the same border rule.
    #[test]
    fn blur_matches_direct_convolution() {
        let (w, h) = (23usize, 9usize);
        let src: Vec<f32> = (0..w * h).map(|i| ((i * 7919) % 251) as f32).collect();
        let kernel = Kernel::gaussian(1.9);
        let mut dst = vec![0.0; w * h];
        blur(&src, &mut dst, w, h, &kernel, &mut BlurScratch::default());
        let r = kernel.radius() as isize;
        let wt = |d: isize| kernel.half[d.unsigned_abs()];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0f64;
                for dy in -r..=r {
                    for dx in -r..=r {
                        let yy = reflect101(y as isize + dy, h);
                        let xx = reflect101(x as isize + dx, w);
                        acc += f64::from(wt(dy) * wt(dx) * src[yy * w + xx]);
                    }
                }
                let got = f64::from(dst[y * w + x]);
                assert!((got - acc).abs() < 1e-3, "({x},{y}) {got} vs {acc}");
            }
        }
    }
    /// The blocked rows (full blocks, the overlapping last block, the narrow and scalar
    /// paths) give exactly what one plain loop per pixel gives with the same operations,
    /// with each instruction set this CPU has.
    #[test]
    fn blocked_rows_equal_a_plain_loop() {
        blocked_rows_equal_a_plain_loop_with(floor_graph::cpu::Baseline);
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = floor_graph::cpu::X86V3::detect() {
            blocked_rows_equal_a_plain_loop_with(v3);
        }
    }

    fn blocked_rows_equal_a_plain_loop_with<I: Isa>(isa: I) {
        let kernel = Kernel::gaussian(2.3);
        let r = kernel.radius();
        let k = &kernel.half;
        for w in [1usize, 5, 8, 13, 63, 64, 65, 71, 128, 129, 200] {
            let rows: Vec<Vec<f32>> = (0..2 * r + 1)
                .map(|t| {
                    (0..w)
                        .map(|x| ((x * 31 + t * 17) % 97) as f32 * 1.7)
                        .collect()
                })
                .collect();
            let base: Vec<f32> = rows.concat();
            let pairs: Vec<(usize, usize)> = (1..=r).map(|t| ((r - t) * w, (r + t) * w)).collect();
            let mut out = vec![0.0; w];
            symmetric_sum(isa, &mut out, &base, r * w, k, &pairs);
            // With AVX + FMA every lane of a block of at least 8 rounds `acc + k * s` once.
            #[cfg(target_arch = "x86_64")]
            let fused = isa.x86_v3().is_some() && w >= NARROW;
            #[cfg(not(target_arch = "x86_64"))]
            let fused = false;
            for x in 0..w {
                let mut acc = k[0] * rows[r][x];
                for t in 1..=r {
                    let sum = rows[r - t][x] + rows[r + t][x];
                    acc = if fused {
                        libm::fmaf(k[t], sum, acc)
                    } else {
                        acc + k[t] * sum
                    };
                }
                assert_eq!(out[x].to_bits(), acc.to_bits(), "w {w} x {x}");
            }
        }
    }
}
