//! The 4x4x8 descriptor with trilinear interpolation, normalise - clip at 0.2 - renormalise
//! and quantisation to `u8` (OpenCV's `calcSIFTDescriptor`).

use crate::fastmath::{atan2_deg, exp_neg, floor_small, small_int, sqrt};
use crate::prefetch::prefetch_row;
use alloc::vec::Vec;
use floor_graph::cpu::{Isa, Kernel, dispatch};
use floor_graph::{DESCRIPTOR_LEN, Descriptor};

/// Spatial cells per side (`SIFT_DESCR_WIDTH`).
const D: usize = 4;
/// Orientation bins per cell (`SIFT_DESCR_HIST_BINS`).
const N: usize = 8;
/// Cell width in units of the keypoint scale (`SIFT_DESCR_SCL_FCTR`).
const SCL_FCTR: f32 = 3.0;
/// Clip of the normalised histogram (`SIFT_DESCR_MAG_THR`).
const MAG_THR: f32 = 0.2;
/// Scale before quantisation (`SIFT_INT_DESCR_FCTR`).
const INT_FCTR: f32 = 512.0;
/// Largest sampling radius (pixels of the octave image); OpenCV clamps to the image
/// diagonal, which our size limit keeps below this anyway.
const MAX_RADIUS: usize = 1024;

/// Rows fetched ahead in the window loop.
const PREFETCH_ROWS: isize = 6;

/// Where and how to sample one descriptor, in the octave's pixel frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Site {
    /// Sub-pixel position.
    pub(crate) x: f32,
    pub(crate) y: f32,
    /// OpenCV's keypoint angle, degrees.
    pub(crate) angle_deg: f32,
    /// Keypoint scale in the octave (`size / 2`).
    pub(crate) scale: f32,
    /// Centre the grid on the rounded position, as OpenCV does.
    pub(crate) rounded_centre: bool,
    /// Sample every `stride`-th row and column of the window: 1 (every pixel, as OpenCV) or
    /// 2 (larger values are taken as 2).
    pub(crate) stride: usize,
}

/// Reusable row buffers for [`describe`].
#[derive(Clone, Debug, Default)]
pub(crate) struct DescribeScratch {
    wx: Vec<f32>,
    jx: Vec<f32>,
    rfrac: Vec<f32>,
    cfrac: Vec<f32>,
    obin: Vec<f32>,
    mag: Vec<f32>,
    cell: Vec<u32>,
    /// A strided row's samples gathered: left (and so right) neighbours, up and down ones.
    gathered: [Vec<f32>; 3],
}

/// Cells per side of the histogram with one guard cell on each side (samples in the grid's
/// outer half cells spill into them).
const HW: usize = D + 2;
/// Histogram cells with guards.
const CELLS: usize = HW * HW;
/// Highest cell a sample's 2x2 neighbourhood may start at.
const LAST_CELL: usize = CELLS - HW - 2;

/// Orientation weights of a sample at (circular) bin `ob` in `[0, N]`: `1 - |ob - b|` for
/// the two bins `b` around it (bin `N` is bin 0), 0 for the others.
#[inline(always)]
fn orientation_weights(ob: f32) -> [f32; N] {
    let mut v = [0.0f32; N];
    for (b, v) in v.iter_mut().enumerate() {
        let d = (ob - b as f32).abs();
        let d = if N as f32 - d < d { N as f32 - d } else { d };
        let t = 1.0 - d;
        *v = if t > 0.0 { t } else { 0.0 };
    }
    v
}

/// `hist[cell] += weight * o`, eight bins at once.
#[inline(always)]
fn add_scaled(hist: &mut [f32; N], weight: f32, o: &[f32; N]) {
    for (h, &v) in hist.iter_mut().zip(o) {
        *h += weight * v;
    }
}

/// Adds one sample to its 2x2 cells (starting at `cell`) and two orientation bins.
#[inline(always)]
fn scatter(hist: &mut [[f32; N]; CELLS], cell: u32, mag: f32, rf: f32, cf: f32, ob: f32) {
    let cell = (cell as usize).min(LAST_CELL);
    let o = orientation_weights(ob);
    let v_r1 = mag * rf;
    let v_r0 = mag - v_r1;
    let v_rc11 = v_r1 * cf;
    let v_rc10 = v_r1 - v_rc11;
    let v_rc01 = v_r0 * cf;
    let v_rc00 = v_r0 - v_rc01;
    add_scaled(&mut hist[cell], v_rc00, &o);
    add_scaled(&mut hist[cell + 1], v_rc01, &o);
    add_scaled(&mut hist[cell + HW], v_rc10, &o);
    add_scaled(&mut hist[cell + HW + 1], v_rc11, &o);
}

/// Computes the descriptor of `site` in the `w x h` Gaussian image `img`.
///
/// Unless `site.rounded_centre`, the grid is centred on the sub-pixel position (as in Lowe's
/// paper), not on the rounded one as in OpenCV: offsets are `j - frac(x)`.
///
/// With `site.stride = s > 1` only the pixels at offsets that are multiples of `s` from the
/// rounded centre are sampled (`1 / s^2` of the work). The layer image of a keypoint is
/// blurred by at least 1.6 (2 for detected scales) octave pixels, so a stride of 2 stays
/// below its Nyquist limit: the Gaussian keeps 0.7% of the amplitude at the stride's
/// Nyquist frequency, and the histograms lose samples, not detail.
///
/// Each row is done in two passes: a branch-free one over the columns that can reach the
/// grid (rotation, cell, gradient, angle, weighted magnitude, zero outside the grid) that
/// vectorises, then the trilinear scatter of the samples, eight orientation bins per cell
/// at once, into two histograms in turn (consecutive samples mostly hit the same cells:
/// two copies halve the chains of dependent additions), summed at the end.
///
/// Compiled for the best instruction set the CPU has ([`floor_graph::cpu::dispatch`]), with
/// the same results on every CPU (no fused multiply-adds).
pub(crate) fn describe(
    img: &[f32],
    w: usize,
    h: usize,
    site: Site,
    scratch: &mut DescribeScratch,
) -> Descriptor {
    dispatch(Describe {
        img,
        w,
        h,
        site,
        scratch,
    })
}

/// [`describe`] as a [`Kernel`].
struct Describe<'a> {
    img: &'a [f32],
    w: usize,
    h: usize,
    site: Site,
    scratch: &'a mut DescribeScratch,
}

impl Kernel for Describe<'_> {
    type Output = Descriptor;

    #[inline(always)]
    fn run<I: Isa>(self, _isa: I) -> Descriptor {
        let Self {
            img,
            w,
            h,
            site,
            scratch,
        } = self;
        describe_body(img, w, h, site, scratch)
    }
}

#[inline(always)]
fn describe_body(
    img: &[f32],
    w: usize,
    h: usize,
    site: Site,
    scratch: &mut DescribeScratch,
) -> Descriptor {
    // Strides 1 and 2 are implemented (`SiftConfig::validate` allows no other); each gets
    // its own copy of the loops, with the stride a constant in them.
    if site.stride >= 2 {
        describe_strided::<2>(img, w, h, site, scratch)
    } else {
        describe_strided::<1>(img, w, h, site, scratch)
    }
}

/// [`describe`] with the sampling stride `ST`, 1 or 2.
#[inline(always)]
fn describe_strided<const ST: usize>(
    img: &[f32],
    w: usize,
    h: usize,
    site: Site,
    scratch: &mut DescribeScratch,
) -> Descriptor {
    let mut ori = 360.0 - site.angle_deg;
    if (ori - 360.0).abs() < f32::EPSILON {
        ori = 0.0;
    }
    let pc = libm::rintf(site.x);
    let pr = libm::rintf(site.y);
    let (fx, fy) = if site.rounded_centre {
        (0.0, 0.0)
    } else {
        (site.x - pc, site.y - pr)
    };
    let (pc, pr) = (pc as isize, pr as isize);
    let theta = ori * (core::f32::consts::PI / 180.0);
    let hist_width = SCL_FCTR * site.scale;
    let diag = libm::sqrt((w * w + h * h) as f64) as usize;
    let radius = (libm::rintf(hist_width * core::f32::consts::SQRT_2 * (D as f32 + 1.0) * 0.5)
        .max(0.0) as usize)
        .min(diag)
        .min(MAX_RADIUS);
    let cos_t = libm::cosf(theta) / hist_width;
    let sin_t = libm::sinf(theta) / hist_width;
    let bins_per_deg = N as f32 / 360.0;
    let exp_scale = -1.0 / (D as f32 * D as f32 * 0.5);
    let half = D as f32 / 2.0 - 0.5;

    let mut hists = [[[0.0f32; N]; CELLS]; 2];

    let rad = radius as isize;
    let st = ST as isize;
    // First and last sampled rows and columns: offsets from the centre that are multiples
    // of the stride.
    let r_lo = align_up((pr - rad).max(1), pr, st);
    let r_hi = (pr + rad).min(h as isize - 2);
    let c_lo = align_up((pc - rad).max(1), pc, st);
    let c_hi = (pc + rad).min(w as isize - 2);
    if r_lo > r_hi || c_lo > c_hi {
        return quantise(&mut [0.0; DESCRIPTOR_LEN]);
    }
    let m = ((c_hi - c_lo) / st + 1) as usize;
    let inv_hw2 = 1.0 / (hist_width * hist_width);
    // The Gaussian window is separable: |rotated offset|^2 = (i^2 + j^2) / hist_width^2.
    let s = scratch;
    s.jx.clear();
    s.jx.extend((0..m as isize).map(|k| (c_lo + k * st - pc) as f32 - fx));
    s.wx.clear();
    s.wx.extend(s.jx.iter().map(|&j| exp_neg(j * j * inv_hw2 * -exp_scale)));
    for v in [&mut s.rfrac, &mut s.cfrac, &mut s.obin, &mut s.mag] {
        v.clear();
        v.resize(m, 0.0);
    }
    s.cell.clear();
    s.cell.resize(m, 0);
    if st > 1 {
        for g in &mut s.gathered {
            g.clear();
            g.resize(m + 1, 0.0);
        }
    }
    // Rows `r - 1 ..= r + 1` are read at row `r`: fetch ahead of use, every row once (a
    // strided window still reads every row, as a neighbour or as a sample).
    let span_cols = (c_lo as usize - 1, c_lo as usize + (m - 1) * st as usize + 2);
    let fetch = |r: isize| {
        if r <= r_hi + 1 {
            let ru = r as usize;
            prefetch_row(&img[ru * w + span_cols.0..ru * w + span_cols.1]);
        }
    };
    for r in r_lo - 1..(r_lo - 1 + PREFETCH_ROWS).min(r_hi + 2) {
        fetch(r);
    }
    for r in (r_lo..=r_hi).step_by(ST) {
        for q in 0..st {
            fetch(r + PREFETCH_ROWS - 1 + q);
        }
        let i = (r - pr) as f32 - fy;
        let wy = exp_neg(i * i * inv_hw2 * -exp_scale);
        let ru = r as usize;
        let cl = c_lo as usize;
        let (r_base, c_base) = (-i * sin_t + half, i * cos_t + half);
        // Only the columns whose rotated position can fall inside the grid (one column of
        // margin; the exact test stays below).
        let j_first = s.jx[0];
        let (a0, a1) = span(cos_t, r_base, j_first, ST, m);
        let (b0, b1) = span(sin_t, c_base, j_first, ST, m);
        let (k0, k1) = (a0.max(b0), a1.min(b1));
        if k0 >= k1 {
            continue;
        }
        let (k0, k1) = pad_to_lanes(k0, k1, m);
        let geometry = RowGeometry {
            cos_t,
            sin_t,
            r_base,
            c_base,
            ori,
            bins_per_deg,
            wy,
        };
        let out = RowSamples {
            rfrac: &mut s.rfrac[k0..k1],
            cfrac: &mut s.cfrac[k0..k1],
            obin: &mut s.obin[k0..k1],
            mag: &mut s.mag[k0..k1],
            cell: &mut s.cell[k0..k1],
        };
        let (jx, wx) = (&s.jx[k0..k1], &s.wx[k0..k1]);
        let px: [&[f32]; 4] = if ST == 1 {
            let row = &img[ru * w + cl - 1..ru * w + cl + m + 1];
            let up = &img[(ru - 1) * w + cl..(ru - 1) * w + cl + m];
            let down = &img[(ru + 1) * w + cl..(ru + 1) * w + cl + m];
            [
                &row[k0..k1],
                &row[k0 + 2..k1 + 2],
                &up[k0..k1],
                &down[k0..k1],
            ]
        } else {
            // Columns `c = cl + 2 k` for `k` in `k0..k1`: with a stride of 2 the right
            // neighbour of sample `k` is the left neighbour of sample `k + 1`.
            let n = k1 - k0;
            let c0 = cl + 2 * k0;
            let [gl, gu, gd] = &mut s.gathered;
            let every_other = |dst: &mut [f32], src: &[f32]| {
                for (d, &v) in dst.iter_mut().zip(src.iter().step_by(2)) {
                    *d = v;
                }
            };
            every_other(&mut gl[..=n], &img[ru * w + c0 - 1..ru * w + c0 + 2 * n]);
            every_other(
                &mut gu[..n],
                &img[(ru - 1) * w + c0..(ru - 1) * w + c0 + 2 * n],
            );
            every_other(
                &mut gd[..n],
                &img[(ru + 1) * w + c0..(ru + 1) * w + c0 + 2 * n],
            );
            [&gl[..n], &gl[1..=n], &gu[..n], &gd[..n]]
        };
        sample_row(out, &geometry, jx, wx, px);
        let [ha, hb] = &mut hists;
        // Samples `k0, k0 + 2, ...` into `ha`, the others into `hb`; zipped slices, so that
        // the loop has no bounds checks.
        let (mag, cell) = (&s.mag[k0..k1], &s.cell[k0..k1]);
        let (rf, cf, ob) = (&s.rfrac[k0..k1], &s.cfrac[k0..k1], &s.obin[k0..k1]);
        let pairs = mag
            .chunks_exact(2)
            .zip(cell.chunks_exact(2))
            .zip(rf.chunks_exact(2).zip(cf.chunks_exact(2)))
            .zip(ob.chunks_exact(2));
        for (((m, c), (r, f)), o) in pairs {
            if m[0] > 0.0 {
                scatter(ha, c[0], m[0], r[0], f[0], o[0]);
            }
            if m[1] > 0.0 {
                scatter(hb, c[1], m[1], r[1], f[1], o[1]);
            }
        }
        if (k1 - k0) % 2 == 1 {
            let k = k1 - 1;
            if s.mag[k] > 0.0 {
                scatter(ha, s.cell[k], s.mag[k], s.rfrac[k], s.cfrac[k], s.obin[k]);
            }
        }
    }

    let mut dst = [0.0f32; DESCRIPTOR_LEN];
    for i in 0..D {
        for j in 0..D {
            let c = (i + 1) * HW + (j + 1);
            for ((o, &a), &b) in dst[(i * D + j) * N..(i * D + j + 1) * N]
                .iter_mut()
                .zip(&hists[0][c])
                .zip(&hists[1][c])
            {
                *o = a + b;
            }
        }
    }
    quantise(&mut dst)
}

/// The smallest `v >= lo` with `v - centre` a multiple of `step` (`step >= 1`).
fn align_up(lo: isize, centre: isize, step: isize) -> isize {
    lo + (centre - lo).rem_euclid(step)
}

/// What a window row's samples need besides their pixels.
struct RowGeometry {
    cos_t: f32,
    sin_t: f32,
    r_base: f32,
    c_base: f32,
    ori: f32,
    bins_per_deg: f32,
    /// The row's Gaussian weight.
    wy: f32,
}

/// Per-sample outputs of a row, all of one length.
struct RowSamples<'s> {
    rfrac: &'s mut [f32],
    cfrac: &'s mut [f32],
    obin: &'s mut [f32],
    mag: &'s mut [f32],
    cell: &'s mut [u32],
}

/// The branch-free per-sample pass of one row: rotated grid position, cell, gradient
/// orientation bin and weighted magnitude (0 outside the grid). `px` holds each sample's
/// left, right, up and down neighbours.
#[inline(always)]
fn sample_row(out: RowSamples<'_>, g: &RowGeometry, jx: &[f32], wx: &[f32], px: [&[f32]; 4]) {
    let [left, right, up, down] = px;
    for ((((((((rf, cf), ob), m2), cell), &wx), &u), &d), (&j, (&left, &right))) in out
        .rfrac
        .iter_mut()
        .zip(out.cfrac.iter_mut())
        .zip(out.obin.iter_mut())
        .zip(out.mag.iter_mut())
        .zip(out.cell.iter_mut())
        .zip(wx)
        .zip(up)
        .zip(down)
        .zip(jx.iter().zip(left.iter().zip(right)))
    {
        let cbin = j * g.cos_t + g.r_base;
        let rbin = j * g.sin_t + g.c_base;
        let inside = (rbin > -1.0) & (rbin < D as f32) & (cbin > -1.0) & (cbin < D as f32);
        let dx = right - left;
        let dy = u - d;
        let obin = (atan2_deg(dy, dx) - g.ori) * g.bins_per_deg;
        *ob = if obin < 0.0 { obin + N as f32 } else { obin };
        let r0 = floor_small(rbin);
        let c0 = floor_small(cbin);
        *rf = rbin - r0;
        *cf = cbin - c0;
        // Cell of (r0, c0) in the guarded grid; clamped so that any input (even NaN, which
        // compares false) gives an index in range.
        let cf0 = (r0 + 1.0) * HW as f32 + (c0 + 1.0);
        let cf0 = if cf0 > 0.0 { cf0 } else { 0.0 };
        let cf0 = if cf0 < LAST_CELL as f32 {
            cf0
        } else {
            LAST_CELL as f32
        };
        *cell = small_int(cf0);
        // Weighted magnitude; 0 outside the grid (such samples add nothing).
        let mag = sqrt(dx * dx + dy * dy) * (g.wy * wx);
        *m2 = if inside { mag } else { 0.0 };
    }
}

/// Lanes of the vectorised per-sample pass (AVX: eight floats).
const SAMPLE_LANES: usize = 8;

/// `k0..k1` widened within `0..m` to a multiple of [`SAMPLE_LANES`] where `m` allows, so
/// that the per-sample pass runs whole vectors and never its scalar remainder loop (which
/// costs several vectors' time per sample). The extra columns are outside the grid (the
/// range is already a superset of the inside ones): they get weight 0 and are skipped.
fn pad_to_lanes(k0: usize, k1: usize, m: usize) -> (usize, usize) {
    let len = (k1 - k0).div_ceil(SAMPLE_LANES) * SAMPLE_LANES;
    if len > m {
        return (k0, k1);
    }
    let hi = (k0 + len).min(m);
    (hi - len, hi)
}

/// The index range `k` in `0..m` where `-1 < a * (j_first + step * k) + base < D` may hold
/// (widened by one on each side).
fn span(a: f32, base: f32, j_first: f32, step: usize, m: usize) -> (usize, usize) {
    if a.abs() < 1e-12 {
        return if base > -1.0 && base < D as f32 {
            (0, m)
        } else {
            (0, 0)
        };
    }
    let step = step as f32;
    let t1 = ((-1.0 - base) / a - j_first) / step;
    let t2 = ((D as f32 - base) / a - j_first) / step;
    let (lo, hi) = (t1.min(t2), t1.max(t2));
    let k0 = (libm::floorf(lo) - 1.0).clamp(0.0, m as f32) as usize;
    let k1 = (libm::ceilf(hi) + 2.0).clamp(0.0, m as f32) as usize;
    (k0, k1)
}

/// Normalise, clip at `0.2 * norm`, renormalise to 512 and round to `u8` with saturation,
/// as OpenCV does (its `saturate_cast<uchar>` rounds half to even).
#[inline(always)]
fn quantise(dst: &mut [f32; DESCRIPTOR_LEN]) -> Descriptor {
    let nrm2: f32 = dst.iter().map(|v| v * v).sum();
    let thr = libm::sqrtf(nrm2) * MAG_THR;
    let mut nrm2 = 0.0f32;
    for v in dst.iter_mut() {
        *v = v.min(thr);
        nrm2 += *v * *v;
    }
    let scale = INT_FCTR / libm::sqrtf(nrm2).max(f32::EPSILON);
    let mut out = [0u8; DESCRIPTOR_LEN];
    for (o, &v) in out.iter_mut().zip(dst.iter()) {
        *o = libm::rintf(v * scale).clamp(0.0, 255.0) as u8;
    }
    Descriptor(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantise_clips_and_saturates() {
        let mut d = [0.0f32; DESCRIPTOR_LEN];
        d[0] = 10.0;
        d[1] = 1.0;
        let q = quantise(&mut d);
        // After the clip at 0.2 * |d| the first bin dominates: 512 * its share saturates.
        assert_eq!(q.0[0], 255);
        assert!(q.0[1] > 0 && q.0[2..].iter().all(|&v| v == 0));
        let mut zero = [0.0f32; DESCRIPTOR_LEN];
        assert_eq!(quantise(&mut zero), Descriptor::ZERO);
    }

    /// A smooth test image, `n x n`.
    fn wavy(n: usize) -> Vec<f32> {
        (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f32, (i / n) as f32);
                128.0 + 60.0 * libm::sinf(0.37 * x + 0.11 * y * y / 10.0) * libm::cosf(0.23 * y)
            })
            .collect()
    }

    fn site(c: f32, angle_deg: f32, stride: usize) -> Site {
        Site {
            x: c,
            y: c,
            angle_deg,
            scale: 2.0,
            rounded_centre: false,
            stride,
        }
    }

    /// Rotating the image by 90 degrees and the keypoint angle with it gives the same
    /// descriptor (the grid and the bins rotate exactly onto themselves), at either stride:
    /// the strided samples sit at even offsets from the centre, which a quarter turn keeps.
    #[test]
    fn quarter_turn_invariance() {
        let n = 61usize;
        let img = wavy(n);
        // Rotate by 90 degrees counter-clockwise on screen: new(x, y) = old(n-1-y, x).
        let rot: Vec<f32> = (0..n * n)
            .map(|i| {
                let (x, y) = (i % n, i / n);
                img[x * n + (n - 1 - y)]
            })
            .collect();
        let c = 30.0;
        for stride in [1, 2] {
            let mut scratch = DescribeScratch::default();
            let a = describe(&img, n, n, site(c, 20.0, stride), &mut scratch);
            // OpenCV angles are clockwise on screen (360 - atan2 with y up): a counter-
            // clockwise quarter turn adds 90 degrees of atan2, so subtracts 90 from the
            // keypoint angle.
            let b = describe(&rot, n, n, site(c, 290.0, stride), &mut scratch);
            let diff: u32 = a.distance_squared(&b);
            assert!(diff < 50, "stride {stride}: squared distance {diff}");
            assert_ne!(a, Descriptor::ZERO);
        }
    }

    /// Sampling every other pixel of a window blurred as a keypoint's layer is changes the
    /// descriptor little: far less than the distance to the descriptor of another place.
    #[test]
    fn stride_two_stays_close_to_every_pixel() {
        let n = 81usize;
        // The wavy image blurred by about 2 px (a 5-tap binomial, twice, each way).
        let mut img = wavy(n);
        for _ in 0..2 {
            let src = img.clone();
            for y in 2..n - 2 {
                for x in 2..n - 2 {
                    let h = |dx: isize, dy: isize| {
                        src[(y as isize + dy) as usize * n + (x as isize + dx) as usize]
                    };
                    let taps = [1.0, 4.0, 6.0, 4.0, 1.0];
                    let mut v = 0.0;
                    for (a, ta) in taps.iter().enumerate() {
                        for (b, tb) in taps.iter().enumerate() {
                            v += ta * tb * h(a as isize - 2, b as isize - 2);
                        }
                    }
                    img[y * n + x] = v / 256.0;
                }
            }
        }
        let mut scratch = DescribeScratch::default();
        for angle in [0.0, 33.0, 200.0] {
            let dense = describe(&img, n, n, site(40.0, angle, 1), &mut scratch);
            let sparse = describe(&img, n, n, site(40.0, angle, 2), &mut scratch);
            let other = describe(&img, n, n, site(40.0, angle + 90.0, 1), &mut scratch);
            let (near, far) = (
                dense.distance_squared(&sparse),
                dense.distance_squared(&other),
            );
            assert!(
                near * 100 < far,
                "angle {angle}: stride 2 at {near}, another angle at {far}"
            );
        }
    }

    #[test]
    fn padded_ranges_cover_and_stay_inside() {
        for m in 1..40 {
            for k0 in 0..m {
                for k1 in k0 + 1..=m {
                    let (a, b) = pad_to_lanes(k0, k1, m);
                    assert!(a <= k0 && b >= k1 && b <= m, "{k0}..{k1} in {m}: {a}..{b}");
                    assert!((b - a) % SAMPLE_LANES == 0 || (b, a) == (k1, k0));
                }
            }
        }
    }
}
