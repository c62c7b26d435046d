//! Registration of one frame pair: descriptor matching and a robust rigid fit.

use floor_graph::Pose2;
use floor_pose::{
    Correspondence, Estimator, HomographyEstimator, MatchConfig, RansacConfig, RigidEstimator,
    Transform2, match_descriptors, ransac,
};
use rand_core::SeedableRng;
use serde::Serialize;

use crate::features::{FrameFeatures, MAX_KEYPOINTS};

/// How a pair of frames came to be tried.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkKind {
    /// Close in the sequence (the next few frames).
    Sequential,
    /// Far apart in the sequence, but the footprints overlap (a neighbouring lane, a revisit).
    LoopClosure,
    /// Between parts that nothing else tied together, found by appearance (feature voting).
    Retrieval,
}

/// A verified pair: the relative pose and the inlier correspondences it rests on.
#[derive(Clone, Debug)]
pub struct Link {
    /// The earlier frame.
    pub from: usize,
    /// The later frame.
    pub to: usize,
    /// How the pair was found.
    pub kind: LinkKind,
    /// The pose of `from`'s camera in `to`'s camera frame, metres and radians:
    /// `T_to^-1 T_from`.
    pub relative: Pose2,
    /// Inlier correspondences: a point in `from`'s camera frame and the same floor point in
    /// `to`'s, pixels (`+y` up, origin at the image centre).
    pub points: Vec<[[f64; 2]; 2]>,
    /// RMS transfer error of the inliers in the fit, pixels.
    pub fit_rms_px: f64,
}

/// Why a pair did not register.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// Fewer descriptor matches than the inlier minimum.
    TooFewMatches,
    /// No rigid motion with enough inliers.
    NoConsensus,
    /// Verified, but far from where the rest of the survey puts it.
    Inconsistent,
    /// After the joint adjustment its residuals were far above the others'.
    Outlier,
}

/// Settings of pair registration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegisterConfig {
    /// Lowe's ratio for the matches.
    pub ratio: f32,
    /// RANSAC inlier threshold, pixels.
    pub threshold_px: f64,
    /// Fewest inliers for a verified pair.
    pub min_inliers: usize,
    /// After the rigid consensus, select the inliers under the least-squares homography of
    /// the inliers instead (repeated while they grow): a tilted or raised camera bends the
    /// rigid motion by up to a few pixels at the edges of the overlap, which the rigid
    /// threshold would cut off.
    pub homography_inliers: bool,
}

impl Default for RegisterConfig {
    /// Ratio 0.8 with the mutual check, 1.5 px, 20 inliers, homography inliers.
    fn default() -> Self {
        Self {
            ratio: 0.8,
            threshold_px: 1.5,
            min_inliers: 20,
            homography_inliers: true,
        }
    }
}

/// Registers frame `from` against frame `to`; `seed` seeds the RANSAC sampler.
///
/// # Errors
/// The [`Rejection`] when the pair does not register.
pub fn register(
    (from, a): (usize, &FrameFeatures),
    (to, b): (usize, &FrameFeatures),
    kind: LinkKind,
    scale: f64,
    config: &RegisterConfig,
    seed: u64,
) -> Result<Link, Rejection> {
    let matches = match_descriptors::<MAX_KEYPOINTS>(
        &a.descriptors,
        &b.descriptors,
        &MatchConfig {
            ratio: config.ratio,
            ..MatchConfig::default()
        },
    )
    .map_err(|_| Rejection::TooFewMatches)?;
    if matches.len() < config.min_inliers {
        return Err(Rejection::TooFewMatches);
    }
    let pairs: Vec<Correspondence> = matches
        .iter()
        .map(|m| Correspondence::new(a.points[m.query as usize], b.points[m.train as usize]))
        .collect();
    let ransac_config = RansacConfig {
        threshold_px: config.threshold_px,
        min_inliers: config.min_inliers,
        max_iterations: 4000,
        ..RansacConfig::default()
    };
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let fit = ransac(&RigidEstimator, &pairs, &ransac_config, &mut rng)
        .map_err(|_| Rejection::NoConsensus)?;
    let t2 = config.threshold_px * config.threshold_px;
    let mut inliers: Vec<&Correspondence> = pairs
        .iter()
        .filter(|p| fit.model.residual_squared(p) < t2)
        .collect();
    let mut fit_rms_px = fit.rms_px;
    if config.homography_inliers {
        for _ in 0..4 {
            let Some(h) = HomographyEstimator.fit(inliers.iter().copied()) else {
                break;
            };
            let next: Vec<&Correspondence> = pairs
                .iter()
                .filter(|p| h.residual_squared(p) < t2)
                .collect();
            if next.len() < inliers.len() {
                break;
            }
            let grew = next.len() > inliers.len();
            fit_rms_px = (next.iter().map(|p| h.residual_squared(p)).sum::<f64>()
                / next.len().max(1) as f64)
                .sqrt();
            inliers = next;
            if !grew {
                break;
            }
        }
    }
    let points: Vec<[[f64; 2]; 2]> = inliers.iter().map(|p| [p.src, p.dst]).collect();
    if points.len() < config.min_inliers {
        return Err(Rejection::NoConsensus);
    }
    let relative = Pose2::new(
        scale * fit.model.t[0],
        scale * fit.model.t[1],
        fit.model.angle,
    );
    Ok(Link {
        from,
        to,
        kind,
        relative,
        points,
        fit_rms_px,
    })
}
