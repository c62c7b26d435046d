//! Image-formation effects: motion and defocus blur, vignetting, gain and offset, shot and
//! read noise, 8-bit rounding.

use image::GrayImage;
use rand_core::RngCore;

use floor_graph::Camera;
use floor_graph::random::{unit_f64, unit_f64_nonzero};

use crate::DataError;

/// Motion during the exposure, for motion blur.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Velocity of the camera centre in `map`, m/s.
    pub velocity: [f64; 2],
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
    /// Exposure time, s; the frame's pose is the pose at mid-exposure.
    pub exposure: f64,
}

/// Image-formation effects; [`Effects::default`] is a perfect camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effects {
    /// Defocus blur, Gaussian sigma in pixels (0 = in focus).
    pub defocus_sigma_px: f64,
    /// Multiplies the irradiance (1 = unchanged).
    pub gain: f64,
    /// Added after the gain, in units of full scale (0 = unchanged).
    pub offset: f64,
    /// Relative darkening at the image corners, `1 - k r^2 / r_corner^2` (0 = none).
    pub vignetting: f64,
    /// Read noise, standard deviation in units of full scale.
    pub read_noise: f64,
    /// Shot noise: variance per unit of signal, in units of full scale (0 = none; 1/10000
    /// is a sensor with a full well of 10000 electrons).
    pub shot_noise: f64,
    /// Motion blur, if any.
    pub motion: Option<Motion>,
}

impl Default for Effects {
    fn default() -> Self {
        Self {
            defocus_sigma_px: 0.0,
            gain: 1.0,
            offset: 0.0,
            vignetting: 0.0,
            read_noise: 0.0,
            shot_noise: 0.0,
            motion: None,
        }
    }
}

impl Effects {
    pub(super) fn validate(&self) -> Result<(), DataError> {
        let finite = [
            self.defocus_sigma_px,
            self.gain,
            self.offset,
            self.vignetting,
            self.read_noise,
            self.shot_noise,
        ]
        .iter()
        .all(|v| v.is_finite());
        let motion_ok = self.motion.is_none_or(|m| {
            m.velocity.iter().all(|v| v.is_finite())
                && m.yaw_rate.is_finite()
                && m.exposure.is_finite()
                && m.exposure >= 0.0
        });
        if !finite
            || !motion_ok
            || self.defocus_sigma_px < 0.0
            || self.defocus_sigma_px > 50.0
            || self.read_noise < 0.0
            || self.shot_noise < 0.0
            || !(0.0..=1.0).contains(&self.vignetting)
        {
            return Err(DataError::invalid(
                "camera effects: values must be finite, blur 0..50 px, noise >= 0, vignetting 0..1, exposure >= 0",
            ));
        }
        Ok(())
    }

    /// Vignetting, gain and offset, noise from `rng` and 8-bit rounding of an irradiance of
    /// `camera`'s size.
    pub(super) fn expose(
        &self,
        camera: &Camera,
        mut img: Vec<f32>,
        rng: &mut dyn RngCore,
    ) -> Result<GrayImage, DataError> {
        let e = self;
        let (w, h) = (camera.width as usize, camera.height as usize);
        let [cu, cv] = camera.centre();
        let r2_corner = (cu * cu + cv * cv).max(1e-12);
        let noisy = e.read_noise > 0.0 || e.shot_noise > 0.0;
        let mut bytes = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let mut x = f64::from(img[v * w + u]);
                if e.vignetting > 0.0 {
                    let (du, dv) = (u as f64 - cu, v as f64 - cv);
                    x *= 1.0 - e.vignetting * (du * du + dv * dv) / r2_corner;
                }
                x = e.gain * x + e.offset;
                if noisy {
                    let var = e.read_noise * e.read_noise + e.shot_noise * x.max(0.0);
                    x += var.sqrt() * gaussian(rng);
                }
                bytes.push((x.clamp(0.0, 1.0) * 255.0).round() as u8);
            }
        }
        img.clear();
        GrayImage::from_raw(camera.width, camera.height, bytes)
            .ok_or_else(|| DataError::invalid("frame buffer size"))
    }
}

/// A standard normal sample (Box-Muller).
fn gaussian(rng: &mut dyn RngCore) -> f64 {
    let u1 = unit_f64_nonzero(rng);
    let u2 = unit_f64(rng);
    (-2.0 * u1.ln()).sqrt() * (core::f64::consts::TAU * u2).cos()
}

/// Separable Gaussian blur in place, edges clamped.
pub(crate) fn gaussian_blur(img: &mut [f32], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    let mut k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let sum: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= sum);
    let mut tmp = vec![0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (i, kv) in k.iter().enumerate() {
                let xx = (x as isize + i as isize - r).clamp(0, w as isize - 1) as usize;
                acc += img[y * w + xx] * kv;
            }
            tmp[y * w + x] = acc;
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (i, kv) in k.iter().enumerate() {
                let yy = (y as isize + i as isize - r).clamp(0, h as isize - 1) as usize;
                acc += tmp[yy * w + x] * kv;
            }
            img[y * w + x] = acc;
        }
    }
}
