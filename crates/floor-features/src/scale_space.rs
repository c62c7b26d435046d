//! The Gaussian scale space: initial image, octaves of blurred images, differences of
//! Gaussians.

use crate::blur::{BlurScratch, Kernel, blur};
use alloc::vec::Vec;

/// OpenCV's assumed blur of the input image (`SIFT_INIT_SIGMA`).
pub(crate) const INIT_SIGMA: f32 = 0.5;

/// Doubles the packed `w x h` image so that upsampled pixel `(2x, 2y)` is original pixel
/// `(x, y)`: even samples copy, odd samples average their two (or four) neighbours, the
/// last row and column repeat the edge. Hence `x_orig = x_up / 2` exactly. For `u8` input
/// every value is a multiple of 1/4 and exact in `f32`.
pub(crate) fn upsample2(src: &[f32], w: usize, h: usize, dst: &mut Vec<f32>) {
    let w2 = 2 * w;
    let dst = ensure(dst, w2 * 2 * h);
    // Horizontal doubling of every source row into the even destination rows.
    for y in 0..h {
        let s = &src[y * w..y * w + w];
        let d = &mut dst[2 * y * w2..2 * y * w2 + w2];
        for (x, pair) in d.chunks_exact_mut(2).enumerate() {
            let a = s[x];
            let b = if x + 1 < w { s[x + 1] } else { a };
            pair[0] = a;
            pair[1] = 0.5 * (a + b);
        }
    }
    // Odd rows: mean of the even rows above and below (the last repeats the edge).
    for y in 0..h {
        let below = if y + 1 < h { 2 * (y + 1) } else { 2 * y };
        let (top, rest) = dst.split_at_mut((2 * y + 1) * w2);
        let above = &top[2 * y * w2..2 * y * w2 + w2];
        let (odd, rest) = rest.split_at_mut(w2);
        if below == 2 * y {
            odd.copy_from_slice(above);
        } else {
            let next = &rest[..w2];
            for ((o, &a), &b) in odd.iter_mut().zip(above).zip(next) {
                *o = 0.5 * (a + b);
            }
        }
    }
}

/// OpenCV's `resize(INTER_LINEAR)` to twice the size (without `enable_precise_upscale`):
/// upsampled pixel `x_up` samples the original at `x_up / 2 - 0.25`, weights 3/4 and 1/4,
/// edges repeated. OpenCV then reports keypoints at `x_up / 2`, a quarter pixel off; only
/// [`SiftConfig::opencv_compat`](crate::SiftConfig::opencv_compat) uses this.
pub(crate) fn upsample2_opencv(src: &[f32], w: usize, h: usize, dst: &mut Vec<f32>) {
    let w2 = 2 * w;
    let dst = ensure(dst, w2 * 2 * h);
    let row_up = |y: usize, out: &mut [f32]| {
        let s = &src[y * w..y * w + w];
        for (x, pair) in out.chunks_exact_mut(2).enumerate() {
            let a = s[x];
            let l = s[x.saturating_sub(1)];
            let r = s[(x + 1).min(w - 1)];
            pair[0] = 0.75 * a + 0.25 * l;
            pair[1] = 0.75 * a + 0.25 * r;
        }
    };
    let mut above = alloc::vec![0.0f32; w2];
    let mut cur = alloc::vec![0.0f32; w2];
    let mut below = alloc::vec![0.0f32; w2];
    row_up(0, &mut cur);
    above.copy_from_slice(&cur);
    for y in 0..h {
        row_up((y + 1).min(h - 1), &mut below);
        let (even, odd) = dst[2 * y * w2..(2 * y + 2) * w2].split_at_mut(w2);
        for (((e, o), &a), (&u, &d)) in even
            .iter_mut()
            .zip(odd.iter_mut())
            .zip(&cur)
            .zip(above.iter().zip(&below))
        {
            *e = 0.75 * a + 0.25 * u;
            *o = 0.75 * a + 0.25 * d;
        }
        core::mem::swap(&mut above, &mut cur);
        core::mem::swap(&mut cur, &mut below);
    }
}

/// Every second pixel of every second row (OpenCV's `INTER_NEAREST` halving), so that pixel
/// `x` of the result is pixel `2 x` of the source.
pub(crate) fn decimate2(src: &[f32], w: usize, h: usize, dst: &mut [f32]) {
    let (w2, h2) = (w / 2, h / 2);
    for (y, out) in dst.chunks_exact_mut(w2).take(h2).enumerate() {
        let s = &src[2 * y * w..2 * y * w + w];
        for (o, pair) in out.iter_mut().zip(s.chunks_exact(2)) {
            *o = pair[0];
        }
    }
}

/// Number of octaves as OpenCV computes it from the size of the first octave's image.
pub(crate) fn octave_count(base_w: usize, base_h: usize, first_octave: i32) -> usize {
    let m = base_w.min(base_h) as f64;
    let n = libm::rint(libm::log2(m) - 2.0) as i32 - first_octave;
    n.max(1) as usize
}

/// The incremental blur of each layer over the previous one (`sig[0]` is the total blur of
/// layer 0): `sig[i] = sqrt((k^i s)^2 - (k^(i-1) s)^2)`, `k = 2^(1/layers)`.
pub(crate) fn layer_kernels(sigma: f32, layers: usize) -> Vec<Kernel> {
    let k = libm::pow(2.0, 1.0 / layers as f64);
    let sigma = f64::from(sigma);
    (1..layers + 3)
        .map(|i| {
            let prev = libm::pow(k, (i - 1) as f64) * sigma;
            let total = prev * k;
            Kernel::gaussian(libm::sqrt(total * total - prev * prev) as f32)
        })
        .collect()
}

/// The blur that brings the initial image from its assumed blur to `sigma`.
pub(crate) fn base_kernel(sigma: f32, upsampled: bool) -> Kernel {
    let have = if upsampled {
        2.0 * INIT_SIGMA
    } else {
        INIT_SIGMA
    };
    let diff = libm::sqrtf((sigma * sigma - have * have).max(0.01));
    Kernel::gaussian(diff)
}

/// `v[..n]`, growing `v` if it is shorter (a buffer reused for smaller octaves is not
/// cleared, so repeated frames of one size never touch the allocator or `memset`).
pub(crate) fn ensure(v: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if v.len() < n {
        v.resize(n, 0.0);
    }
    &mut v[..n]
}

/// One octave's stored Gaussian layers `1..=layers` (the ones keypoints are described in).
#[derive(Clone, Debug, Default)]
pub(crate) struct Octave {
    pub(crate) w: usize,
    pub(crate) h: usize,
    /// `layers` images of `w * h` pixels, layer `l` at `(l - 1) * w * h`.
    pub(crate) gauss: Vec<f32>,
}

impl Octave {
    /// Gaussian layer `l` (`1..=layers`).
    pub(crate) fn layer(&self, l: usize) -> &[f32] {
        let n = self.w * self.h;
        &self.gauss[(l - 1) * n..l * n]
    }
}

/// Scratch images of one octave: layer 0 (`base`) and the two layers above `layers`
/// (`top`), and the `layers + 2` DoGs.
#[derive(Clone, Debug, Default)]
pub(crate) struct OctaveScratch {
    pub(crate) base: Vec<f32>,
    pub(crate) top: [Vec<f32>; 2],
    pub(crate) dog: Vec<Vec<f32>>,
    pub(crate) blur: BlurScratch,
}

impl OctaveScratch {
    /// Builds the Gaussians `1..layers + 3` from `base` (already filled, `w x h`) straight
    /// into `octave` (layers `1..=layers`) and `top`, then the DoGs.
    pub(crate) fn build(
        &mut self,
        w: usize,
        h: usize,
        kernels: &[Kernel],
        layers: usize,
        octave: &mut Octave,
    ) {
        let n = w * h;
        octave.w = w;
        octave.h = h;
        ensure(&mut octave.gauss, layers * n);
        self.dog.resize_with(layers + 2, Vec::new);
        let (top0, top1) = self.top.split_at_mut(1);
        let (top0, top1) = (ensure(&mut top0[0], n), ensure(&mut top1[0], n));
        let mut dogs = self.dog.iter_mut().map(|d| ensure(d, n));
        let stored = &mut octave.gauss[..layers * n];
        let bs = &mut self.blur;
        blur(
            &self.base[..n],
            &mut stored[..n],
            dogs.next(),
            w,
            h,
            &kernels[0],
            bs,
        );
        for l in 1..layers {
            let (done, rest) = stored.split_at_mut(l * n);
            let src = &done[(l - 1) * n..];
            blur(src, &mut rest[..n], dogs.next(), w, h, &kernels[l], bs);
        }
        let last = &stored[(layers - 1) * n..];
        blur(last, top0, dogs.next(), w, h, &kernels[layers], bs);
        blur(top0, top1, dogs.next(), w, h, &kernels[layers + 1], bs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upsample_is_phase_exact() {
        let (w, h) = (5usize, 4usize);
        let src: Vec<f32> = (0..w * h).map(|i| (i * i % 17) as f32).collect();
        let mut up = Vec::new();
        upsample2(&src, w, h, &mut up);
        for y in 0..h {
            for x in 0..w {
                assert_eq!(up[2 * y * 2 * w + 2 * x], src[y * w + x]);
            }
        }
        // A linear ramp stays a ramp at half the slope: value(x_up) = x_up / 2.
        let ramp: Vec<f32> = (0..w * h).map(|i| (i % w) as f32).collect();
        upsample2(&ramp, w, h, &mut up);
        for x in 0..2 * w - 1 {
            assert_eq!(up[3 * 2 * w + x], x as f32 / 2.0);
        }
    }

    #[test]
    fn decimate_takes_even_pixels() {
        let (w, h) = (7usize, 5usize);
        let src: Vec<f32> = (0..w * h).map(|i| i as f32).collect();
        let mut dst = vec![0.0; 3 * 2];
        decimate2(&src, w, h, &mut dst);
        assert_eq!(dst, [0.0, 2.0, 4.0, 14.0, 16.0, 18.0]);
    }

    #[test]
    fn octave_count_as_opencv() {
        // 808x608 upsampled: round(log2(1216) - 2) + 1 = 9; without: round(log2(608) - 2) = 7.
        assert_eq!(octave_count(1616, 1216, -1), 9);
        assert_eq!(octave_count(808, 608, 0), 7);
        assert_eq!(octave_count(16, 16, 0), 2);
    }
}
