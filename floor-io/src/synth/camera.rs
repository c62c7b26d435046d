//! The camera simulator: renders the floor as the downward camera of DESIGN.md sees it.
//!
//! Each pixel integrates the floor over its square footprint (`n x n` samples of the
//! bilinearly interpolated, already low-passed texel raster), so the image does not alias at
//! any yaw. Optional effects, in the order a real camera applies them: motion blur over the
//! exposure, defocus blur, vignetting, gain and offset, shot and read noise, 8-bit rounding.

use image::GrayImage;
use rand_core::RngCore;

use super::{Capture, Floor, FrameCapture};
use floor_graph::{Camera, Lens, Mount};

use crate::{CameraModel, Error, Pose2};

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
    fn validate(&self) -> Result<(), Error> {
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
            return Err(Error::invalid(
                "camera effects: values must be finite, blur 0..50 px, noise >= 0, vignetting 0..1, exposure >= 0",
            ));
        }
        Ok(())
    }
}

/// The texels under a footprint, one texel to spare on every side for bilinear sampling.
struct Window {
    ix0: i64,
    iy0: i64,
    w: usize,
    h: usize,
    texels: Vec<f32>,
}

impl Window {
    /// The window covering texel coordinates `lo ..= hi` (texel centres at integers).
    fn read(floor: &dyn Floor, lo: [f64; 2], hi: [f64; 2]) -> Result<Self, Error> {
        let ix0 = lo[0].floor() as i64 - 1;
        let iy0 = lo[1].floor() as i64 - 1;
        let w = (hi[0].ceil() as i64 + 2 - ix0) as usize;
        let h = (hi[1].ceil() as i64 + 2 - iy0) as usize;
        if w.saturating_mul(h) > 400_000_000 {
            return Err(Error::invalid(
                "camera footprint covers more than 4e8 texels",
            ));
        }
        let mut texels = vec![0f32; w * h];
        floor.read_texels(ix0, iy0, w, h, &mut texels)?;
        Ok(Self {
            ix0,
            iy0,
            w,
            h,
            texels,
        })
    }

    /// The bilinear surface at window coordinates `(x, y)`, both in `[0, w - 2] x [0, h - 2]`.
    #[inline]
    fn bilinear(&self, x: f64, y: f64) -> f32 {
        let (xi, yi) = (x as usize, y as usize);
        let (fx, fy) = ((x - xi as f64) as f32, (y - yi as f64) as f32);
        let (win, ww) = (&self.texels, self.w);
        let p = yi * ww + xi;
        let a = win[p] + (win[p + 1] - win[p]) * fx;
        let b = win[p + ww] + (win[p + ww + 1] - win[p + ww]) * fx;
        a + (b - a) * fy
    }
}

/// The floor offsets of every sample of a padded real-camera image (see
/// [`CameraSim::real_offsets`]).
struct RealOffsets {
    offsets: Vec<[f64; 2]>,
    w: usize,
    h: usize,
    n: usize,
}

/// A simulated camera: geometry, sampling and effects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSim {
    /// Image size and scale.
    pub camera: CameraModel,
    /// A real camera's lens and its height, roll and pitch (floor-graph's model); `None`
    /// renders the ideal camera. The frame's pose is then that of the nadir and the level
    /// frame, as floor-graph's `Camera` defines it.
    pub optics: Option<(Lens, Mount)>,
    /// Effects applied to each frame.
    pub effects: Effects,
    /// Per-frame random capture effects, drawn for each frame by the dataset renderers
    /// ([`render_dataset`](super::render_dataset) and the others); [`render`](Self::render)
    /// ignores them and [`render_captured`](Self::render_captured) takes one frame's draw.
    pub capture: Capture,
    /// Samples per pixel side; 0 chooses `clamp(ceil(2 s / texel), 2, 8)`.
    pub supersampling: u32,
}

impl CameraSim {
    /// A perfect camera (no effects, automatic supersampling).
    pub fn new(camera: CameraModel) -> Self {
        Self {
            camera,
            optics: None,
            effects: Effects::default(),
            capture: Capture::NONE,
            supersampling: 0,
        }
    }

    fn samples(&self, texel: f64) -> usize {
        if self.supersampling > 0 {
            self.supersampling.min(16) as usize
        } else {
            ((2.0 * self.camera.meters_per_pixel / texel).ceil() as usize).clamp(2, 8)
        }
    }

    /// Renders the noiseless irradiance (full scale 1.0) of `width x height` pixels around the
    /// camera centre, `margin` extra pixels on every side.
    fn render_sharp(
        &self,
        floor: &dyn Floor,
        pose: &Pose2,
        margin: usize,
    ) -> Result<(Vec<f32>, usize, usize), Error> {
        let cam = &self.camera;
        let (w, h) = (
            cam.width as usize + 2 * margin,
            cam.height as usize + 2 * margin,
        );
        let m = margin as f64;
        let t = floor.texel_size();
        let s = cam.meters_per_pixel;
        let (sin, cos) = pose.yaw.sin_cos();
        // In texel units: floor point of pixel (u, v) of the padded image is
        // o + u * eu + v * ev, with texel centres at integers.
        let eu = [s * cos / t, s * sin / t];
        let ev = [s * sin / t, -s * cos / t];
        let p00 = cam.pixel_to_floor(pose, -m, -m);
        let o = [p00[0] / t - 0.5, p00[1] / t - 0.5];
        // The texel window covering every sample, with one texel to spare for bilinear.
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for (cu_, cv_) in [
            (-0.5, -0.5),
            (w as f64 - 0.5, -0.5),
            (-0.5, h as f64 - 0.5),
            (w as f64 - 0.5, h as f64 - 0.5),
        ] {
            for k in 0..2 {
                let c = o[k] + cu_ * eu[k] + cv_ * ev[k];
                lo[k] = lo[k].min(c);
                hi[k] = hi[k].max(c);
            }
        }
        let window = Window::read(floor, lo, hi)?;
        let (ix0, iy0, ww, wh) = (window.ix0, window.iy0, window.w, window.h);
        let o = [o[0] - ix0 as f64, o[1] - iy0 as f64];
        let n = self.samples(t);
        let norm = 1.0 / (n * n) as f32;
        let max_x = (ww - 2) as f64;
        let max_y = (wh - 2) as f64;
        // Sample k of a sample row lies at u = (k + 0.5) / n - 0.5: one step of eu / n each.
        let step = [eu[0] / n as f64, eu[1] / n as f64];
        let first = 0.5 / n as f64 - 0.5;
        let mut out = vec![0f32; w * h];
        for v in 0..h {
            let row = &mut out[v * w..(v + 1) * w];
            for j in 0..n {
                let vv = v as f64 + (j as f64 + 0.5) / n as f64 - 0.5;
                let bx = o[0] + first * eu[0] + vv * ev[0];
                let by = o[1] + first * eu[1] + vv * ev[1];
                for (u, acc) in row.iter_mut().enumerate() {
                    let mut sum = 0f32;
                    for i in 0..n {
                        let k = (u * n + i) as f64;
                        let x = (bx + k * step[0]).clamp(0.0, max_x);
                        let y = (by + k * step[1]).clamp(0.0, max_y);
                        sum += window.bilinear(x, y);
                    }
                    *acc += sum;
                }
            }
            row.iter_mut().for_each(|a| *a *= norm);
        }
        Ok((out, w, h))
    }

    /// The floor offsets (camera floor frame, metres) of every sample of the `margin`-padded
    /// image through a lens and a tilt, from floor-graph's camera model; the same for every
    /// pose of an exposure, so they are computed once per frame.
    fn real_offsets(
        &self,
        margin: usize,
        (lens, mount): (Lens, Mount),
        texel: f64,
    ) -> Result<RealOffsets, Error> {
        let cam = &self.camera;
        let (w, h) = (
            cam.width as usize + 2 * margin,
            cam.height as usize + 2 * margin,
        );
        let m = margin as f64;
        let padded = Camera {
            width: w as u32,
            height: h as u32,
            metres_per_pixel: cam.meters_per_pixel,
            optics: Some((
                Lens {
                    cx: lens.cx + m,
                    cy: lens.cy + m,
                    ..lens
                },
                mount,
            )),
        };
        padded
            .validate()
            .map_err(|e| Error::invalid(format!("camera: {e}")))?;
        let n = self.samples(texel);
        let mut offsets = Vec::with_capacity(w * h * n * n);
        for v in 0..h {
            for j in 0..n {
                let vv = v as f64 + (j as f64 + 0.5) / n as f64 - 0.5;
                for u in 0..w {
                    for i in 0..n {
                        let uu = u as f64 + (i as f64 + 0.5) / n as f64 - 0.5;
                        let p = padded.pixel_to_floor([uu, vv]).ok_or_else(|| {
                            Error::invalid(format!(
                                "camera: the lens model does not invert at pixel ({uu:.1}, {vv:.1})"
                            ))
                        })?;
                        offsets.push(p);
                    }
                }
            }
        }
        Ok(RealOffsets { offsets, w, h, n })
    }

    /// [`render_sharp`](Self::render_sharp) through a lens and a tilt: every sample's floor
    /// point from its offset in `real` (slower than the ideal camera's affine steps).
    fn render_sharp_real(
        &self,
        floor: &dyn Floor,
        pose: &Pose2,
        real: &RealOffsets,
    ) -> Result<(Vec<f32>, usize, usize), Error> {
        let RealOffsets { offsets, w, h, n } = real;
        let (w, h, n) = (*w, *h, *n);
        let t = floor.texel_size();
        // Every sample's floor point in texel units (texel centres at integers).
        let texel_point = |p: &[f64; 2]| {
            let q = pose.transform_point(*p);
            [q[0] / t - 0.5, q[1] / t - 0.5]
        };
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for q in offsets.iter().map(texel_point) {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        let window = Window::read(floor, lo, hi)?;
        let (ix0, iy0, ww, wh) = (window.ix0, window.iy0, window.w, window.h);
        let (max_x, max_y) = ((ww - 2) as f64, (wh - 2) as f64);
        let norm = 1.0 / (n * n) as f32;
        let mut out = vec![0f32; w * h];
        // `offsets` runs row by row: sample row j of pixel row v, then pixel u, then sample i.
        for (k, q) in offsets.iter().map(texel_point).enumerate() {
            let (v, u) = (k / (n * w * n), (k / n) % w);
            let x = (q[0] - ix0 as f64).clamp(0.0, max_x);
            let y = (q[1] - iy0 as f64).clamp(0.0, max_y);
            out[v * w + u] += window.bilinear(x, y) * norm;
        }
        Ok((out, w, h))
    }

    /// The noiseless irradiance of a frame at `pose` (the camera pose), full scale 1.0,
    /// row-major `width x height`, with motion and defocus blur but before vignetting, gain,
    /// offset and noise.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for bad effects; [`Error::FloorTooSmall`] if the floor does
    /// not cover the footprint.
    pub fn render_irradiance(&self, floor: &dyn Floor, pose: &Pose2) -> Result<Vec<f32>, Error> {
        self.camera.validate()?;
        self.effects.validate()?;
        if !pose.is_finite() {
            return Err(Error::invalid("camera pose must be finite"));
        }
        let sigma = self.effects.defocus_sigma_px;
        let margin = if sigma > 0.0 {
            (3.0 * sigma).ceil() as usize
        } else {
            0
        };
        let poses = self.exposure_poses(pose);
        let real = match self.optics {
            Some(optics) => Some(self.real_offsets(margin, optics, floor.texel_size())?),
            None => None,
        };
        let mut sum: Option<(Vec<f32>, usize, usize)> = None;
        for p in &poses {
            let (img, w, h) = match &real {
                Some(real) => self.render_sharp_real(floor, p, real)?,
                None => self.render_sharp(floor, p, margin)?,
            };
            match &mut sum {
                None => sum = Some((img, w, h)),
                Some((acc, _, _)) => acc.iter_mut().zip(&img).for_each(|(a, b)| *a += b),
            }
        }
        let Some((mut img, w, h)) = sum else {
            return Err(Error::invalid("no exposure samples"));
        };
        let k = 1.0 / poses.len() as f32;
        img.iter_mut().for_each(|v| *v *= k);
        if sigma > 0.0 {
            gaussian_blur(&mut img, w, h, sigma);
        }
        let (cw, ch) = (self.camera.width as usize, self.camera.height as usize);
        if margin == 0 {
            return Ok(img);
        }
        let mut out = Vec::with_capacity(cw * ch);
        for v in 0..ch {
            let start = (v + margin) * w + margin;
            out.extend_from_slice(&img[start..start + cw]);
        }
        Ok(out)
    }

    fn exposure_poses(&self, pose: &Pose2) -> Vec<Pose2> {
        let Some(m) = self.effects.motion else {
            return vec![*pose];
        };
        let s = self.camera.meters_per_pixel;
        let half_diag = 0.5 * f64::from(self.camera.width).hypot(f64::from(self.camera.height));
        let travel_px = m.velocity[0].hypot(m.velocity[1]) * m.exposure / s
            + m.yaw_rate.abs() * m.exposure * half_diag;
        let k = ((2.0 * travel_px).ceil() as usize).clamp(1, 32);
        (0..k)
            .map(|i| {
                let tau = m.exposure * ((i as f64 + 0.5) / k as f64 - 0.5);
                Pose2::new(
                    pose.x + m.velocity[0] * tau,
                    pose.y + m.velocity[1] * tau,
                    pose.yaw + m.yaw_rate * tau,
                )
            })
            .collect()
    }

    /// Renders an 8-bit frame at camera pose `pose`, drawing noise from `rng`.
    ///
    /// # Errors
    /// As [`render_irradiance`](Self::render_irradiance).
    pub fn render(
        &self,
        floor: &dyn Floor,
        pose: &Pose2,
        rng: &mut dyn RngCore,
    ) -> Result<GrayImage, Error> {
        let img = self.render_irradiance(floor, pose)?;
        self.expose(img, rng)
    }

    /// Renders an 8-bit frame at camera pose `pose` with one frame's capture effects
    /// (`capture`, e.g. from [`Capture::draw`](super::Capture::draw)), drawing noise from
    /// `rng`; returns the frame and its ground-truth camera pose (see
    /// [`captured_truth`](super::captured_truth)): `pose` itself unless the frame is tilted
    /// or raised. [`FrameCapture::NONE`] gives exactly [`render`](Self::render)'s frame.
    ///
    /// A tilted or raised frame is rendered through `optics`, or, without a lens, through
    /// [`default_optics`](super::default_optics). Motion blur adds a straight motion over
    /// the exposure (1 ms when the frame has none) centred on `pose`; debris, the gradient
    /// and the hot spot act on the irradiance before vignetting, gain and noise; JPEG last.
    ///
    /// # Errors
    /// As [`render_irradiance`](Self::render_irradiance), and for a bad `capture`.
    pub fn render_captured(
        &self,
        floor: &dyn Floor,
        pose: &Pose2,
        capture: &FrameCapture,
        rng: &mut dyn RngCore,
    ) -> Result<(GrayImage, Pose2), Error> {
        capture.validate()?;
        let sim = self.perturbed(capture, pose);
        let mut img = sim.render_irradiance(floor, pose)?;
        capture.apply_light(
            &mut img,
            self.camera.width as usize,
            self.camera.height as usize,
        );
        let frame = capture.apply_jpeg(sim.expose(img, rng)?)?;
        let truth = if capture.is_geometric() {
            super::captured_truth(&self.floor_camera(), &sim.floor_camera(), pose)?
        } else {
            *pose
        };
        Ok((frame, truth))
    }

    /// floor-graph's description of this camera.
    pub fn floor_camera(&self) -> Camera {
        Camera {
            width: self.camera.width,
            height: self.camera.height,
            metres_per_pixel: self.camera.meters_per_pixel,
            optics: self.optics,
        }
    }

    /// This camera with `capture`'s tilt, height change and motion blur for a frame at `pose`.
    fn perturbed(&self, capture: &FrameCapture, pose: &Pose2) -> Self {
        let mut sim = *self;
        if capture.is_geometric() {
            let cam = &self.camera;
            let (lens, mount) = self.optics.unwrap_or_else(|| {
                super::default_optics(cam.width, cam.height, cam.meters_per_pixel)
            });
            sim.optics = Some((lens, capture.mount(&mount)));
        }
        if capture.blur != [0.0, 0.0] {
            // The blur in the camera's floor frame (+x along +u, +y against +v), then in map.
            let s = self.camera.meters_per_pixel;
            let (fx, fy) = (capture.blur[0] * s, -capture.blur[1] * s);
            let (sin, cos) = pose.yaw.sin_cos();
            let d = [cos * fx - sin * fy, sin * fx + cos * fy];
            sim.effects.motion = Some(match self.effects.motion {
                Some(m) if m.exposure > 0.0 => Motion {
                    velocity: [
                        m.velocity[0] + d[0] / m.exposure,
                        m.velocity[1] + d[1] / m.exposure,
                    ],
                    ..m
                },
                _ => Motion {
                    velocity: [d[0] / 1e-3, d[1] / 1e-3],
                    yaw_rate: 0.0,
                    exposure: 1e-3,
                },
            });
        }
        sim
    }

    /// Vignetting, gain and offset, noise from `rng` and 8-bit rounding of an irradiance.
    fn expose(&self, mut img: Vec<f32>, rng: &mut dyn RngCore) -> Result<GrayImage, Error> {
        let e = &self.effects;
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let [cu, cv] = self.camera.centre();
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
        GrayImage::from_raw(self.camera.width, self.camera.height, bytes)
            .ok_or_else(|| Error::invalid("frame buffer size"))
    }
}

/// A standard normal sample (Box-Muller).
fn gaussian(rng: &mut dyn RngCore) -> f64 {
    let u1 = ((rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64);
    let u2 = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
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
