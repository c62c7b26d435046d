//! Fusion of per-neighbour candidates into one pose: circular median of the yaws, DBSCAN over
//! the positions, mean of the largest cluster, and a covariance.

use crate::PoseError;
use crate::candidate::Candidate;
use crate::dbscan::dbscan;
use crate::pose::{Pose2, wrap_angle};
use crate::rotation::circular_median;

/// Which position each candidate contributes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PositionMode {
    /// The query centre projected through the fit (sub-pixel; our default).
    #[default]
    Projected,
    /// The neighbour's own position, as in the paper (bounded by the map spacing).
    Neighbour,
}

/// Fusion settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FusionConfig {
    /// Which position candidates to cluster.
    pub mode: PositionMode,
    /// DBSCAN neighbourhood radius, metres.
    pub eps_m: f64,
    /// DBSCAN core-point size, the point itself included. `1` makes every candidate a
    /// cluster of its own at worst, so fusion fails only without candidates.
    pub min_points: usize,
}

impl Default for FusionConfig {
    /// Projected positions, `eps` 5 mm, `min_points` 1.
    fn default() -> Self {
        Self {
            mode: PositionMode::Projected,
            eps_m: 0.005,
            min_points: 1,
        }
    }
}

/// The fused pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Camera pose: the mean position of the largest cluster and the circular median of all
    /// candidates' yaws.
    pub pose: Pose2,
    /// Covariance of `(x, y, yaw)` in square metres and radians: the cluster's spread
    /// (sample covariance divided by its size) plus the members' residual variances
    /// (divided by the size squared). In [`PositionMode::Neighbour`] each member also adds
    /// its offset from its projected position, the error the paper's mode makes.
    pub covariance: [[f64; 3]; 3],
    /// Candidates in the chosen cluster.
    pub cluster_size: usize,
    /// Inliers summed over the chosen cluster.
    pub inliers: usize,
    /// Candidates given.
    pub candidates: usize,
}

/// Fuses candidates (at most `N`) into one pose.
///
/// The largest cluster wins; ties go to the larger inlier sum, then to the cluster found
/// first.
///
/// # Errors
///
/// Invalid input: [`PoseError::BadParameter`] (eps, min_points),
/// [`PoseError::CapacityExceeded`], [`PoseError::NonFinite`] (index of the candidate).
/// Failed: [`PoseError::NoCandidates`], [`PoseError::NoCluster`].
pub fn fuse<const N: usize>(
    candidates: &[Candidate],
    config: &FusionConfig,
) -> Result<Estimate, PoseError> {
    if candidates.len() > N {
        return Err(PoseError::CapacityExceeded {
            found: candidates.len(),
            capacity: N,
        });
    }
    let finite = |c: &Candidate| {
        c.yaw.is_finite()
            && c.neighbour_position
                .iter()
                .chain(&c.projected_position)
                .all(|v| v.is_finite())
            && !c.position_variance.is_nan()
            && !c.yaw_variance.is_nan()
    };
    if let Some(index) = candidates.iter().position(|c| !finite(c)) {
        return Err(PoseError::NonFinite { index });
    }
    let position = |c: &Candidate| match config.mode {
        PositionMode::Projected => c.projected_position,
        PositionMode::Neighbour => c.neighbour_position,
    };
    let n = candidates.len();
    let mut points = [[0.0f64; 2]; N];
    let mut yaws = [0.0f64; N];
    for ((c, p), y) in candidates
        .iter()
        .zip(points.iter_mut())
        .zip(yaws.iter_mut())
    {
        *p = position(c);
        *y = c.yaw;
    }
    let clustering = dbscan::<N>(&points[..n], config.eps_m, config.min_points)?;
    if n == 0 {
        return Err(PoseError::NoCandidates);
    }
    let yaw = circular_median(&yaws[..n])?;
    let mut best: Option<(usize, usize, usize)> = None; // (cluster, size, inliers)
    for cl in 0..clustering.cluster_count() {
        let (mut size, mut inliers) = (0usize, 0usize);
        for (i, c) in candidates.iter().enumerate() {
            if clustering.label(i) == Some(cl) {
                size += 1;
                inliers = inliers.saturating_add(c.inliers);
            }
        }
        if best.is_none_or(|(_, s, k)| size > s || (size == s && inliers > k)) {
            best = Some((cl, size, inliers));
        }
    }
    let Some((cl, size, inliers)) = best else {
        return Err(PoseError::NoCluster);
    };
    let labels = &clustering;
    let members = || {
        candidates
            .iter()
            .enumerate()
            .filter(move |&(i, _)| labels.label(i) == Some(cl))
            .map(|(_, c)| c)
    };
    let nf = size as f64;
    let z = |c: &Candidate| {
        let p = position(c);
        [p[0], p[1], wrap_angle(c.yaw - yaw)]
    };
    let mut mean = [0.0f64; 3];
    for c in members() {
        for (m, v) in mean.iter_mut().zip(z(c)) {
            *m += v / nf;
        }
    }
    let mut cov = [[0.0f64; 3]; 3];
    if size >= 2 {
        for c in members() {
            let v = z(c);
            let d = [v[0] - mean[0], v[1] - mean[1], v[2] - mean[2]];
            for (row, di) in cov.iter_mut().zip(d) {
                for (x, dj) in row.iter_mut().zip(d) {
                    *x += di * dj / ((nf - 1.0) * nf);
                }
            }
        }
    }
    for c in members() {
        let mut pv = c.position_variance;
        if config.mode == PositionMode::Neighbour {
            let (dx, dy) = (
                c.neighbour_position[0] - c.projected_position[0],
                c.neighbour_position[1] - c.projected_position[1],
            );
            pv += 0.5 * (dx * dx + dy * dy);
        }
        cov[0][0] += pv / (nf * nf);
        cov[1][1] += pv / (nf * nf);
        cov[2][2] += c.yaw_variance / (nf * nf);
    }
    Ok(Estimate {
        pose: Pose2::new(mean[0], mean[1], yaw),
        covariance: cov,
        cluster_size: size,
        inliers,
        candidates: n,
    })
}
