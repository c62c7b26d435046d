//! The camera simulator: renders the floor as the downward camera sees it
//! (docs/ARCHITECTURE.md, "Frames and units").
//!
//! Each pixel integrates the floor over its square footprint (`n x n` samples of the
//! bilinearly interpolated, already low-passed texel raster), so the image does not alias at
//! any yaw. Optional effects, in the order a real camera applies them: motion blur over the
//! exposure, defocus blur, vignetting, gain and offset, shot and read noise, 8-bit rounding.
//!
//! This file renders ([`CameraSim`]); `camera/effects.rs` holds the image-formation effects
//! ([`Effects`], [`Motion`], blur and noise) and `camera/real.rs` the map from the samples of
//! a real camera (lens, tilt) to floor offsets.

use image::GrayImage;
use rand_core::RngCore;

use super::{Capture, Floor, FrameCapture};
use floor_graph::{Camera, Lens, Mount};

use crate::{DataError, Pose2};

mod effects;
mod real;

pub(crate) use effects::gaussian_blur;
pub use effects::{Effects, Motion};
use real::{Affine, RealOffsets, real_exact, real_grid, real_homography};
#[cfg(test)]
use real::{GRID_STEP, RealMap};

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
    fn read(floor: &dyn Floor, lo: [f64; 2], hi: [f64; 2]) -> Result<Self, DataError> {
        let ix0 = lo[0].floor() as i64 - 1;
        let iy0 = lo[1].floor() as i64 - 1;
        let w = (hi[0].ceil() as i64 + 2 - ix0) as usize;
        let h = (hi[1].ceil() as i64 + 2 - iy0) as usize;
        if w.saturating_mul(h) > 400_000_000 {
            return Err(DataError::invalid(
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

/// A simulated camera: geometry, sampling and effects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSim {
    /// Image size, scale and, for a real camera, its lens and its height, roll and pitch
    /// (`optics`; `None` renders the ideal camera). A real camera's frame pose is that of the
    /// nadir and the level frame, as floor-graph's `Camera` defines it.
    pub camera: Camera,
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
    pub fn new(camera: Camera) -> Self {
        Self {
            camera,
            effects: Effects::default(),
            capture: Capture::NONE,
            supersampling: 0,
        }
    }

    fn samples(&self, texel: f64) -> usize {
        if self.supersampling > 0 {
            self.supersampling.min(16) as usize
        } else {
            ((2.0 * self.camera.metres_per_pixel / texel).ceil() as usize).clamp(2, 8)
        }
    }

    /// Renders the noiseless irradiance (full scale 1.0) of `width x height` pixels around the
    /// camera centre, `margin` extra pixels on every side.
    fn render_sharp(
        &self,
        floor: &dyn Floor,
        pose: &Pose2,
        margin: usize,
    ) -> Result<(Vec<f32>, usize, usize), DataError> {
        let cam = &self.camera;
        let (w, h) = (
            cam.width as usize + 2 * margin,
            cam.height as usize + 2 * margin,
        );
        let m = margin as f64;
        let t = floor.texel_size();
        let s = cam.metres_per_pixel;
        let (sin, cos) = pose.yaw.sin_cos();
        // In texel units: floor point of pixel (u, v) of the padded image is
        // o + u * eu + v * ev, with texel centres at integers.
        let eu = [s * cos / t, s * sin / t];
        let ev = [s * sin / t, -s * cos / t];
        let [cu, cv] = cam.centre();
        let p00 = pose.transform_point([s * (-m - cu), -s * (-m - cv)]);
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

    /// How every sample of the `margin`-padded image through a lens and a tilt maps to its
    /// floor offset (camera floor frame, metres) under floor-graph's camera model; the same
    /// for every pose of an exposure, so it is built once per frame. A distortion-free lens
    /// is a homography; a distorted one is the model on a grid of nodes every
    /// [`GRID_STEP`] px, interpolated (checked at every cell centre against the model, within
    /// [`GRID_TOLERANCE_PX`]); otherwise every sample's offset from the model.
    fn real_offsets(
        &self,
        margin: usize,
        (lens, mount): (Lens, Mount),
        texel: f64,
    ) -> Result<RealOffsets, DataError> {
        let cam = &self.camera;
        let (w, h) = (
            cam.width as usize + 2 * margin,
            cam.height as usize + 2 * margin,
        );
        let m = margin as f64;
        let lens = Lens {
            cx: lens.cx + m,
            cy: lens.cy + m,
            ..lens
        };
        let padded = Camera {
            width: w as u32,
            height: h as u32,
            metres_per_pixel: cam.metres_per_pixel,
            optics: Some((lens, mount)),
        };
        padded
            .validate()
            .map_err(|e| DataError::invalid(format!("camera: {e}")))?;
        let n = self.samples(texel);
        let distorted = [lens.k1, lens.k2, lens.p1, lens.p2, lens.k3]
            .iter()
            .any(|&k| k != 0.0);
        let fast = if distorted {
            real_grid(&padded, w, h, n)
        } else {
            real_homography(&lens, &mount, w, h, n)
        };
        if let Some(real) = fast {
            return Ok(real);
        }
        real_exact(&padded, w, h, n)
    }

    /// [`render_sharp`](Self::render_sharp) through a lens and a tilt: every sample's floor
    /// point from `real`, accumulated straight into the image.
    fn render_sharp_real(
        &self,
        floor: &dyn Floor,
        pose: &Pose2,
        real: &RealOffsets,
    ) -> Result<(Vec<f32>, usize, usize), DataError> {
        let (w, h, n) = (real.w, real.h, real.n);
        let t = floor.texel_size();
        // Camera floor offset -> texel units of the floor (texel centres at integers).
        let (sin, cos) = pose.yaw.sin_cos();
        let mut a: Affine = [
            [cos / t, -sin / t, pose.x / t - 0.5],
            [sin / t, cos / t, pose.y / t - 0.5],
        ];
        let (lo, hi) = real.bounds(&a);
        let window = Window::read(floor, lo, hi)?;
        // ... -> window coordinates.
        a[0][2] -= window.ix0 as f64;
        a[1][2] -= window.iy0 as f64;
        let (max_x, max_y) = ((window.w - 2) as f64, (window.h - 2) as f64);
        let mut out = vec![0f32; w * h];
        real.for_each_sample(&a, |v, u, x, y| {
            out[v * w + u] += window.bilinear(x.clamp(0.0, max_x), y.clamp(0.0, max_y));
        });
        let norm = 1.0 / (n * n) as f32;
        out.iter_mut().for_each(|a| *a *= norm);
        Ok((out, w, h))
    }

    /// The noiseless irradiance of a frame at `pose` (the camera pose), full scale 1.0,
    /// row-major `width x height`, with motion and defocus blur but before vignetting, gain,
    /// offset and noise.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] for bad effects; [`DataError::FloorTooSmall`] if the floor does
    /// not cover the footprint.
    pub fn render_irradiance(
        &self,
        floor: &dyn Floor,
        pose: &Pose2,
    ) -> Result<Vec<f32>, DataError> {
        self.camera.validate()?;
        self.effects.validate()?;
        if !pose.is_finite() {
            return Err(DataError::invalid("camera pose must be finite"));
        }
        let sigma = self.effects.defocus_sigma_px;
        let margin = if sigma > 0.0 {
            (3.0 * sigma).ceil() as usize
        } else {
            0
        };
        let poses = self.exposure_poses(pose);
        let real = match self.camera.optics {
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
            return Err(DataError::invalid("no exposure samples"));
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
        let s = self.camera.metres_per_pixel;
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
    ) -> Result<GrayImage, DataError> {
        let img = self.render_irradiance(floor, pose)?;
        self.effects.expose(&self.camera, img, rng)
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
    ) -> Result<(GrayImage, Pose2), DataError> {
        capture.validate()?;
        let sim = self.perturbed(capture, pose);
        let mut img = sim.render_irradiance(floor, pose)?;
        capture.apply_light(
            &mut img,
            self.camera.width as usize,
            self.camera.height as usize,
        );
        let frame = capture.apply_jpeg(sim.effects.expose(&sim.camera, img, rng)?)?;
        let truth = if capture.is_geometric() {
            super::captured_truth(&self.camera, &sim.camera, pose)?
        } else {
            *pose
        };
        Ok((frame, truth))
    }

    /// This camera with `capture`'s tilt, height change and motion blur for a frame at `pose`.
    fn perturbed(&self, capture: &FrameCapture, pose: &Pose2) -> Self {
        let mut sim = *self;
        if capture.is_geometric() {
            let cam = &self.camera;
            let (lens, mount) = self.camera.optics.unwrap_or_else(|| {
                super::default_optics(cam.width, cam.height, cam.metres_per_pixel)
            });
            sim.camera.optics = Some((lens, capture.mount(&mount)));
        }
        if capture.blur != [0.0, 0.0] {
            // The blur in the camera's floor frame (+x along +u, +y against +v), then in map.
            let s = self.camera.metres_per_pixel;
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{ProceduralFloor, TextureKind};

    /// A `width x height` camera at `mpp` through a 1.2 x width lens with `distortion`
    /// (`k1, k2, p1, p2, k3`) tilted by `roll, pitch` degrees.
    fn sim(width: u32, height: u32, mpp: f64, distortion: [f64; 5], tilt: [f64; 2]) -> CameraSim {
        let mut sim = CameraSim::new(Camera::ideal(width, height, mpp));
        let f = 1.2 * f64::from(width);
        let [k1, k2, p1, p2, k3] = distortion;
        let lens = Lens {
            k1,
            k2,
            p1,
            p2,
            k3,
            ..Lens::pinhole(
                f,
                f,
                (f64::from(width) - 1.0) / 2.0,
                (f64::from(height) - 1.0) / 2.0,
            )
        };
        let mount = Mount {
            height: f * mpp,
            roll: tilt[0].to_radians(),
            pitch: tilt[1].to_radians(),
        };
        sim.camera.optics = Some((lens, mount));
        sim
    }

    /// The padded camera [`CameraSim::real_offsets`] models.
    fn padded(sim: &CameraSim, margin: usize) -> Camera {
        let (lens, mount) = sim.camera.optics.unwrap();
        let m = margin as f64;
        Camera {
            width: sim.camera.width + 2 * margin as u32,
            height: sim.camera.height + 2 * margin as u32,
            metres_per_pixel: sim.camera.metres_per_pixel,
            optics: Some((
                Lens {
                    cx: lens.cx + m,
                    cy: lens.cy + m,
                    ..lens
                },
                mount,
            )),
        }
    }

    const LENSES: [[f64; 5]; 5] = [
        [0.1, 0.01, 1e-3, -1e-3, 0.0],
        [-0.1, -0.01, -1e-3, 1e-3, 0.0],
        [0.1, -0.01, 1e-3, 1e-3, 0.0],
        [0.04, 0.0, 0.0, 0.0, 0.0],
        [0.0; 5],
    ];

    #[test]
    fn fast_real_maps_follow_the_camera_model_within_1e_4_px() {
        let mut worst = [0f64; 2];
        for (width, height, mpp) in [(404, 304, 0.27e-3), (808, 608, 0.135e-3)] {
            for distortion in LENSES {
                for (tilt, margin, n) in [([5.0, -5.0], 0, 4), ([-3.0, 4.9], 5, 3)] {
                    let mut sim = sim(width, height, mpp, distortion, tilt);
                    sim.supersampling = n;
                    let real = sim
                        .real_offsets(margin, sim.camera.optics.unwrap(), mpp / 2.0)
                        .unwrap();
                    let distorted = distortion != [0.0; 5];
                    match (&real.map, distorted) {
                        (RealMap::Grid { .. }, true) | (RealMap::Homography(_), false) => {}
                        _ => panic!("{distortion:?}: not the fast map"),
                    }
                    let camera = padded(&sim, margin);
                    let to_px: Affine = [[1.0 / mpp, 0.0, 0.0], [0.0, 1.0 / mpp, 0.0]];
                    let (nw, n) = (real.w * real.n, real.n);
                    let mut k = 0;
                    real.for_each_sample(&to_px, |v, u, x, y| {
                        let (row, col) = (k / nw, k % nw);
                        assert_eq!((v, u), (row / n, col / n));
                        if k % 7 == 0 || row % (n * GRID_STEP) == 0 || col == nw - 1 {
                            let (uu, vv) = (real.sample_pos(col), real.sample_pos(row));
                            let p = camera.pixel_to_floor([uu, vv]).unwrap();
                            let e = (x - p[0] / mpp).hypot(y - p[1] / mpp);
                            assert!(e < 1e-4, "{distortion:?} {tilt:?} ({uu}, {vv}): {e} px");
                            let slot = &mut worst[usize::from(distorted)];
                            *slot = slot.max(e);
                        }
                        k += 1;
                    });
                    assert_eq!(k, real.w * real.h * n * n);
                    // The window's bounds: every sample's, up to the interpolation.
                    let exact = real_exact(&camera, real.w, real.h, n).unwrap();
                    let (lo, hi) = real.bounds(&to_px);
                    let (elo, ehi) = exact.bounds(&to_px);
                    for c in 0..2 {
                        assert!((lo[c] - elo[c]).abs() < 1e-4 && (hi[c] - ehi[c]).abs() < 1e-4);
                    }
                }
            }
        }
        eprintln!(
            "worst error: homography {:.1e} px, grid {:.1e} px",
            worst[0], worst[1]
        );
    }

    #[test]
    fn fast_real_frames_match_the_per_sample_model() {
        let floor = ProceduralFloor::new(TextureKind::Epoxy, 3, 0.27e-3 / 2.0).unwrap();
        let pose = Pose2::new(0.031, -0.012, 2.1);
        for distortion in [LENSES[0], LENSES[4]] {
            let sim = sim(404, 304, 0.27e-3, distortion, [1.5, -0.7]);
            let real = sim
                .real_offsets(0, sim.camera.optics.unwrap(), floor.texel_size())
                .unwrap();
            let exact = real_exact(&padded(&sim, 0), real.w, real.h, real.n).unwrap();
            let (a, ..) = sim.render_sharp_real(&floor, &pose, &real).unwrap();
            let (b, ..) = sim.render_sharp_real(&floor, &pose, &exact).unwrap();
            let worst = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0f32, f32::max);
            assert!(worst < 1e-4, "{distortion:?}: {worst}");
        }
    }
}
