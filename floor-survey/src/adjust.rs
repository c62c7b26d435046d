//! The joint adjustment: every pose (and every frame's camera perturbation) from every
//! inlier correspondence of every verified pair, as one sparse robust least-squares problem.
//!
//! Unknowns are the camera poses `(t, yaw)` of the frames in the problem and, unless the
//! [`CameraFreedom`] is `Rigid`, a small perturbation `h_i` of each frame's rectified image
//! ([`Perturbation`]: the camera's tilt and height change of that moment). A correspondence
//! `(a, b)` of link `(i, j)` says that `R(yaw_i) h_i(a) + t_i = R(yaw_j) h_j(b) + t_j`: point
//! to point on the floor, in pixels (metres over the scale), with a Huber loss. Zero-mean
//! Gaussian priors on the perturbations fix what the images cannot tell (the average camera
//! is the calibrated one). Anchors pull a frame towards a known pose; odometry pulls a pair
//! towards a measured relative pose. Gauss-Newton steps solve the normal equations with
//! faer's sparse Cholesky factorisation; they have one block per frame and per linked pair,
//! so the cost grows with the number of pairs, not with the square of the frames.

use std::collections::HashMap;

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use floor_graph::{Pose2, wrap_angle};
use serde::Serialize;

use crate::SurveyError;
use crate::register::Link;

/// A frame's camera perturbation: how the floor it saw differs from what its rectified
/// image (the calibrated camera, level at its nominal height) says. A rectified point `r`
/// (pixels from the image centre, `+y` up) is at floor offset
/// `h(r) = M r / (1 + p . r)` from the frame's pose, with `M = (1 + scale) I + [[a, c], [c, -a]]`
/// (`stretch = [a, c]`) and `p = perspective`.
///
/// That is the general plane homography that keeps the image centre where it is and does
/// not turn it (`h(0) = 0`, a symmetric Jacobian there): exactly what a tilt and a height
/// change do to a pinhole's view of the floor, once the frame's pose is defined as the floor
/// point under the image centre and the local rotation there. To first order in the tilt
/// `(roll, pitch)` and the relative height change `dh`, with focal length `f` pixels:
/// `scale = dh`, `perspective = -(pitch, roll) / f`, and the stretch is of second order
/// (`~ tilt^2`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Perturbation {
    /// Relative scale change (the height change, a fraction).
    pub scale: f64,
    /// Perspective terms `(p_x, p_y)`, per pixel.
    pub perspective: [f64; 2],
    /// Anisotropic stretch `(a, c)`, dimensionless.
    pub stretch: [f64; 2],
}

impl Perturbation {
    /// No perturbation: the calibrated camera exactly.
    pub const NONE: Self = Self {
        scale: 0.0,
        perspective: [0.0, 0.0],
        stretch: [0.0, 0.0],
    };

    /// `h(r)`: where on the floor (pixels from the frame's pose, in its frame) the rectified
    /// point `r` is; `None` near the horizon of the perspective (never for a real tilt).
    pub fn apply(&self, r: [f64; 2]) -> Option<[f64; 2]> {
        let d = 1.0 + self.perspective[0] * r[0] + self.perspective[1] * r[1];
        if !d.is_finite() || d <= 0.1 {
            return None;
        }
        let m = self.matrix();
        Some([
            (m[0][0] * r[0] + m[0][1] * r[1]) / d,
            (m[1][0] * r[0] + m[1][1] * r[1]) / d,
        ])
    }

    /// `M`.
    pub fn matrix(&self) -> [[f64; 2]; 2] {
        let [a, c] = self.stretch;
        let s = 1.0 + self.scale;
        [[s + a, c], [c, s - a]]
    }

    /// The tilt it amounts to for a focal length of `focal_px` pixels, radians: the angle
    /// between the camera's axis and the floor normal, `atan(f |p|)`.
    pub fn tilt_rad(&self, focal_px: f64) -> f64 {
        (focal_px * self.perspective[0].hypot(self.perspective[1])).atan()
    }

    fn is_finite(&self) -> bool {
        self.scale.is_finite()
            && self.perspective.iter().all(|v| v.is_finite())
            && self.stretch.iter().all(|v| v.is_finite())
    }
}

/// What the adjustment estimates of each frame's camera besides its pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraFreedom {
    /// Nothing: each frame is a rigid motion of the floor (the calibrated camera, exactly).
    Rigid,
    /// Height and tilt to first order: scale and perspective, 3 per frame.
    Tilt,
    /// The whole [`Perturbation`]: scale, perspective and stretch, 5 per frame (exact for
    /// any tilt and height change).
    Homography,
}

impl CameraFreedom {
    /// Perturbation parameters per frame.
    pub const fn parameters(self) -> usize {
        match self {
            Self::Rigid => 0,
            Self::Tilt => 3,
            Self::Homography => 5,
        }
    }
}

impl std::str::FromStr for CameraFreedom {
    type Err = String;

    /// `rigid`, `tilt` or `homography`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rigid" => Ok(Self::Rigid),
            "tilt" => Ok(Self::Tilt),
            "homography" => Ok(Self::Homography),
            _ => Err(format!(
                "camera freedom {s:?}: expected rigid, tilt or homography"
            )),
        }
    }
}

/// A frame held near a known camera pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anchor {
    /// The frame.
    pub frame: usize,
    /// Its known camera pose, metres and radians.
    pub pose: Pose2,
    /// Standard deviation of the position, metres.
    pub sigma_xy: f64,
    /// Standard deviation of the yaw, radians.
    pub sigma_yaw: f64,
}

/// A measured relative pose between two frames (wheel odometry).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelativePrior {
    /// The earlier frame.
    pub from: usize,
    /// The later frame.
    pub to: usize,
    /// The pose of `to`'s camera in `from`'s camera frame: `T_from^-1 T_to`.
    pub relative: Pose2,
    /// Standard deviation of each position component, metres.
    pub sigma_xy: f64,
    /// Standard deviation of the yaw, radians.
    pub sigma_yaw: f64,
}

/// Settings of the adjustment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdjustConfig {
    /// Huber loss: residuals beyond this many pixels count linearly.
    pub huber_px: f64,
    /// Most Gauss-Newton steps.
    pub max_iterations: usize,
    /// Stop when no pose moves by more than this, pixels (or radians times a pixel radius
    /// of 100; a perturbation by what it moves a point 100 px from the centre).
    pub tolerance_px: f64,
    /// What is estimated of each frame's camera.
    pub freedom: CameraFreedom,
    /// Prior standard deviation of each tilt component (roll, pitch) of a frame, radians:
    /// the perspective terms get `tan(sigma) / f`, the stretch `tan(sigma)^2`.
    pub tilt_sigma_rad: f64,
    /// Prior standard deviation of a frame's relative height change (its scale).
    pub height_sigma: f64,
}

impl Default for AdjustConfig {
    /// Huber at 1 px, at most 30 steps, stop below 1e-6 px; tilt and height per frame with
    /// priors of 2 degrees and 3 %.
    fn default() -> Self {
        Self {
            huber_px: 1.0,
            max_iterations: 30,
            tolerance_px: 1e-6,
            freedom: CameraFreedom::Tilt,
            tilt_sigma_rad: 2f64.to_radians(),
            height_sigma: 0.03,
        }
    }
}

/// What one adjustment did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdjustStats {
    /// Gauss-Newton steps taken.
    pub iterations: usize,
    /// The largest pose change of the last step, pixels.
    pub last_step_px: f64,
    /// Correspondence residuals used.
    pub residuals: usize,
}

/// The problem: which frames are unknowns, and what ties them.
#[derive(Clone, Copy, Debug)]
pub struct Problem<'a> {
    /// Metres per pixel.
    pub scale: f64,
    /// Focal length of the rectified camera, pixels (its height over the scale): converts
    /// the tilt prior into one on the perspective terms.
    pub focal_px: f64,
    /// Verified pairs; only those with `use_link[k]` are used.
    pub links: &'a [Link],
    /// Which links take part.
    pub use_link: &'a [bool],
    /// Which frames are unknowns (the others are neither moved nor used).
    pub active: &'a [bool],
    /// A frame whose pose is held fixed (the origin; its perturbation is still estimated),
    /// or `None` when anchors fix the map frame.
    pub fixed: Option<usize>,
    /// Frames with known poses.
    pub anchors: &'a [Anchor],
    /// Relative pose priors.
    pub odometry: &'a [RelativePrior],
}

/// One internal unit of a perturbation variable moves a point this many pixels from the
/// centre by about a pixel (the variables are scaled so).
const RHO: f64 = 100.0;

/// Internal (scaled) perturbation variables, in the order scale, perspective x and y,
/// stretch a and c; a freedom of `k` parameters estimates the first `k`.
fn to_vars(p: &Perturbation) -> [f64; 5] {
    [
        p.scale * RHO,
        p.perspective[0] * RHO * RHO,
        p.perspective[1] * RHO * RHO,
        p.stretch[0] * RHO,
        p.stretch[1] * RHO,
    ]
}

fn from_vars(v: &[f64; 5]) -> Perturbation {
    Perturbation {
        scale: v[0] / RHO,
        perspective: [v[1] / (RHO * RHO), v[2] / (RHO * RHO)],
        stretch: [v[3] / RHO, v[4] / RHO],
    }
}

type Block<const B: usize> = [[f64; B]; B];

/// Two residual rows of a frame's `B` variables.
type Rows<const B: usize> = [[f64; B]; 2];

struct Normal<const B: usize> {
    index: Vec<Option<usize>>,
    blocks: HashMap<(usize, usize), Block<B>>,
    g: Vec<f64>,
}

impl<const B: usize> Normal<B> {
    /// Adds `block` to `H[r][c]` (and implicitly its transpose), lower triangle only.
    fn add_block(&mut self, r: usize, c: usize, block: &Block<B>) {
        let (r, c, transpose) = if r >= c { (r, c, false) } else { (c, r, true) };
        let dst = self.blocks.entry((r, c)).or_insert([[0.0; B]; B]);
        for (p, row) in dst.iter_mut().enumerate() {
            for (q, v) in row.iter_mut().enumerate() {
                *v += if transpose { block[q][p] } else { block[p][q] };
            }
        }
    }

    /// Adds a residual `e` (rows) on the poses only, with Jacobians `jacs` (frame, rows x 3)
    /// and weight `w`: `w J^T J` to the blocks and `w J^T e` to the gradient.
    fn residual(&mut self, e: &[f64], jacs: &[(usize, &[[f64; 3]])], w: f64) {
        let vars: Vec<(usize, &[[f64; 3]])> = jacs
            .iter()
            .filter_map(|&(f, j)| self.index[f].map(|v| (v, j)))
            .collect();
        for &(v, j) in &vars {
            for (row, &ek) in j.iter().zip(e) {
                for (p, &jp) in row.iter().enumerate() {
                    self.g[B * v + p] += w * jp * ek;
                }
            }
        }
        for (k, &(va, ja)) in vars.iter().enumerate() {
            for &(vb, jb) in &vars[..=k] {
                let mut block = [[0.0; B]; B];
                for (row_a, row_b) in ja.iter().zip(jb) {
                    for (p, out) in block.iter_mut().take(3).enumerate() {
                        for (q, v) in out.iter_mut().take(3).enumerate() {
                            *v += w * row_a[p] * row_b[q];
                        }
                    }
                }
                self.add_block(va, vb, &block);
            }
        }
    }

    /// A zero-mean prior of weight `w` on variable `k` (value `x`) of frame `f`.
    fn prior(&mut self, f: usize, k: usize, x: f64, w: f64) {
        if let Some(v) = self.index[f] {
            let mut block = [[0.0; B]; B];
            block[k][k] = w;
            self.add_block(v, v, &block);
            self.g[B * v + k] += w * x;
        }
    }
}

/// The normal-equation terms of one link, accumulated over its correspondences before they
/// go into the sparse blocks: `H_ii`, `H_jj` (upper triangles), `H_ji`, `g_i`, `g_j`.
struct LinkTerms<const B: usize> {
    hii: Block<B>,
    hjj: Block<B>,
    hji: Block<B>,
    gi: [f64; B],
    gj: [f64; B],
}

impl<const B: usize> LinkTerms<B> {
    fn new() -> Self {
        Self {
            hii: [[0.0; B]; B],
            hjj: [[0.0; B]; B],
            hji: [[0.0; B]; B],
            gi: [0.0; B],
            gj: [0.0; B],
        }
    }

    /// One correspondence residual `e = F_i - F_j` with `dF_i = ji`, `dF_j = jj` (the
    /// Jacobian of `e` with respect to frame `j` is `-jj`) and weight `w`.
    #[inline]
    #[allow(clippy::needless_range_loop)]
    fn add(&mut self, e: [f64; 2], ji: &[[f64; B]; 2], jj: &[[f64; B]; 2], w: f64) {
        for k in 0..2 {
            let (a, b) = (&ji[k], &jj[k]);
            let we = w * e[k];
            for p in 0..B {
                self.gi[p] += a[p] * we;
                self.gj[p] -= b[p] * we;
                let (wa, wb) = (w * a[p], w * b[p]);
                for q in p..B {
                    self.hii[p][q] += wa * a[q];
                    self.hjj[p][q] += wb * b[q];
                }
                for q in 0..B {
                    self.hji[p][q] -= wb * a[q];
                }
            }
        }
    }

    #[allow(clippy::needless_range_loop)]
    fn commit(&mut self, normal: &mut Normal<B>, i: usize, j: usize) {
        for h in [&mut self.hii, &mut self.hjj] {
            for p in 0..B {
                for q in 0..p {
                    h[p][q] = h[q][p];
                }
            }
        }
        let (vi, vj) = (normal.index[i], normal.index[j]);
        if let Some(vi) = vi {
            normal.add_block(vi, vi, &self.hii);
            for p in 0..B {
                normal.g[B * vi + p] += self.gi[p];
            }
        }
        if let Some(vj) = vj {
            normal.add_block(vj, vj, &self.hjj);
            for p in 0..B {
                normal.g[B * vj + p] += self.gj[p];
            }
        }
        if let (Some(vi), Some(vj)) = (vi, vj) {
            normal.add_block(vj, vi, &self.hji);
        }
    }
}

fn perp(p: [f64; 2]) -> [f64; 2] {
    [-p[1], p[0]]
}

fn rotate(yaw: f64, p: [f64; 2]) -> [f64; 2] {
    let (s, c) = yaw.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

/// Poses in pixel units: `(t / scale, yaw)`.
fn to_px(p: &Pose2, scale: f64) -> [f64; 3] {
    [p.x / scale, p.y / scale, p.yaw]
}

/// One frame's state in a step: pose (pixels), rotation, perturbation.
#[derive(Clone, Copy)]
struct FrameState {
    t: [f64; 2],
    sin_cos: (f64, f64),
    m: [[f64; 2]; 2],
    p: [f64; 2],
}

impl FrameState {
    fn new(x: &[f64; 3], pert: &Perturbation) -> Self {
        Self {
            t: [x[0], x[1]],
            sin_cos: x[2].sin_cos(),
            m: pert.matrix(),
            p: pert.perspective,
        }
    }

    #[inline]
    fn rot(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.sin_cos;
        [c * v[0] - s * v[1], s * v[0] + c * v[1]]
    }

    /// The floor point (pixels, map frame) of rectified point `r`.
    #[inline]
    fn point(&self, r: [f64; 2]) -> [f64; 2] {
        let d = 1.0 + self.p[0] * r[0] + self.p[1] * r[1];
        let m = &self.m;
        let h = [
            (m[0][0] * r[0] + m[0][1] * r[1]) / d,
            (m[1][0] * r[0] + m[1][1] * r[1]) / d,
        ];
        let rh = self.rot(h);
        [rh[0] + self.t[0], rh[1] + self.t[1]]
    }

    /// The floor point of `r` and its Jacobian with respect to the frame's variables
    /// (`B - 3` perturbation variables, scaled as in [`to_vars`]).
    #[inline]
    fn point_jacobian<const B: usize>(&self, r: [f64; 2]) -> ([f64; 2], [[f64; B]; 2]) {
        let d = 1.0 + self.p[0] * r[0] + self.p[1] * r[1];
        let inv = 1.0 / d;
        let m = &self.m;
        let h = [
            (m[0][0] * r[0] + m[0][1] * r[1]) * inv,
            (m[1][0] * r[0] + m[1][1] * r[1]) * inv,
        ];
        let rh = self.rot(h);
        let mut j = [[0.0; B]; 2];
        j[0][0] = 1.0;
        j[1][1] = 1.0;
        j[0][2] = -rh[1];
        j[1][2] = rh[0];
        let mut col = |k: usize, v: [f64; 2]| {
            let rv = self.rot(v);
            j[0][k] = rv[0];
            j[1][k] = rv[1];
        };
        if B > 3 {
            let u = inv / RHO;
            col(3, [r[0] * u, r[1] * u]);
        }
        if B > 5 {
            let u = -inv / (RHO * RHO);
            col(4, [h[0] * r[0] * u, h[1] * r[0] * u]);
            col(5, [h[0] * r[1] * u, h[1] * r[1] * u]);
        }
        if B > 7 {
            let u = inv / RHO;
            col(6, [r[0] * u, -r[1] * u]);
            col(7, [r[1] * u, r[0] * u]);
        }
        ([rh[0] + self.t[0], rh[1] + self.t[1]], j)
    }

    /// The rectified point of this frame that sees floor point `f` (pixels, map frame):
    /// `h^-1(R^T (f - t))`, or `None` beyond the perspective's horizon.
    #[inline]
    fn project(&self, f: [f64; 2]) -> Option<[f64; 2]> {
        let (s, c) = self.sin_cos;
        let z = [f[0] - self.t[0], f[1] - self.t[1]];
        let y = [c * z[0] + s * z[1], -s * z[0] + c * z[1]];
        let (r, _) = self.invert(y)?;
        Some(r)
    }

    /// `h^-1(y)` and `(M - y p^T)^-1`.
    #[inline]
    fn invert(&self, y: [f64; 2]) -> Option<([f64; 2], [[f64; 2]; 2])> {
        let m = &self.m;
        let n = [
            [m[0][0] - y[0] * self.p[0], m[0][1] - y[0] * self.p[1]],
            [m[1][0] - y[1] * self.p[0], m[1][1] - y[1] * self.p[1]],
        ];
        let det = n[0][0] * n[1][1] - n[0][1] * n[1][0];
        if !det.is_finite() || det.abs() <= 1e-12 {
            return None;
        }
        let ni = [
            [n[1][1] / det, -n[0][1] / det],
            [-n[1][0] / det, n[0][0] / det],
        ];
        let r = [
            ni[0][0] * y[0] + ni[0][1] * y[1],
            ni[1][0] * y[0] + ni[1][1] * y[1],
        ];
        Some((r, ni))
    }

    /// The residual of observing floor point `f` (with Jacobian `jf`, 2 x B, with respect
    /// to the other frame's variables) at rectified point `b` of this frame, in this frame's
    /// rectified pixels: `e = h^-1(R^T (f - t)) - b`, its Jacobian with respect to the other
    /// frame (`K R^T jf`) and minus its Jacobian with respect to this frame (`K [R^T, perp(y),
    /// dh/dv]`, with `K` the inverse of `h`'s Jacobian at the projection).
    #[inline]
    fn reprojection<const B: usize>(
        &self,
        f: [f64; 2],
        jf: &[[f64; B]; 2],
        b: [f64; 2],
    ) -> Option<([f64; 2], Rows<B>, Rows<B>)> {
        let (sn, c) = self.sin_cos;
        let z = [f[0] - self.t[0], f[1] - self.t[1]];
        let y = [c * z[0] + sn * z[1], -sn * z[0] + c * z[1]];
        let (r, ni) = self.invert(y)?;
        let d = 1.0 + self.p[0] * r[0] + self.p[1] * r[1];
        if !d.is_finite() || d <= 0.1 {
            return None;
        }
        // K = D (M - y p^T)^-1; K R^T.
        let k = [[d * ni[0][0], d * ni[0][1]], [d * ni[1][0], d * ni[1][1]]];
        let krt = [
            [k[0][0] * c - k[0][1] * sn, k[0][0] * sn + k[0][1] * c],
            [k[1][0] * c - k[1][1] * sn, k[1][0] * sn + k[1][1] * c],
        ];
        let mut ji = [[0.0; B]; 2];
        for q in 0..B {
            let (a0, a1) = (jf[0][q], jf[1][q]);
            ji[0][q] = krt[0][0] * a0 + krt[0][1] * a1;
            ji[1][q] = krt[1][0] * a0 + krt[1][1] * a1;
        }
        // Columns of [R^T (as dt), perp(y) (as dyaw), dh/dv at r] before K.
        let mut jj = [[0.0; B]; 2];
        let mut col = |q: usize, v: [f64; 2]| {
            jj[0][q] = k[0][0] * v[0] + k[0][1] * v[1];
            jj[1][q] = k[1][0] * v[0] + k[1][1] * v[1];
        };
        col(0, [c, -sn]);
        col(1, [sn, c]);
        col(2, [-y[1], y[0]]);
        let inv = 1.0 / d;
        if B > 3 {
            let u = inv / RHO;
            col(3, [r[0] * u, r[1] * u]);
        }
        if B > 5 {
            let u = -inv / (RHO * RHO);
            col(4, [y[0] * r[0] * u, y[1] * r[0] * u]);
            col(5, [y[0] * r[1] * u, y[1] * r[1] * u]);
        }
        if B > 7 {
            let u = inv / RHO;
            col(6, [r[0] * u, -r[1] * u]);
            col(7, [r[1] * u, r[0] * u]);
        }
        Some(([r[0] - b[0], r[1] - b[1]], ji, jj))
    }
}

/// Adjusts `poses` (camera poses, metres) and `perturbations` in place (one per frame; the
/// parameters that `config.freedom` does not estimate are held at their given values).
///
/// # Errors
/// [`SurveyError::BadConfig`] if `perturbations` does not match `poses`;
/// [`SurveyError::Solver`] if the normal equations are singular (a frame tied to nothing);
/// [`SurveyError::Diverged`] on a non-finite step.
pub fn adjust(
    poses: &mut [Pose2],
    perturbations: &mut [Perturbation],
    problem: &Problem<'_>,
    config: &AdjustConfig,
) -> Result<AdjustStats, SurveyError> {
    if perturbations.len() != poses.len() {
        return Err(SurveyError::BadConfig(
            "one perturbation per frame is needed",
        ));
    }
    match config.freedom {
        CameraFreedom::Rigid => adjust_with::<3>(poses, perturbations, problem, config),
        CameraFreedom::Tilt => adjust_with::<6>(poses, perturbations, problem, config),
        CameraFreedom::Homography => adjust_with::<8>(poses, perturbations, problem, config),
    }
}

fn adjust_with<const B: usize>(
    poses: &mut [Pose2],
    perturbations: &mut [Perturbation],
    problem: &Problem<'_>,
    config: &AdjustConfig,
) -> Result<AdjustStats, SurveyError> {
    let s = problem.scale;
    let k = B - 3;
    let mut index = vec![None; poses.len()];
    let mut n = 0;
    for (f, slot) in index.iter_mut().enumerate() {
        let active = problem.active.get(f).copied().unwrap_or(false);
        if active && (k > 0 || Some(f) != problem.fixed) {
            *slot = Some(n);
            n += 1;
        }
    }
    // The fixed frame's pose columns are held (its perturbation, if any, is not).
    let mut pinned = vec![false; B * n];
    if let Some(v) = problem.fixed.and_then(|f| index.get(f).copied().flatten()) {
        pinned[B * v..B * v + 3].fill(true);
    }
    let mut stats = AdjustStats {
        iterations: 0,
        last_step_px: 0.0,
        residuals: 0,
    };
    if n == 0 {
        return Ok(stats);
    }
    // Prior weights of the perturbation variables (internal units).
    let tilt = config.tilt_sigma_rad.tan();
    let sigmas = [
        config.height_sigma * RHO,
        tilt / problem.focal_px * RHO * RHO,
        tilt / problem.focal_px * RHO * RHO,
        tilt * tilt * RHO,
        tilt * tilt * RHO,
    ];
    let mut x: Vec<[f64; 3]> = poses.iter().map(|p| to_px(p, s)).collect();
    let mut v: Vec<[f64; 5]> = perturbations.iter().map(to_vars).collect();
    for it in 0..config.max_iterations {
        let mut normal = Normal::<B> {
            index: index.clone(),
            blocks: HashMap::new(),
            g: vec![0.0; B * n],
        };
        let state: Vec<FrameState> = x
            .iter()
            .zip(&v)
            .map(|(x, v)| FrameState::new(x, &from_vars(v)))
            .collect();
        let mut residuals = 0;
        for (link, _) in problem
            .links
            .iter()
            .zip(problem.use_link)
            .filter(|(_, u)| **u)
        {
            let (i, j) = (link.from, link.to);
            if !(problem.active[i] && problem.active[j]) {
                continue;
            }
            let (si, sj) = (&state[i], &state[j]);
            let mut terms = LinkTerms::<B>::new();
            for [a, b] in &link.points {
                let (fa, ja) = si.point_jacobian::<B>(*a);
                let Some((e, ji, jj)) = sj.reprojection::<B>(fa, &ja, *b) else {
                    continue;
                };
                let norm = e[0].hypot(e[1]);
                let w = if norm <= config.huber_px {
                    1.0
                } else {
                    config.huber_px / norm
                };
                terms.add(e, &ji, &jj, w);
                residuals += 1;
            }
            terms.commit(&mut normal, i, j);
        }
        for (f, vf) in v.iter().enumerate() {
            for (q, (&value, &sigma)) in vf.iter().zip(&sigmas).take(k).enumerate() {
                normal.prior(f, 3 + q, value, sigma.powi(-2));
            }
        }
        for anchor in problem.anchors {
            let f = anchor.frame;
            if !problem.active.get(f).copied().unwrap_or(false) {
                continue;
            }
            let target = to_px(&anchor.pose, s);
            let wxy = (s / anchor.sigma_xy).powi(2);
            let wyaw = anchor.sigma_yaw.powi(-2);
            let ex = [x[f][0] - target[0], x[f][1] - target[1]];
            normal.residual(&ex, &[(f, &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])], wxy);
            let eyaw = [wrap_angle(x[f][2] - target[2])];
            normal.residual(&eyaw, &[(f, &[[0.0, 0.0, 1.0]])], wyaw);
        }
        for prior in problem.odometry {
            let (i, j) = (prior.from, prior.to);
            if !(problem.active[i] && problem.active[j]) {
                continue;
            }
            let (xi, xj) = (x[i], x[j]);
            let d = [xj[0] - xi[0], xj[1] - xi[1]];
            // e_t = R(-yaw_i) d - z_t; d/dyaw_i of R(-yaw) d is -perp(R(-yaw) d).
            let rd = rotate(-xi[2], d);
            let z = to_px(&prior.relative, s);
            let et = [rd[0] - z[0], rd[1] - z[1]];
            let (sn, c) = xi[2].sin_cos();
            let prd = perp(rd);
            let ji = [[-c, -sn, -prd[0]], [sn, -c, -prd[1]]];
            let jj = [[c, sn, 0.0], [-sn, c, 0.0]];
            let wxy = (s / prior.sigma_xy).powi(2);
            normal.residual(&et, &[(i, &ji), (j, &jj)], wxy);
            let eyaw = [wrap_angle(xj[2] - xi[2] - z[2])];
            let wyaw = prior.sigma_yaw.powi(-2);
            normal.residual(
                &eyaw,
                &[(i, &[[0.0, 0.0, -1.0]]), (j, &[[0.0, 0.0, 1.0]])],
                wyaw,
            );
        }
        stats.residuals = residuals;
        let delta = solve::<B>(&normal, &pinned, n)?;
        let mut step: f64 = 0.0;
        for (f, slot) in index.iter().enumerate() {
            if let Some(var) = slot {
                let d = &delta[B * var..B * var + B];
                if !d.iter().all(|x| x.is_finite()) {
                    return Err(SurveyError::Diverged);
                }
                x[f][0] += d[0];
                x[f][1] += d[1];
                x[f][2] = wrap_angle(x[f][2] + d[2]);
                step = step.max(d[0].abs()).max(d[1].abs()).max(100.0 * d[2].abs());
                for (q, dq) in d[3..].iter().enumerate() {
                    v[f][q] += dq;
                    step = step.max(dq.abs());
                }
            }
        }
        stats.iterations = it + 1;
        stats.last_step_px = step;
        if step < config.tolerance_px {
            break;
        }
    }
    for (f, p) in poses.iter_mut().enumerate() {
        if index[f].is_none() {
            continue;
        }
        if Some(f) != problem.fixed {
            *p = Pose2::new(x[f][0] * s, x[f][1] * s, x[f][2]);
        }
        if k > 0 {
            let q = from_vars(&v[f]);
            if !q.is_finite() {
                return Err(SurveyError::Diverged);
            }
            perturbations[f] = q;
        }
    }
    Ok(stats)
}

/// Solves `H delta = -g`, with the `pinned` variables held at zero.
fn solve<const B: usize>(
    normal: &Normal<B>,
    pinned: &[bool],
    n: usize,
) -> Result<Vec<f64>, SurveyError> {
    let mut triplets = Vec::with_capacity(normal.blocks.len() * B * B);
    for (&(r, c), block) in &normal.blocks {
        for (p, row) in block.iter().enumerate() {
            for (q, &v) in row.iter().enumerate() {
                let (gr, gc) = (B * r + p, B * c + q);
                if gr >= gc && v != 0.0 && !pinned[gr] && !pinned[gc] {
                    triplets.push(Triplet::new(gr, gc, v));
                }
            }
        }
    }
    for (i, _) in pinned.iter().enumerate().filter(|(_, p)| **p) {
        triplets.push(Triplet::new(i, i, 1.0));
    }
    let h = SparseColMat::<usize, f64>::try_new_from_triplets(B * n, B * n, &triplets)
        .map_err(|e| SurveyError::Solver(format!("{e:?}")))?;
    let llt = h.sp_cholesky(Side::Lower).map_err(|e| {
        SurveyError::Solver(format!(
            "the normal equations are not positive definite ({e:?}): a frame is tied to nothing"
        ))
    })?;
    let mut rhs = Mat::<f64>::from_fn(B * n, 1, |i, _| if pinned[i] { 0.0 } else { -normal.g[i] });
    llt.solve_in_place(rhs.as_mut());
    Ok((0..B * n).map(|i| rhs[(i, 0)]).collect())
}

/// The floor point (metres, map frame) that rectified point `r` (pixels from the image
/// centre, `+y` up) of a frame at camera pose `pose` with `perturbation` is.
pub fn floor_point(pose: &Pose2, perturbation: &Perturbation, scale: f64, r: [f64; 2]) -> [f64; 2] {
    let p = FrameState::new(&to_px(pose, scale), perturbation).point(r);
    [p[0] * scale, p[1] * scale]
}

/// RMS of a link's correspondence residuals under `poses` and `perturbations`, pixels: each
/// `from` point carried to the floor and back into the `to` frame, against its match there.
pub fn link_rms_px(
    link: &Link,
    poses: &[Pose2],
    perturbations: &[Perturbation],
    scale: f64,
) -> f64 {
    let (si, sj) = (
        FrameState::new(&to_px(&poses[link.from], scale), &perturbations[link.from]),
        FrameState::new(&to_px(&poses[link.to], scale), &perturbations[link.to]),
    );
    let sum: f64 = link
        .points
        .iter()
        .map(|[a, b]| {
            let Some(rb) = sj.project(si.point(*a)) else {
                return f64::INFINITY;
            };
            let e = [rb[0] - b[0], rb[1] - b[1]];
            e[0] * e[0] + e[1] * e[1]
        })
        .sum();
    (sum / link.points.len().max(1) as f64).sqrt()
}
