//! From one neighbour's fitted transform to a pose candidate, and the per-neighbour pipeline
//! (match, correspondences, RANSAC).

use floor_graph::{Descriptor, Keypoint};
use heapless::Vec;
use rand_core::RngCore;

use crate::auto::{AutoConfig, ModelKind, fit_auto};
use crate::estimator::{Estimator, MIN_SPREAD_PX2};
use crate::matching::{Guide, Match, MatchConfig, match_descriptors_into, match_guided_into};
use crate::pose::{Camera, Pose2, wrap_angle};
use crate::ransac::{Fit, RansacConfig, ransac};
use crate::transform::{Correspondence, Homography, Transform2};
use crate::{Parameter, PoseError};

/// What one neighbour says about the query pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Query yaw: the neighbour's yaw composed with the fitted rotation, radians.
    pub yaw: f64,
    /// The neighbour's own position (the paper's position candidate), metres.
    pub neighbour_position: [f64; 2],
    /// The query image centre projected through the fit into the neighbour image and on
    /// into the world (sub-pixel), metres.
    pub projected_position: [f64; 2],
    /// Inliers of the fit.
    pub inliers: usize,
    /// Variance of `projected_position` per axis from the inlier residuals, square metres.
    pub position_variance: f64,
    /// Variance of `yaw` from the inlier residuals, square radians.
    pub yaw_variance: f64,
    /// The transform fitted ([`candidate`] sets [`ModelKind::Rigid`]; the caller that knows
    /// better overwrites it).
    pub model: ModelKind,
}

/// Turns a fit of query pixels to neighbour pixels into a pose candidate.
///
/// The position is where the fit carries the query's image centre; the yaw comes from the
/// fit's local rotation at that centre ([`Transform2::rotation_at`]), so that the
/// perspective of a tilted camera, which turns the fit's linear part differently across the
/// image, does not leak into it. With `theta` that rotation in the pixel frame (v down), the
/// query's `+u` axis points along `neighbour.yaw - theta` in the world: the v-axis flip
/// turns a clockwise pixel rotation into a counter-clockwise world one.
///
/// The variances are first-order: per-axis pixel noise `sigma^2 = rms^2 / 2`, rotation
/// variance `sigma^2 / (k spread)`, and the centre's variance `sigma^2 / k` plus the
/// rotation's lever arm from the inlier centroid to the image centre.
///
/// # Errors
///
/// [`PoseError::BadParameter`] for a non-finite neighbour pose; [`PoseError::Degenerate`]
/// if the transform does not map the query centre to a finite point.
pub fn candidate<M: Transform2>(
    fit: &Fit<M>,
    query_camera: &Camera,
    neighbour: &Pose2,
    neighbour_camera: &Camera,
) -> Result<Candidate, PoseError> {
    if !neighbour.is_finite() {
        return Err(PoseError::BadParameter(Parameter::Pose));
    }
    let centre = query_camera.centre();
    let in_neighbour = fit.model.apply(centre).ok_or(PoseError::Degenerate)?;
    let projected_position = neighbour_camera
        .pixel_to_world(neighbour, in_neighbour)
        .ok_or(PoseError::Degenerate)?;
    let theta = fit.model.rotation_at(centre).ok_or(PoseError::Degenerate)?;
    let yaw = wrap_angle(neighbour.yaw - theta);
    if !(yaw.is_finite() && projected_position.iter().all(|c| c.is_finite())) {
        return Err(PoseError::Degenerate);
    }
    let k = fit.inliers.max(1) as f64;
    let sigma2 = 0.5 * fit.rms_px * fit.rms_px;
    let yaw_variance = sigma2 / (k * fit.spread_px2.max(MIN_SPREAD_PX2));
    let lever = [
        centre[0] - fit.centroid_px[0],
        centre[1] - fit.centroid_px[1],
    ];
    let lever2 = lever[0] * lever[0] + lever[1] * lever[1];
    let s = neighbour_camera.metres_per_pixel;
    let position_variance = (sigma2 / k + yaw_variance * lever2) * s * s;
    Ok(Candidate {
        yaw,
        neighbour_position: [neighbour.x, neighbour.y],
        projected_position,
        inliers: fit.inliers,
        position_variance,
        yaw_variance,
        model: ModelKind::Rigid,
    })
}

/// The pixel pairs of `matches`: query keypoints as `src`, neighbour keypoints as `dst`.
///
/// # Errors
///
/// [`PoseError::CapacityExceeded`] for more than `N` matches; [`PoseError::IndexOutOfRange`]
/// for a match whose index is past its slice; [`PoseError::NonFinite`] for a match between
/// keypoints with non-finite coordinates (index of the match).
pub fn correspondences<const N: usize>(
    query: &[Keypoint],
    neighbour: &[Keypoint],
    matches: &[Match],
) -> Result<Vec<Correspondence, N>, PoseError> {
    let mut out = Vec::new();
    correspondences_into(query, neighbour, matches, &mut out)?;
    Ok(out)
}

/// [`correspondences`] into the caller's `out` (cleared first), without returning `32 N`
/// bytes by value.
///
/// # Errors
/// As [`correspondences`]; `out` is then empty.
pub fn correspondences_into<const N: usize>(
    query: &[Keypoint],
    neighbour: &[Keypoint],
    matches: &[Match],
    out: &mut Vec<Correspondence, N>,
) -> Result<(), PoseError> {
    out.clear();
    if matches.len() > N {
        return Err(PoseError::CapacityExceeded {
            found: matches.len(),
            capacity: N,
        });
    }
    for (index, m) in matches.iter().enumerate() {
        let (Some(q), Some(t)) = (query.get(m.query as usize), neighbour.get(m.train as usize))
        else {
            out.clear();
            return Err(PoseError::IndexOutOfRange { index });
        };
        let c = Correspondence::new(
            [f64::from(q.x), f64::from(q.y)],
            [f64::from(t.x), f64::from(t.y)],
        );
        if !c.is_finite() {
            out.clear();
            return Err(PoseError::NonFinite { index });
        }
        // matches.len() <= N was checked.
        let _ = out.push(c);
    }
    Ok(())
}

/// One side of a match: an image's keypoints and their descriptors, index for index,
/// borrowed (floor-features' `Features` owns such a pair).
#[derive(Clone, Copy, Debug)]
pub struct FeaturesRef<'a> {
    /// Keypoints, pixels.
    pub keypoints: &'a [Keypoint],
    /// Descriptors, one per keypoint.
    pub descriptors: &'a [Descriptor],
}

impl<'a> FeaturesRef<'a> {
    /// Pairs keypoints with their descriptors.
    ///
    /// # Errors
    ///
    /// [`PoseError::LengthMismatch`] if the slices differ in length.
    pub fn new(
        keypoints: &'a [Keypoint],
        descriptors: &'a [Descriptor],
    ) -> Result<Self, PoseError> {
        if keypoints.len() != descriptors.len() {
            return Err(PoseError::LengthMismatch {
                left: keypoints.len(),
                right: descriptors.len(),
            });
        }
        Ok(Self {
            keypoints,
            descriptors,
        })
    }
}

/// Matches the query against one neighbour and fits `estimator`'s model robustly: the
/// per-neighbour half of stage 3. `N` bounds the keypoints on each side. With a `guide` (a
/// tracker's prediction) the matching is [`match_guided_into`]'s, else exhaustive.
///
/// # Errors
///
/// Everything [`match_descriptors`](crate::match_descriptors) (or [`match_guided_into`]), [`correspondences`] and
/// [`ransac`] return, plus
/// [`PoseError::LengthMismatch`] if a [`FeaturesRef`] was built by hand with unequal slices.
///
/// Its matches and correspondences (`44 N` bytes) live in its own frame; out of line, so that
/// a caller that fits several estimators holds one such frame at a time, not one per estimator.
#[inline(never)]
pub fn fit_neighbour<E: Estimator, R: RngCore, const N: usize>(
    estimator: &E,
    query: &FeaturesRef<'_>,
    neighbour: &FeaturesRef<'_>,
    matching: &MatchConfig,
    guide: Option<&Guide>,
    config: &RansacConfig,
    rng: &mut R,
) -> Result<Fit<E::Model>, PoseError> {
    let mut pairs = Vec::<Correspondence, N>::new();
    neighbour_pairs(query, neighbour, matching, guide, &mut pairs)?;
    ransac(estimator, &pairs, config, rng)
}

/// [`fit_neighbour`] with the model chosen per neighbour ([`fit_auto`]): the fit as a
/// homography matrix and which model it is. `image_side` is the query image's larger side,
/// pixels.
///
/// # Errors
/// As [`fit_neighbour`], and [`fit_auto`]'s.
#[inline(never)]
#[allow(clippy::too_many_arguments)] // the stage's inputs, each its own value
pub fn fit_neighbour_auto<R: RngCore, const N: usize>(
    query: &FeaturesRef<'_>,
    neighbour: &FeaturesRef<'_>,
    matching: &MatchConfig,
    guide: Option<&Guide>,
    auto: &AutoConfig,
    config: &RansacConfig,
    image_side: f64,
    rng: &mut R,
) -> Result<(Fit<Homography>, ModelKind), PoseError> {
    let mut pairs = Vec::<Correspondence, N>::new();
    neighbour_pairs(query, neighbour, matching, guide, &mut pairs)?;
    fit_auto(&pairs, auto, config, image_side, rng)
}

/// The matched pixel pairs of `query` and `neighbour` into `pairs` (guided, when a guide is
/// given); the matches live in this frame only.
fn neighbour_pairs<const N: usize>(
    query: &FeaturesRef<'_>,
    neighbour: &FeaturesRef<'_>,
    matching: &MatchConfig,
    guide: Option<&Guide>,
    pairs: &mut Vec<Correspondence, N>,
) -> Result<(), PoseError> {
    for f in [query, neighbour] {
        FeaturesRef::new(f.keypoints, f.descriptors)?;
    }
    let mut matches = Vec::<Match, N>::new();
    match guide {
        Some(guide) => match_guided_into(
            query.keypoints,
            query.descriptors,
            neighbour.keypoints,
            neighbour.descriptors,
            guide,
            matching,
            &mut matches,
        )?,
        None => match_descriptors_into(
            query.descriptors,
            neighbour.descriptors,
            matching,
            &mut matches,
        )?,
    }
    correspondences_into(query.keypoints, neighbour.keypoints, &matches, pairs)
}
