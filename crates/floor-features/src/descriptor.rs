//! The 4x4x8 descriptor with trilinear interpolation, normalise - clip at 0.2 - renormalise
//! and quantisation to `u8` (OpenCV's `calcSIFTDescriptor`).

use crate::fastmath::{atan2_deg, sqrt};
use alloc::vec::Vec;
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
}

/// Reusable row buffers for [`describe`].
#[derive(Clone, Debug, Default)]
pub(crate) struct DescribeScratch {
    wx: Vec<f32>,
    jx: Vec<f32>,
    rbin: Vec<f32>,
    cbin: Vec<f32>,
    obin: Vec<f32>,
    mag: Vec<f32>,
    idx: Vec<u32>,
}

/// Computes the descriptor of `site` in the `w x h` Gaussian image `img`.
///
/// Unless `site.rounded_centre`, the grid is centred on the sub-pixel position (as in Lowe's
/// paper), not on the rounded one as in OpenCV: offsets are `j - frac(x)`.
///
/// Each row is done in two passes: a branch-free one over all columns (rotation, bins,
/// gradient, angle) that vectorises, then the trilinear scatter of the samples inside the
/// grid.
pub(crate) fn describe(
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

    // Histogram with one guard cell on each side and two wrap bins per cell.
    const HW: usize = D + 2;
    const HB: usize = N + 2;
    let mut hist = [0.0f32; HW * HW * HB];

    let rad = radius as isize;
    let r_lo = (pr - rad).max(1);
    let r_hi = (pr + rad).min(h as isize - 2);
    let c_lo = (pc - rad).max(1);
    let c_hi = (pc + rad).min(w as isize - 2);
    if r_lo > r_hi || c_lo > c_hi {
        return quantise(&mut [0.0; DESCRIPTOR_LEN]);
    }
    let m = (c_hi - c_lo + 1) as usize;
    let inv_hw2 = 1.0 / (hist_width * hist_width);
    // The Gaussian window is separable: |rotated offset|^2 = (i^2 + j^2) / hist_width^2.
    let s = scratch;
    s.wx.clear();
    s.wx.extend((c_lo..=c_hi).map(|c| {
        let j = (c - pc) as f32 - fx;
        libm::expf(j * j * inv_hw2 * exp_scale)
    }));
    s.jx.clear();
    s.jx.extend((c_lo..=c_hi).map(|c| (c - pc) as f32 - fx));
    for v in [&mut s.rbin, &mut s.cbin, &mut s.obin, &mut s.mag] {
        v.clear();
        v.resize(m, 0.0);
    }
    s.idx.clear();
    s.idx.resize(m, 0);
    for r in r_lo..=r_hi {
        let i = (r - pr) as f32 - fy;
        let wy = libm::expf(i * i * inv_hw2 * exp_scale);
        let ru = r as usize;
        let cl = c_lo as usize;
        let row = &img[ru * w + cl - 1..ru * w + cl + m + 1];
        let up = &img[(ru - 1) * w + cl..(ru - 1) * w + cl + m];
        let down = &img[(ru + 1) * w + cl..(ru + 1) * w + cl + m];
        let (r_base, c_base) = (-i * sin_t + half, i * cos_t + half);
        // Only the columns whose rotated position can fall inside the grid (one column of
        // margin; the exact test stays below).
        let j_first = s.jx[0];
        let (a0, a1) = span(cos_t, r_base, j_first, m);
        let (b0, b1) = span(sin_t, c_base, j_first, m);
        let (k0, k1) = (a0.max(b0), a1.min(b1));
        if k0 >= k1 {
            continue;
        }
        let (up, down, row) = (&up[k0..k1], &down[k0..k1], &row[k0..k1 + 2]);
        for ((((((((rb, cb), ob), m2), ix), &wx), &u), &d), (&j, (&left, &right))) in s.rbin[k0..k1]
            .iter_mut()
            .zip(s.cbin[k0..k1].iter_mut())
            .zip(s.obin[k0..k1].iter_mut())
            .zip(s.mag[k0..k1].iter_mut())
            .zip(s.idx[k0..k1].iter_mut())
            .zip(&s.wx[k0..k1])
            .zip(up)
            .zip(down)
            .zip(s.jx[k0..k1].iter().zip(row.iter().zip(&row[2..])))
        {
            let cbin = j * cos_t + r_base;
            let rbin = j * sin_t + c_base;
            let inside = (rbin > -1.0) & (rbin < D as f32) & (cbin > -1.0) & (cbin < D as f32);
            let dx = right - left;
            let dy = u - d;
            let wgt = wy * wx;
            let obin = (atan2_deg(dy, dx) - ori) * bins_per_deg;
            // Floors by truncation of shifted values (rbin, cbin > -1 inside the grid,
            // obin > -N); the clamps keep every index in range for any input.
            let r0 = ((rbin + 1.0).clamp(0.0, D as f32) as i32 - 1).min(D as i32 - 1);
            let c0 = ((cbin + 1.0).clamp(0.0, D as f32) as i32 - 1).min(D as i32 - 1);
            let o0 = ((obin + N as f32).clamp(0.0, 2.0 * N as f32) as i32 - N as i32)
                .clamp(-(N as i32), N as i32 - 1);
            *rb = rbin - r0 as f32;
            *cb = cbin - c0 as f32;
            *ob = obin - o0 as f32;
            let o0 = if o0 < 0 { o0 + N as i32 } else { o0 };
            *ix = (((r0 + 1) * HW as i32 + c0 + 1) * HB as i32 + o0) as u32;
            // Weighted magnitude; -1 marks a sample outside the grid.
            let mag = sqrt(dx * dx + dy * dy) * wgt;
            *m2 = if inside { mag } else { -1.0 };
        }
        for k in k0..k1 {
            let mag = s.mag[k];
            if mag < 0.0 {
                continue;
            }
            let (rf, cf, of) = (s.rbin[k], s.cbin[k], s.obin[k]);
            let idx = (s.idx[k] as usize).min(HW * HW * HB - (HW + 1) * HB - 2);
            let v_r1 = mag * rf;
            let v_r0 = mag - v_r1;
            let v_rc11 = v_r1 * cf;
            let v_rc10 = v_r1 - v_rc11;
            let v_rc01 = v_r0 * cf;
            let v_rc00 = v_r0 - v_rc01;
            let v_rco111 = v_rc11 * of;
            let v_rco110 = v_rc11 - v_rco111;
            let v_rco101 = v_rc10 * of;
            let v_rco100 = v_rc10 - v_rco101;
            let v_rco011 = v_rc01 * of;
            let v_rco010 = v_rc01 - v_rco011;
            let v_rco001 = v_rc00 * of;
            let v_rco000 = v_rc00 - v_rco001;

            hist[idx] += v_rco000;
            hist[idx + 1] += v_rco001;
            hist[idx + HB] += v_rco010;
            hist[idx + HB + 1] += v_rco011;
            hist[idx + HW * HB] += v_rco100;
            hist[idx + HW * HB + 1] += v_rco101;
            hist[idx + (HW + 1) * HB] += v_rco110;
            hist[idx + (HW + 1) * HB + 1] += v_rco111;
        }
    }

    let mut dst = [0.0f32; DESCRIPTOR_LEN];
    for i in 0..D {
        for j in 0..D {
            let idx = ((i + 1) * HW + (j + 1)) * HB;
            hist[idx] += hist[idx + N];
            hist[idx + 1] += hist[idx + N + 1];
            dst[(i * D + j) * N..(i * D + j + 1) * N].copy_from_slice(&hist[idx..idx + N]);
        }
    }
    quantise(&mut dst)
}

/// The index range `k` in `0..m` where `-1 < a * (j_first + k) + base < D` may hold
/// (widened by one on each side).
fn span(a: f32, base: f32, j_first: f32, m: usize) -> (usize, usize) {
    if a.abs() < 1e-12 {
        return if base > -1.0 && base < D as f32 {
            (0, m)
        } else {
            (0, 0)
        };
    }
    let t1 = (-1.0 - base) / a - j_first;
    let t2 = (D as f32 - base) / a - j_first;
    let (lo, hi) = (t1.min(t2), t1.max(t2));
    let k0 = (libm::floorf(lo) - 1.0).clamp(0.0, m as f32) as usize;
    let k1 = (libm::ceilf(hi) + 2.0).clamp(0.0, m as f32) as usize;
    (k0, k1)
}

/// Normalise, clip at `0.2 * norm`, renormalise to 512 and round to `u8` with saturation,
/// as OpenCV does (its `saturate_cast<uchar>` rounds half to even).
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

    /// Rotating the image by 90 degrees and the keypoint angle with it gives the same
    /// descriptor (the grid and the bins rotate exactly onto themselves).
    #[test]
    fn quarter_turn_invariance() {
        let n = 61usize;
        let img: Vec<f32> = (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f32, (i / n) as f32);
                128.0 + 60.0 * libm::sinf(0.37 * x + 0.11 * y * y / 10.0) * libm::cosf(0.23 * y)
            })
            .collect();
        // Rotate by 90 degrees counter-clockwise on screen: new(x, y) = old(n-1-y, x).
        let rot: Vec<f32> = (0..n * n)
            .map(|i| {
                let (x, y) = (i % n, i / n);
                img[x * n + (n - 1 - y)]
            })
            .collect();
        let c = 30.0;
        let a = describe(
            &img,
            n,
            n,
            Site {
                x: c,
                y: c,
                angle_deg: 20.0,
                scale: 2.0,
                rounded_centre: false,
            },
            &mut DescribeScratch::default(),
        );
        // OpenCV angles are clockwise on screen (360 - atan2 with y up): a counter-clockwise
        // quarter turn adds 90 degrees of atan2, so subtracts 90 from the keypoint angle.
        let b = describe(
            &rot,
            n,
            n,
            Site {
                x: c,
                y: c,
                angle_deg: 290.0,
                scale: 2.0,
                rounded_centre: false,
            },
            &mut DescribeScratch::default(),
        );
        let diff: u32 = a.distance_squared(&b);
        assert!(diff < 50, "squared distance {diff}");
        assert_ne!(a, Descriptor::ZERO);
    }
}
