//! The Gaussian scale space: initial image, octaves of blurred images, differences of
//! Gaussians.

use crate::blur::{BlurScratch, Kernel, ROWS, blur_rows, radius};
use crate::extrema::Scan;
use alloc::vec::Vec;

/// OpenCV's assumed blur of the input image (`SIFT_INIT_SIGMA`).
pub(crate) const INIT_SIGMA: f32 = 0.5;

/// Where upsampled pixel `x_up` (and, since octaves decimate, pixel `x_o` of octave `o`
/// scaled by `2^o`) lies in the original image, minus `x_up / 2`: see [`upsample2`].
pub(crate) const UPSAMPLE_OFFSET: f32 = -0.25;

/// OpenCV's `resize(INTER_LINEAR)` to twice the size (without `enable_precise_upscale`):
/// upsampled pixel `x_up` samples the original at `x_up / 2 - 0.25` with weights 3/4 and
/// 1/4 (edges repeated), so every sample is blurred alike. OpenCV then reports keypoints at
/// `x_up / 2`, a quarter pixel off in x and y; we report `x_up / 2 - 0.25`
/// ([`UPSAMPLE_OFFSET`]), which is exact. For `u8` input every value is a multiple of 1/16
/// and exact in `f32`. Compiled for the best instruction set the CPU has
/// ([`floor_graph::cpu::dispatch`]), with the same result on every CPU.
pub(crate) fn upsample2(src: &[f32], w: usize, h: usize, dst: &mut Vec<f32>) {
    floor_graph::cpu::dispatch(Resample {
        src,
        w,
        h,
        dst: ResampleTo::Up(dst),
    });
}

/// [`upsample2`] or [`decimate2`] as a [`floor_graph::cpu::Kernel`].
struct Resample<'a> {
    src: &'a [f32],
    w: usize,
    h: usize,
    dst: ResampleTo<'a>,
}

/// Where a [`Resample`] writes, and so which of the two it is.
enum ResampleTo<'a> {
    Up(&'a mut Vec<f32>),
    Down(&'a mut [f32]),
}

impl floor_graph::cpu::Kernel for Resample<'_> {
    type Output = ();

    #[inline(always)]
    fn run<I: floor_graph::cpu::Isa>(self, _isa: I) {
        match self.dst {
            ResampleTo::Up(dst) => upsample2_body(self.src, self.w, self.h, dst),
            ResampleTo::Down(dst) => decimate2_body(self.src, self.w, self.h, dst),
        }
    }
}

#[inline(always)]
fn upsample2_body(src: &[f32], w: usize, h: usize, dst: &mut Vec<f32>) {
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
/// `x` of the result is pixel `2 x` of the source. Dispatched as [`upsample2`].
pub(crate) fn decimate2(src: &[f32], w: usize, h: usize, dst: &mut [f32]) {
    floor_graph::cpu::dispatch(Resample {
        src,
        w,
        h,
        dst: ResampleTo::Down(dst),
    });
}

#[inline(always)]
fn decimate2_body(src: &[f32], w: usize, h: usize, dst: &mut [f32]) {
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
/// layer 0): `sig[i] = sqrt((k^i s)^2 - (k^(i-1) s)^2)`, `k = 2^(1/layers)`; kernels reach
/// `extent` sigmas.
pub(crate) fn layer_kernels(sigma: f32, layers: usize, extent: f32) -> Vec<Kernel> {
    let k = libm::pow(2.0, 1.0 / layers as f64);
    let sigma = f64::from(sigma);
    (1..layers + 3)
        .map(|i| {
            let prev = libm::pow(k, (i - 1) as f64) * sigma;
            let total = prev * k;
            Kernel::gaussian_extent(libm::sqrt(total * total - prev * prev) as f32, extent)
        })
        .collect()
}

/// The blur that brings the initial image from its assumed blur to `sigma`, reaching
/// `extent` sigmas.
pub(crate) fn base_kernel(sigma: f32, upsampled: bool, extent: f32) -> Kernel {
    let have = if upsampled {
        2.0 * INIT_SIGMA
    } else {
        INIT_SIGMA
    };
    let diff = libm::sqrtf((sigma * sigma - have * have).max(0.01));
    Kernel::gaussian_extent(diff, extent)
}

/// `v[..n]`, growing `v` if it is shorter (a buffer reused for smaller octaves is not
/// cleared, so repeated frames of one size never touch the allocator or `memset`).
pub(crate) fn ensure(v: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if v.len() < n {
        v.resize(n, 0.0);
    }
    &mut v[..n]
}

/// One octave's Gaussian layers `0..layers + 3`.
#[derive(Clone, Debug, Default)]
pub(crate) struct Octave {
    pub(crate) w: usize,
    pub(crate) h: usize,
    /// `layers + 3` images of `w * h` pixels, layer `l` at `l * w * h`.
    pub(crate) gauss: Vec<f32>,
}

impl Octave {
    /// Gaussian layer `l`.
    pub(crate) fn layer(&self, l: usize) -> &[f32] {
        let n = self.w * self.h;
        &self.gauss[l * n..(l + 1) * n]
    }
}

/// Where an octave's layer 0 comes from.
pub(crate) enum Base<'a> {
    /// Blurred from this `w x h` image with this kernel.
    Blur(&'a [f32], &'a Kernel),
    /// Already in layer 0 (decimated from the octave below).
    Ready,
}

/// Builds the Gaussians of `octave` (of its `w x h`, layer 0 from `base`, then each layer from
/// the one below with `kernels[l - 1]`) and scans them for extrema into `scan`.
///
/// Row-pipelined: at step `t`, layer `l` computes its row `t - lag[l]`, where `lag[l]` is
/// the sum of the kernel radii up to layer `l`, so every row a layer reads was written a
/// few steps before and is still in cache; the scan tests each row as soon as the top
/// layer has it. The result is the same as blurring each layer whole.
pub(crate) fn build_octave(
    octave: &mut Octave,
    base: Base<'_>,
    kernels: &[Kernel],
    layers: usize,
    blur: &mut BlurScratch,
    scan: &mut Scan<'_>,
) {
    let (w, h) = (octave.w, octave.h);
    let n = w * h;
    let n_layers = layers + 3;
    let gauss = ensure(&mut octave.gauss, n_layers * n);
    let mut lag = [0usize; MAX_LAYERS + 3];
    for l in 1..n_layers {
        lag[l] = lag[l - 1] + radius(&kernels[l - 1]);
    }
    let last = lag[n_layers - 1];
    // Step `t` computes rows `t - lag[l] .. t - lag[l] + ROWS` of layer `l` (clipped to the
    // image): layer `l - 1` then has every row up to `t - lag[l - 1] + ROWS - 1`, which is
    // what rows up to `t - lag[l] + ROWS - 1` of layer `l` read.
    let rows_at = |t: usize, lag: usize| {
        let y0 = t.saturating_sub(lag).min(h);
        let y1 = (t + ROWS).saturating_sub(lag).min(h);
        (y0, y1)
    };
    for t in (0..h + last).step_by(ROWS) {
        if let Base::Blur(src, kernel) = base {
            let (y0, y1) = rows_at(t, 0);
            if y0 < y1 {
                let out = &mut gauss[y0 * w..y1 * w];
                blur_rows(src, out, y0, y1 - y0, w, h, kernel, blur);
            }
        }
        for l in 1..n_layers {
            let (y0, y1) = rows_at(t, lag[l]);
            if y0 >= y1 {
                continue;
            }
            let (below, this) = gauss.split_at_mut(l * n);
            let src = &below[(l - 1) * n..];
            blur_rows(
                src,
                &mut this[y0 * w..y1 * w],
                y0,
                y1 - y0,
                w,
                h,
                &kernels[l - 1],
                blur,
            );
        }
        let (y0, y1) = rows_at(t, last);
        for y in y0..y1 {
            scan.push_row(gauss, y);
        }
    }
}

/// Most scales per octave ([`crate::SiftConfig::octave_layers`]).
pub(crate) const MAX_LAYERS: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;

    /// A ramp in x and y samples to `ramp(x_up / 2 + UPSAMPLE_OFFSET)` away from the edges.
    #[test]
    fn upsample_phase_is_the_documented_offset() {
        let (w, h) = (6usize, 5usize);
        let ramp: Vec<f32> = (0..w * h)
            .map(|i| (i % w) as f32 + 10.0 * (i / w) as f32)
            .collect();
        let mut up = Vec::new();
        upsample2(&ramp, w, h, &mut up);
        for yu in 1..2 * h - 1 {
            for xu in 1..2 * w - 1 {
                let x = xu as f32 / 2.0 + UPSAMPLE_OFFSET;
                let y = yu as f32 / 2.0 + UPSAMPLE_OFFSET;
                assert_eq!(up[yu * 2 * w + xu], x + 10.0 * y, "({xu}, {yu})");
            }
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
    /// The row pipeline gives bit for bit what blurring each layer whole gives, on images
    /// smaller than the kernels (every row reflected) and larger.
    #[test]
    fn pipelined_octave_equals_whole_layer_blurs() {
        use crate::blur::blur;
        use crate::extrema::{ExtremaParams, ExtremaScratch};
        let layers = 3;
        let kernels = layer_kernels(1.6, layers, 4.0);
        let bk = base_kernel(1.6, false, 4.0);
        let params = ExtremaParams {
            layers,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
        };
        for (w, h) in [(9usize, 7usize), (70, 41)] {
            let n = w * h;
            let src: Vec<f32> = (0..n).map(|i| ((i * 7919) % 251) as f32).collect();
            let mut octave = Octave {
                w,
                h,
                gauss: Vec::new(),
            };
            let mut es = ExtremaScratch::default();
            let mut out = Vec::new();
            let mut scan = Scan::new(&mut es, &mut out, 0, w, h, &params);
            let mut bs = BlurScratch::default();
            build_octave(
                &mut octave,
                Base::Blur(&src, &bk),
                &kernels,
                layers,
                &mut bs,
                &mut scan,
            );
            let mut want = vec![0.0f32; n];
            blur(&src, &mut want, w, h, &bk, &mut bs);
            assert_eq!(octave.layer(0), &want[..], "{w}x{h} layer 0");
            for l in 1..layers + 3 {
                let prev = want.clone();
                blur(&prev, &mut want, w, h, &kernels[l - 1], &mut bs);
                assert_eq!(octave.layer(l), &want[..], "{w}x{h} layer {l}");
            }
        }
    }
}
