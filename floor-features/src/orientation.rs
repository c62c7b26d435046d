//! Dominant orientations from a 36-bin gradient histogram (OpenCV's `calcOrientationHist`
//! and the peak search of `findScaleSpaceExtrema`).

use crate::fastmath::{atan2_deg, exp_neg, sqrt};
use crate::prefetch::prefetch_row;
use floor_graph::cpu::{Isa, Kernel, dispatch};

/// Histogram bins (`SIFT_ORI_HIST_BINS`).
pub(crate) const ORI_BINS: usize = 36;
/// Window radius in units of the keypoint scale (`SIFT_ORI_RADIUS = 3 * 1.5`).
const ORI_RADIUS: f32 = 4.5;
/// Gaussian weight sigma in units of the keypoint scale (`SIFT_ORI_SIG_FCTR`).
const ORI_SIG_FCTR: f32 = 1.5;
/// Peaks within this ratio of the maximum give extra keypoints (`SIFT_ORI_PEAK_RATIO`).
const ORI_PEAK_RATIO: f32 = 0.8;
/// Rows fetched ahead in the window loop.
const PREFETCH_ROWS: usize = 6;
/// Largest window radius we allocate for (scales past this are clamped to it).
const MAX_RADIUS: usize = 255;

/// The smoothed histogram of gradient directions around `(c, r)` of a `w x h` Gaussian image,
/// weighted by magnitude and a Gaussian of `1.5 * scale`; returns its maximum. Compiled for
/// the best instruction set the CPU has ([`floor_graph::cpu::dispatch`]), with the same
/// results on every CPU (no fused multiply-adds).
pub(crate) fn orientation_histogram(
    img: &[f32],
    w: usize,
    h: usize,
    c: usize,
    r: usize,
    scale: f32,
    hist: &mut [f32; ORI_BINS],
) -> f32 {
    dispatch(Histogram {
        img,
        w,
        h,
        c,
        r,
        scale,
        hist,
    })
}

/// [`orientation_histogram`] as a [`Kernel`].
struct Histogram<'a> {
    img: &'a [f32],
    w: usize,
    h: usize,
    c: usize,
    r: usize,
    scale: f32,
    hist: &'a mut [f32; ORI_BINS],
}

impl Kernel for Histogram<'_> {
    type Output = f32;

    #[inline(always)]
    fn run<I: Isa>(self, _isa: I) -> f32 {
        let Self {
            img,
            w,
            h,
            c,
            r,
            scale,
            hist,
        } = self;
        histogram_body(img, w, h, c, r, scale, hist)
    }
}

#[inline(always)]
fn histogram_body(
    img: &[f32],
    w: usize,
    h: usize,
    c: usize,
    r: usize,
    scale: f32,
    hist: &mut [f32; ORI_BINS],
) -> f32 {
    let radius = (libm::rintf(ORI_RADIUS * scale).max(0.0) as usize).min(MAX_RADIUS);
    let sigma = ORI_SIG_FCTR * scale;
    let exp_scale = 1.0 / (2.0 * sigma * sigma);
    let mut wt = [0.0f32; 2 * MAX_RADIUS + 1];
    let wt = &mut wt[..2 * radius + 1];
    for (k, v) in wt.iter_mut().enumerate() {
        let d = k as f32 - radius as f32;
        *v = exp_neg(d * d * exp_scale);
    }
    let mut raw = [0.0f32; ORI_BINS + 4];
    let bins_per_deg = ORI_BINS as f32 / 360.0;
    let y0 = r.saturating_sub(radius).max(1);
    let y1 = (r + radius).min(h.saturating_sub(2));
    let x0 = c.saturating_sub(radius).max(1);
    let x1 = (c + radius).min(w.saturating_sub(2));
    if y0 > y1 || x0 > x1 {
        hist.fill(0.0);
        return 0.0;
    }
    let m = x1 - x0 + 1;
    let wx = &wt[x0 + radius - c..x0 + radius - c + m];
    let mut bins = [0.0f32; 2 * MAX_RADIUS + 1];
    let mut mags = [0.0f32; 2 * MAX_RADIUS + 1];
    // 2^23: adding and subtracting it rounds a small non-negative float half to even, as
    // OpenCV's cvRound does.
    const ROUND: f32 = 8_388_608.0;
    // Rows `y - 1 ..= y + 1` are read at row `y`: fetch ahead of use.
    let fetch = |y: usize| {
        if y <= y1 + 1 {
            prefetch_row(&img[y * w + x0 - 1..y * w + x0 + m + 1]);
        }
    };
    for y in y0 - 1..(y0 - 1 + PREFETCH_ROWS).min(y1 + 2) {
        fetch(y);
    }
    for y in y0..=y1 {
        fetch(y + PREFETCH_ROWS - 1);
        let wy = wt[y + radius - r];
        let row = &img[y * w + x0 - 1..y * w + x0 + m + 1];
        let up = &img[(y - 1) * w + x0..(y - 1) * w + x0 + m];
        let down = &img[(y + 1) * w + x0..(y + 1) * w + x0 + m];
        for (((((b, g), &u), &d), &wxv), (&left, &right)) in bins[..m]
            .iter_mut()
            .zip(mags[..m].iter_mut())
            .zip(up)
            .zip(down)
            .zip(wx)
            .zip(row.iter().zip(&row[2..]))
        {
            let dx = right - left;
            let dy = u - d;
            *g = wy * wxv * sqrt(dx * dx + dy * dy);
            *b = (bins_per_deg * atan2_deg(dy, dx) + ROUND) - ROUND;
        }
        for (&b, &g) in bins[..m].iter().zip(&mags[..m]) {
            let mut bin = b as usize;
            if bin >= ORI_BINS {
                bin -= ORI_BINS;
            }
            raw[(bin + 2).min(ORI_BINS + 3)] += g;
        }
    }
    raw[0] = raw[ORI_BINS];
    raw[1] = raw[ORI_BINS + 1];
    raw[ORI_BINS + 2] = raw[2];
    raw[ORI_BINS + 3] = raw[3];
    let mut max = 0.0f32;
    for (i, out) in hist.iter_mut().enumerate() {
        let t = &raw[i..i + 5];
        *out = (t[0] + t[4]) * (1.0 / 16.0) + (t[1] + t[3]) * (4.0 / 16.0) + t[2] * (6.0 / 16.0);
        max = max.max(*out);
    }
    max
}

/// Calls `f` with each keypoint angle (OpenCV degrees, `[0, 360)`) of a histogram: every
/// local peak at or above 80% of the maximum, parabolically interpolated.
pub(crate) fn peak_angles(hist: &[f32; ORI_BINS], max: f32, mut f: impl FnMut(f32)) {
    let threshold = max * ORI_PEAK_RATIO;
    let n = ORI_BINS;
    for j in 0..n {
        let l = if j > 0 { j - 1 } else { n - 1 };
        let r = if j + 1 < n { j + 1 } else { 0 };
        let (hl, hc, hr) = (hist[l], hist[j], hist[r]);
        if hc > hl && hc > hr && hc >= threshold {
            let mut bin = j as f32 + 0.5 * (hl - hr) / (hl - 2.0 * hc + hr);
            if bin < 0.0 {
                bin += n as f32;
            } else if bin >= n as f32 {
                bin -= n as f32;
            }
            let mut angle = 360.0 - (360.0 / n as f32) * bin;
            if (angle - 360.0).abs() < f32::EPSILON || angle >= 360.0 {
                angle = 0.0;
            }
            f(angle);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear ramp has one gradient direction: one peak, at the ramp's angle.
    #[test]
    fn ramp_gives_its_direction() {
        let (w, h) = (41usize, 41usize);
        for deg in [0.0f32, 30.0, 140.0, 250.0] {
            let t = deg.to_radians();
            // Intensity grows along (cos t, -sin t) in image coordinates (y down), which
            // OpenCV's dy = I(y-1) - I(y+1) measures as the angle t.
            let img: Vec<f32> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32, (i / w) as f32);
                    100.0 + 3.0 * (x * t.cos() - y * t.sin())
                })
                .collect();
            let mut hist = [0.0; ORI_BINS];
            let max = orientation_histogram(&img, w, h, 20, 20, 2.0, &mut hist);
            let mut angles = Vec::new();
            peak_angles(&hist, max, |a| angles.push(a));
            assert_eq!(angles.len(), 1, "{deg}: {angles:?}");
            let want = (360.0 - deg) % 360.0;
            let mut d = (angles[0] - want).abs();
            if d > 180.0 {
                d = 360.0 - d;
            }
            assert!(d < 2.0, "{deg}: got {} want {want}", angles[0]);
        }
    }
}
