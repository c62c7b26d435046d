//! The camera simulator: renders the floor as the downward camera sees it
//! (docs/ARCHITECTURE.md, "Frames and units").
//!
//! Each pixel integrates the floor over its square footprint (`n x n` samples of the
//! bilinearly interpolated, already low-passed texel raster), so the image does not alias at
//! any yaw. Optional effects, in the order a real camera applies them: motion blur over the
//! exposure, defocus blur, vignetting, gain and offset, shot and read noise, 8-bit rounding.

use image::GrayImage;
use rand_core::RngCore;

use super::{Capture, Floor, FrameCapture};
use floor_graph::{Camera, Lens, Mount};

use crate::{Error, Pose2};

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

/// Grid spacing, pixels, of [`RealMap::Grid`].
const GRID_STEP: usize = 8;

/// The largest error, pixels, that [`RealMap::Grid`] may make at the centre of a grid cell
/// (where cubic interpolation errs most); a lens the grid fits worse is rendered through
/// [`RealMap::Exact`]. The lenses we simulate (|k1| <= 0.1, |k2| <= 0.01, |p1|, |p2| <= 1e-3,
/// tilt up to 5 degrees) stay below 1e-5 px.
const GRID_TOLERANCE_PX: f64 = 2e-5;

/// An affine map of the plane, `[x, y] -> a [x, y, 1]`.
type Affine = [[f64; 3]; 2];

#[inline]
fn affine(a: &Affine, p: [f64; 2]) -> [f64; 2] {
    [
        a[0][0] * p[0] + a[0][1] * p[1] + a[0][2],
        a[1][0] * p[0] + a[1][1] * p[1] + a[1][2],
    ]
}

/// The weights of cubic Lagrange interpolation on the nodes `-1, 0, 1, 2` at `t`.
#[inline]
fn cubic_weights(t: f64) -> [f64; 4] {
    let (a, b, c, d) = (t + 1.0, t, t - 1.0, t - 2.0);
    [
        -b * c * d / 6.0,
        a * c * d / 2.0,
        -a * b * d / 2.0,
        a * b * c / 6.0,
    ]
}

/// The coefficients `c0 + c1 t + c2 t^2 + c3 t^3` of cubic Lagrange interpolation of the
/// values `f` at the nodes `-1, 0, 1, 2`.
#[inline]
fn cubic_coefficients(f: [f64; 4]) -> [f64; 4] {
    [
        f[1],
        -f[0] / 3.0 - f[1] / 2.0 + f[2] - f[3] / 6.0,
        (f[0] + f[2]) / 2.0 - f[1],
        (f[3] - f[0]) / 6.0 + (f[1] - f[2]) / 2.0,
    ]
}

/// floor-graph's tilt `R_pitch R_roll` (camera frame to level frame) as a matrix.
fn tilt_matrix(mount: &Mount) -> [[f64; 3]; 3] {
    let (sr, cr) = mount.roll.sin_cos();
    let (sp, cp) = mount.pitch.sin_cos();
    [
        [cp, sp * sr, sp * cr],
        [0.0, cr, -sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// How the samples of a padded real-camera image map to floor offsets (camera floor frame,
/// metres): the same for every pose of an exposure, so built once per frame by
/// [`CameraSim::real_offsets`].
enum RealMap {
    /// A distortion-free lens: the offset is `(X / W, Y / W)` with `[X, Y, W] = m [u, v, 1]`
    /// (a tilted pinhole over a plane is a homography), floor-graph's model exactly.
    Homography([[f64; 3]; 3]),
    /// A lens with distortion: the model's offsets at the nodes `u = -0.5 + GRID_STEP (c - 1)`,
    /// `v = -0.5 + GRID_STEP (r - 1)` (row-major, `r < rows`, `c < cols`: one node beyond each
    /// side of the image for the cubic stencil), tensor-product cubic Lagrange in between.
    Grid {
        nodes: Vec<[f64; 2]>,
        cols: usize,
        rows: usize,
    },
    /// Every sample's offset from the model, row by row: sample row `j` of pixel row `v`,
    /// then pixel `u`, then sample `i` (for a lens the grid does not fit).
    Exact(Vec<[f64; 2]>),
}

/// The floor offsets of every sample of a padded real-camera image (see
/// [`CameraSim::real_offsets`]).
struct RealOffsets {
    map: RealMap,
    w: usize,
    h: usize,
    n: usize,
}

impl RealOffsets {
    /// Position of sample `k` along a padded image row or column, pixels.
    #[inline]
    fn sample_pos(&self, k: usize) -> f64 {
        (k as f64 + 0.5) / self.n as f64 - 0.5
    }

    /// `a` applied to the floor offset of pixel position `(u, v)` (for the grid, its
    /// interpolation there).
    fn point(&self, a: &Affine, u: f64, v: f64) -> [f64; 2] {
        match &self.map {
            RealMap::Homography(m) => {
                let h = [
                    m[0][0] * u + m[0][1] * v + m[0][2],
                    m[1][0] * u + m[1][1] * v + m[1][2],
                    m[2][0] * u + m[2][1] * v + m[2][2],
                ];
                affine(a, [h[0] / h[2], h[1] / h[2]])
            }
            RealMap::Grid { nodes, cols, rows } => {
                let step = GRID_STEP as f64;
                let cell = |x: f64, cells: usize| {
                    let g = ((x + 0.5) / step).floor().clamp(0.0, (cells - 1) as f64);
                    (g as usize, (x + 0.5) / step - g)
                };
                let (gx, s) = cell(u, cols - 3);
                let (gy, t) = cell(v, rows - 3);
                let (ws, wt) = (cubic_weights(s), cubic_weights(t));
                let mut p = [0.0; 2];
                for (r, wr) in wt.iter().enumerate() {
                    for (c, wc) in ws.iter().enumerate() {
                        let q = nodes[(gy + r) * cols + gx + c];
                        p[0] += wr * wc * q[0];
                        p[1] += wr * wc * q[1];
                    }
                }
                affine(a, p)
            }
            RealMap::Exact(offsets) => {
                // Only at sample positions: sample i of sample row j.
                let n = self.n as f64;
                let (i, j) = (((u + 0.5) * n) as usize, ((v + 0.5) * n) as usize);
                affine(a, offsets[j * self.w * self.n + i])
            }
        }
    }

    /// The bounding box of `a` applied to every sample's floor offset. For the homography
    /// and the grid the samples on the border of the image (the map is close to affine, so
    /// neither coordinate has an extremum inside).
    fn bounds(&self, a: &Affine) -> ([f64; 2], [f64; 2]) {
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        let mut add = |q: [f64; 2]| {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        };
        if let RealMap::Exact(offsets) = &self.map {
            offsets.iter().for_each(|p| add(affine(a, *p)));
            return (lo, hi);
        }
        let (nw, nh) = (self.w * self.n, self.h * self.n);
        let (u0, u1) = (self.sample_pos(0), self.sample_pos(nw - 1));
        let (v0, v1) = (self.sample_pos(0), self.sample_pos(nh - 1));
        for k in 0..nw {
            let u = self.sample_pos(k);
            add(self.point(a, u, v0));
            add(self.point(a, u, v1));
        }
        for k in 0..nh {
            let v = self.sample_pos(k);
            add(self.point(a, u0, v));
            add(self.point(a, u1, v));
        }
        (lo, hi)
    }

    /// Calls `f(v, u, x, y)` for every sample of the image in order (sample row `j` of pixel
    /// row `v`, then pixel `u`, then sample `i`), `(x, y)` being `a` applied to the sample's
    /// floor offset.
    #[inline]
    fn for_each_sample(&self, a: &Affine, mut f: impl FnMut(usize, usize, f64, f64)) {
        let (w, h, n) = (self.w, self.h, self.n);
        match &self.map {
            RealMap::Exact(offsets) => {
                for (k, p) in offsets.iter().enumerate() {
                    let q = affine(a, *p);
                    f(k / (n * w * n), (k / n) % w, q[0], q[1]);
                }
            }
            RealMap::Homography(m) => {
                // a [X / W, Y / W, 1] = (a [X, Y, W]) / W: the rows of the composed homography.
                let row = |r: usize| -> [f64; 3] {
                    core::array::from_fn(|c| {
                        a[r][0] * m[0][c] + a[r][1] * m[1][c] + a[r][2] * m[2][c]
                    })
                };
                let (mx, my, mw) = (row(0), row(1), m[2]);
                let du = 1.0 / n as f64;
                let first = 0.5 * du - 0.5;
                // Numerator and denominator are affine in u: sample k of a sample row is
                // b + k d, one division per sample.
                let d = [mx[0] * du, my[0] * du, mw[0] * du];
                for v in 0..h {
                    for j in 0..n {
                        let vv = v as f64 + (j as f64 + 0.5) * du - 0.5;
                        let b = [
                            mx[0] * first + mx[1] * vv + mx[2],
                            my[0] * first + my[1] * vv + my[2],
                            mw[0] * first + mw[1] * vv + mw[2],
                        ];
                        let mut k = 0.0;
                        for u in 0..w {
                            for _ in 0..n {
                                let r = 1.0 / (b[2] + k * d[2]);
                                f(v, u, (b[0] + k * d[0]) * r, (b[1] + k * d[1]) * r);
                                k += 1.0;
                            }
                        }
                    }
                }
            }
            RealMap::Grid { nodes, cols, .. } => {
                let cols = *cols;
                let nodes: Vec<[f64; 2]> = nodes.iter().map(|p| affine(a, *p)).collect();
                let cells = cols - 3;
                let per_cell = n * GRID_STEP;
                // The local coordinate of sample k of a cell, and its square and cube.
                let powers: Vec<[f64; 3]> = (0..per_cell)
                    .map(|k| {
                        let s = (k as f64 + 0.5) / per_cell as f64;
                        [s, s * s, s * s * s]
                    })
                    .collect();
                let mut column = vec![[0.0; 2]; cols];
                let mut coefficients = vec![[[0.0; 4]; 2]; cells];
                for v in 0..h {
                    let (gy, rv) = (v / GRID_STEP, v % GRID_STEP);
                    let r = &nodes[gy * cols..(gy + 4) * cols];
                    for j in 0..n {
                        // Along v: the sample row's value under every grid column.
                        let wt = cubic_weights(powers[rv * n + j][0]);
                        for (c, out) in column.iter_mut().enumerate() {
                            for k in 0..2 {
                                out[k] = wt[0] * r[c][k]
                                    + wt[1] * r[cols + c][k]
                                    + wt[2] * r[2 * cols + c][k]
                                    + wt[3] * r[3 * cols + c][k];
                            }
                        }
                        // Along u: one cubic per cell.
                        for (g, cf) in coefficients.iter_mut().enumerate() {
                            for k in 0..2 {
                                cf[k] = cubic_coefficients([
                                    column[g][k],
                                    column[g + 1][k],
                                    column[g + 2][k],
                                    column[g + 3][k],
                                ]);
                            }
                        }
                        for (g, [cx, cy]) in coefficients.iter().enumerate() {
                            let u0 = g * GRID_STEP;
                            for u in u0..(u0 + GRID_STEP).min(w) {
                                let base = (u - u0) * n;
                                for s in &powers[base..base + n] {
                                    let x = cx[0] + cx[1] * s[0] + cx[2] * s[1] + cx[3] * s[2];
                                    let y = cy[0] + cy[1] * s[0] + cy[2] * s[1] + cy[3] * s[2];
                                    f(v, u, x, y);
                                }
                            }
                        }
                    }
                }
            }
        }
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
    ) -> Result<(Vec<f32>, usize, usize), Error> {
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
    ) -> Result<RealOffsets, Error> {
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
            .map_err(|e| Error::invalid(format!("camera: {e}")))?;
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
    ) -> Result<(Vec<f32>, usize, usize), Error> {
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

/// The homography of a distortion-free `lens` at `mount` over a `w x h` image, `n x n`
/// samples per pixel; `None` if a corner's ray misses the floor (as floor-graph would say).
fn real_homography(
    lens: &Lens,
    mount: &Mount,
    w: usize,
    h: usize,
    n: usize,
) -> Option<RealOffsets> {
    // The ray in the level frame is T K^-1 [u, v, 1]; the offset is height (d0, -d1) / d2.
    let t = tilt_matrix(mount);
    let row = |r: usize, scale: f64| -> [f64; 3] {
        let (a, b, c) = (t[r][0] / lens.fx, t[r][1] / lens.fy, t[r][2]);
        [
            scale * a,
            scale * b,
            scale * (c - a * lens.cx - b * lens.cy),
        ]
    };
    let m = [row(0, mount.height), row(1, -mount.height), row(2, 1.0)];
    // The denominator is d2, affine in (u, v): positive everywhere if at the corners.
    let corners = [(-0.5, -0.5), (w as f64 - 0.5, -0.5), (-0.5, h as f64 - 0.5)];
    let ok = corners
        .iter()
        .chain(&[(w as f64 - 0.5, h as f64 - 0.5)])
        .all(|&(u, v)| m[2][0] * u + m[2][1] * v + m[2][2] > 1e-9);
    ok.then_some(RealOffsets {
        map: RealMap::Homography(m),
        w,
        h,
        n,
    })
}

/// The model of `padded` (a `w x h` image, `n x n` samples per pixel) on the grid of
/// [`RealMap::Grid`]; `None` if the model does not invert at a node or the interpolation
/// errs by more than [`GRID_TOLERANCE_PX`] at a cell centre.
fn real_grid(padded: &Camera, w: usize, h: usize, n: usize) -> Option<RealOffsets> {
    let (cells_u, cells_v) = (w.div_ceil(GRID_STEP), h.div_ceil(GRID_STEP));
    let (cols, rows) = (cells_u + 3, cells_v + 3);
    let node = |i: usize| -0.5 + GRID_STEP as f64 * (i as f64 - 1.0);
    let mut nodes = Vec::with_capacity(cols * rows);
    for r in 0..rows {
        for c in 0..cols {
            nodes.push(padded.pixel_to_floor([node(c), node(r)])?);
        }
    }
    let real = RealOffsets {
        map: RealMap::Grid { nodes, cols, rows },
        w,
        h,
        n,
    };
    let identity: Affine = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let tolerance = GRID_TOLERANCE_PX * padded.metres_per_pixel;
    let half = 0.5 * GRID_STEP as f64;
    for gy in 0..cells_v {
        for gx in 0..cells_u {
            let (u, v) = (node(gx + 1) + half, node(gy + 1) + half);
            let exact = padded.pixel_to_floor([u, v])?;
            let p = real.point(&identity, u, v);
            if (p[0] - exact[0]).hypot(p[1] - exact[1]) > tolerance {
                return None;
            }
        }
    }
    Some(real)
}

/// Every sample's floor offset from the model of `padded` (a `w x h` image, `n x n` samples
/// per pixel).
fn real_exact(padded: &Camera, w: usize, h: usize, n: usize) -> Result<RealOffsets, Error> {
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
    Ok(RealOffsets {
        map: RealMap::Exact(offsets),
        w,
        h,
        n,
    })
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
