//! The joint adjustment: every pose from every inlier correspondence of every verified pair,
//! as one sparse robust least-squares problem.
//!
//! Unknowns are the camera poses `(t, yaw)` of the frames in the problem. A correspondence
//! `(a, b)` of link `(i, j)` says that `R(yaw_i) a + t_i = R(yaw_j) b + t_j`: point to point
//! on the floor, in pixels (metres over the scale), with a Huber loss. Anchors pull a frame
//! towards a known pose; odometry pulls a pair towards a measured relative pose. Gauss-Newton
//! steps solve the normal equations with faer's sparse Cholesky factorisation; they have one
//! 3 x 3 block per frame and per linked pair, so the cost grows with the number of pairs, not
//! with the square of the frames.

use std::collections::HashMap;

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use floor_graph::{Pose2, wrap_angle};

use crate::SurveyError;
use crate::register::Link;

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
    /// of 100).
    pub tolerance_px: f64,
}

impl Default for AdjustConfig {
    /// Huber at 1 px, at most 30 steps, stop below 1e-6 px.
    fn default() -> Self {
        Self {
            huber_px: 1.0,
            max_iterations: 30,
            tolerance_px: 1e-6,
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
    /// Verified pairs; only those with `use_link[k]` are used.
    pub links: &'a [Link],
    /// Which links take part.
    pub use_link: &'a [bool],
    /// Which frames are unknowns (the others are neither moved nor used).
    pub active: &'a [bool],
    /// A frame held fixed (the origin), or `None` when anchors fix the map frame.
    pub fixed: Option<usize>,
    /// Frames with known poses.
    pub anchors: &'a [Anchor],
    /// Relative pose priors.
    pub odometry: &'a [RelativePrior],
}

type Block = [[f64; 3]; 3];

struct Normal {
    index: Vec<Option<usize>>,
    blocks: HashMap<(usize, usize), Block>,
    g: Vec<f64>,
}

impl Normal {
    /// Adds `block` to `H[r][c]` (and implicitly its transpose), lower triangle only.
    fn add_block(&mut self, r: usize, c: usize, block: &Block) {
        let (r, c, transpose) = if r >= c { (r, c, false) } else { (c, r, true) };
        let dst = self.blocks.entry((r, c)).or_insert([[0.0; 3]; 3]);
        for (p, row) in dst.iter_mut().enumerate() {
            for (q, v) in row.iter_mut().enumerate() {
                *v += if transpose { block[q][p] } else { block[p][q] };
            }
        }
    }

    /// Adds a residual `e` (rows) with Jacobians `jacs` (frame, rows x 3) and weight `w`:
    /// `w J^T J` to the blocks and `w J^T e` to the gradient.
    fn residual(&mut self, e: &[f64], jacs: &[(usize, &[[f64; 3]])], w: f64) {
        let vars: Vec<(usize, &[[f64; 3]])> = jacs
            .iter()
            .filter_map(|&(f, j)| self.index[f].map(|v| (v, j)))
            .collect();
        for &(v, j) in &vars {
            for (row, &ek) in j.iter().zip(e) {
                for (p, &jp) in row.iter().enumerate() {
                    self.g[3 * v + p] += w * jp * ek;
                }
            }
        }
        for (k, &(va, ja)) in vars.iter().enumerate() {
            for &(vb, jb) in &vars[..=k] {
                let mut block = [[0.0; 3]; 3];
                for (row_a, row_b) in ja.iter().zip(jb) {
                    for (p, out) in block.iter_mut().enumerate() {
                        for (q, v) in out.iter_mut().enumerate() {
                            *v += w * row_a[p] * row_b[q];
                        }
                    }
                }
                self.add_block(va, vb, &block);
            }
        }
    }
}

/// The normal-equation terms of one link, accumulated over its correspondences before they
/// go into the sparse blocks: `H_ii`, `H_jj`, `H_ji`, `g_i`, `g_j`.
#[derive(Default)]
struct LinkTerms {
    hii: Block,
    hjj: Block,
    hji: Block,
    gi: [f64; 3],
    gj: [f64; 3],
}

impl LinkTerms {
    /// One correspondence residual `e` with `J_i = [I, pa]`, `J_j = -[I, pb]` and weight `w`.
    fn add(&mut self, e: [f64; 2], pa: [f64; 2], pb: [f64; 2], w: f64) {
        let ji = [[1.0, 0.0, pa[0]], [0.0, 1.0, pa[1]]];
        let jj = [[-1.0, 0.0, -pb[0]], [0.0, -1.0, -pb[1]]];
        for k in 0..2 {
            for p in 0..3 {
                self.gi[p] += w * ji[k][p] * e[k];
                self.gj[p] += w * jj[k][p] * e[k];
                for q in 0..3 {
                    self.hii[p][q] += w * ji[k][p] * ji[k][q];
                    self.hjj[p][q] += w * jj[k][p] * jj[k][q];
                    self.hji[p][q] += w * jj[k][p] * ji[k][q];
                }
            }
        }
    }

    fn commit(&self, normal: &mut Normal, i: usize, j: usize) {
        let (vi, vj) = (normal.index[i], normal.index[j]);
        if let Some(vi) = vi {
            normal.add_block(vi, vi, &self.hii);
            for p in 0..3 {
                normal.g[3 * vi + p] += self.gi[p];
            }
        }
        if let Some(vj) = vj {
            normal.add_block(vj, vj, &self.hjj);
            for p in 0..3 {
                normal.g[3 * vj + p] += self.gj[p];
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

/// Adjusts `poses` (camera poses, metres) in place.
///
/// # Errors
/// [`SurveyError::Solver`] if the normal equations are singular (a frame tied to nothing);
/// [`SurveyError::Diverged`] on a non-finite step.
pub fn adjust(
    poses: &mut [Pose2],
    problem: &Problem<'_>,
    config: &AdjustConfig,
) -> Result<AdjustStats, SurveyError> {
    let s = problem.scale;
    let mut index = vec![None; poses.len()];
    let mut n = 0;
    for (f, slot) in index.iter_mut().enumerate() {
        if problem.active.get(f).copied().unwrap_or(false) && Some(f) != problem.fixed {
            *slot = Some(n);
            n += 1;
        }
    }
    let mut stats = AdjustStats {
        iterations: 0,
        last_step_px: 0.0,
        residuals: 0,
    };
    if n == 0 {
        return Ok(stats);
    }
    let mut x: Vec<[f64; 3]> = poses.iter().map(|p| to_px(p, s)).collect();
    for it in 0..config.max_iterations {
        let mut normal = Normal {
            index: index.clone(),
            blocks: HashMap::new(),
            g: vec![0.0; 3 * n],
        };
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
            let (xi, xj) = (x[i], x[j]);
            let mut terms = LinkTerms::default();
            for [a, b] in &link.points {
                let ra = rotate(xi[2], *a);
                let rb = rotate(xj[2], *b);
                let e = [ra[0] + xi[0] - rb[0] - xj[0], ra[1] + xi[1] - rb[1] - xj[1]];
                let norm = e[0].hypot(e[1]);
                let w = if norm <= config.huber_px {
                    1.0
                } else {
                    config.huber_px / norm
                };
                terms.add(e, perp(ra), perp(rb), w);
                residuals += 1;
            }
            terms.commit(&mut normal, i, j);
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
        let delta = solve(&normal, n)?;
        let mut step: f64 = 0.0;
        for (f, slot) in index.iter().enumerate() {
            if let Some(v) = slot {
                let d = [delta[3 * v], delta[3 * v + 1], delta[3 * v + 2]];
                if !d.iter().all(|x| x.is_finite()) {
                    return Err(SurveyError::Diverged);
                }
                x[f][0] += d[0];
                x[f][1] += d[1];
                x[f][2] = wrap_angle(x[f][2] + d[2]);
                step = step.max(d[0].abs()).max(d[1].abs()).max(100.0 * d[2].abs());
            }
        }
        stats.iterations = it + 1;
        stats.last_step_px = step;
        if step < config.tolerance_px {
            break;
        }
    }
    for (f, p) in poses.iter_mut().enumerate() {
        if index[f].is_some() {
            *p = Pose2::new(x[f][0] * s, x[f][1] * s, x[f][2]);
        }
    }
    Ok(stats)
}

/// Solves `H delta = -g`.
fn solve(normal: &Normal, n: usize) -> Result<Vec<f64>, SurveyError> {
    let mut triplets = Vec::with_capacity(normal.blocks.len() * 9);
    for (&(r, c), block) in &normal.blocks {
        for (p, row) in block.iter().enumerate() {
            for (q, &v) in row.iter().enumerate() {
                let (gr, gc) = (3 * r + p, 3 * c + q);
                if gr >= gc && v != 0.0 {
                    triplets.push(Triplet::new(gr, gc, v));
                }
            }
        }
    }
    let h = SparseColMat::<usize, f64>::try_new_from_triplets(3 * n, 3 * n, &triplets)
        .map_err(|e| SurveyError::Solver(format!("{e:?}")))?;
    let llt = h.sp_cholesky(Side::Lower).map_err(|e| {
        SurveyError::Solver(format!(
            "the normal equations are not positive definite ({e:?}): a frame is tied to nothing"
        ))
    })?;
    let mut rhs = Mat::<f64>::from_fn(3 * n, 1, |i, _| -normal.g[i]);
    llt.solve_in_place(rhs.as_mut());
    Ok((0..3 * n).map(|i| rhs[(i, 0)]).collect())
}

/// RMS of a link's correspondence residuals under `poses`, pixels.
pub fn link_rms_px(link: &Link, poses: &[Pose2], scale: f64) -> f64 {
    let (xi, xj) = (
        to_px(&poses[link.from], scale),
        to_px(&poses[link.to], scale),
    );
    let sum: f64 = link
        .points
        .iter()
        .map(|[a, b]| {
            let ra = rotate(xi[2], *a);
            let rb = rotate(xj[2], *b);
            let e = [ra[0] + xi[0] - rb[0] - xj[0], ra[1] + xi[1] - rb[1] - xj[1]];
            e[0] * e[0] + e[1] * e[1]
        })
        .sum();
    (sum / link.points.len().max(1) as f64).sqrt()
}
