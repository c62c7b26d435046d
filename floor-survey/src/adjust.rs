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
//!
//! This file sets the problem up ([`Problem`], [`AdjustConfig`]) and iterates ([`adjust`]);
//! `adjust/frame.rs` holds one frame's state (its floor points and their Jacobians),
//! `adjust/normal.rs` the normal equations and their sparse solve, `adjust/robust.rs` the
//! Huber weights.

use floor_graph::{Pose2, wrap_angle};
use serde::Serialize;

use crate::SurveyError;
use crate::register::Link;

mod frame;
mod normal;
mod robust;

use frame::{FrameState, RHO, from_vars, perp, rotate, to_px, to_vars};
use normal::{LinkTerms, Normal, solve};
use robust::huber_weight;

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
        let mut normal = Normal::<B>::new(index.clone(), n);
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
                let w = huber_weight(e[0].hypot(e[1]), config.huber_px);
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
