//! The estimator chosen per neighbour: a homography where the inliers pin one down, a
//! similarity where they do not, a rigid motion where they are few.
//!
//! A floor camera that tilts a degree or two sees the floor through a homography, and one
//! whose height changes by a few per cent sees it scaled. Neither a rigid motion (3 DoF) nor
//! a similarity (4 DoF) can follow a tilt; a homography (8 DoF) can, but from a handful of
//! inliers, or inliers bunched in a corner, its perspective terms are noise that moves the
//! image centre. [`fit_auto`] therefore fits the similarity robustly first (a 2-point sample,
//! cheap and well conditioned), then grows a homography from its inliers and keeps it only
//! where it is well conditioned; with few inliers it falls back to the rigid fit, whose
//! fewer parameters are steadier.

use crate::estimator::{Estimator, RigidEstimator, SimilarityEstimator};
use crate::homography::HomographyEstimator;
use crate::ransac::{Fit, RansacConfig, ransac, summarise};
use crate::transform::{Correspondence, Homography, Transform2};
use crate::{Parameter, PoseError};
use rand_core::RngCore;

/// The transform a fit is, and the one [`fit_auto`] chose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ModelKind {
    /// Rotation and translation (3 DoF).
    #[default]
    Rigid,
    /// Uniform scale, rotation and translation (4 DoF).
    Similarity,
    /// A homography (8 DoF).
    Homography,
}

impl ModelKind {
    /// `"rigid"`, `"similarity"` or `"homography"`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Rigid => "rigid",
            Self::Similarity => "similarity",
            Self::Homography => "homography",
        }
    }
}

/// When [`fit_auto`] trusts each model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoConfig {
    /// The similarity's scale range (a camera height within a few per cent of the map's).
    pub min_scale: f64,
    /// See [`min_scale`](Self::min_scale).
    pub max_scale: f64,
    /// A homography needs at least this many inliers.
    pub homography_min_inliers: usize,
    /// A homography needs its inliers to span at least this fraction of the larger image
    /// side on both axes (its root-mean-square distance from their centroid): perspective
    /// read from a corner is extrapolated everywhere else.
    pub homography_min_spread: f64,
    /// A homography is refused if its projective denominator varies by more than this
    /// fraction over the inliers: larger perspective than a few degrees of tilt makes is a
    /// wrong fit, not a camera.
    pub max_perspective: f64,
    /// Below this many similarity inliers the rigid fit is used.
    pub rigid_below: usize,
}

impl Default for AutoConfig {
    /// Scale 0.9..1.1, homography from 20 inliers spread over 8 % of the image and with at
    /// most 10 % perspective, rigid below 10 inliers.
    fn default() -> Self {
        Self {
            min_scale: 0.9,
            max_scale: 1.1,
            homography_min_inliers: 20,
            homography_min_spread: 0.08,
            max_perspective: 0.1,
            rigid_below: 10,
        }
    }
}

impl AutoConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`PoseError::BadParameter`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), PoseError> {
        SimilarityEstimator::new(self.min_scale, self.max_scale)?;
        let fractions = [self.homography_min_spread, self.max_perspective];
        if !fractions.iter().all(|f| f.is_finite() && *f >= 0.0) {
            return Err(PoseError::BadParameter(Parameter::AutoLimits));
        }
        Ok(())
    }
}

/// Rounds of growing the homography from the similarity's inliers.
const HOMOGRAPHY_ROUNDS: usize = 3;

/// Fits the model [`AutoConfig`] chooses for these correspondences, robustly: returns the fit
/// (as a homography matrix, whatever it is) and which model it is. `image_side` is the
/// larger side of the query image, pixels, for the spread test.
///
/// The similarity is fitted by RANSAC; a homography is grown from its inliers (refitted on
/// its own inliers while their set grows) where they are many and spread enough. The three
/// models are then least-squares fitted to the same inliers and compared by nested F-tests
/// on their residual sums of squares: the richer model is taken only where its extra
/// parameters explain significantly more than noise (perspective for the homography, scale
/// for the similarity), so an ideal camera keeps the steadier rigid fit.
///
/// # Errors
/// As [`ransac`] for the similarity, plus [`PoseError::BadParameter`] for a bad `auto`.
pub fn fit_auto<R: RngCore>(
    pairs: &[Correspondence],
    auto: &AutoConfig,
    config: &RansacConfig,
    image_side: f64,
    rng: &mut R,
) -> Result<(Fit<Homography>, ModelKind), PoseError> {
    auto.validate()?;
    let similarity = SimilarityEstimator::new(auto.min_scale, auto.max_scale)?;
    let sim = ransac(&similarity, pairs, config, rng)?;
    let t2 = config.threshold_px * config.threshold_px;
    // What RANSAC guarantees of its fit; every refit below keeps it.
    let required = config.min_inliers.max(3);
    let homography = if sim.inliers >= auto.homography_min_inliers {
        grow_homography(pairs, &sim, auto, t2, image_side)
    } else {
        None
    };
    // The common inlier set: the homography's where there is one, else the similarity's.
    let common = |p: &&Correspondence| match &homography {
        Some(h) => h.residual_squared(p) < t2,
        None => sim.model.residual_squared(p) < t2,
    };
    let n = pairs.iter().filter(common).count();
    let rss = |m: &dyn Fn(&Correspondence) -> f64| pairs.iter().filter(common).map(m).sum::<f64>();
    let sim_refit = similarity.fit(pairs.iter().filter(common));
    let rigid = RigidEstimator.fit(pairs.iter().filter(common));
    let rss_s = sim_refit.map(|m| rss(&|p| m.residual_squared(p)));
    let rss_r = rigid.map(|m| rss(&|p| m.residual_squared(p)));
    let rss_h = homography.map(|h| rss(&|p| h.residual_squared(p)));
    // Richest significant model first.
    if let (Some(h), Some(rh), Some(rs)) = (homography, rss_h, rss_s)
        && significant(rs, rh, 4, 2 * n, 8, F_HOMOGRAPHY)
    {
        return Ok((
            summarise(h, pairs, t2, sim.iterations),
            ModelKind::Homography,
        ));
    }
    if let (Some(h), None) = (homography, rss_s) {
        // The similarity refit left its scale range on these inliers: only the homography
        // explains them.
        return Ok((
            summarise(h, pairs, t2, sim.iterations),
            ModelKind::Homography,
        ));
    }
    let scale_matters = match (rss_r, rss_s) {
        (Some(rr), Some(rs)) => significant(rr, rs, 1, 2 * n, 4, F_SCALE),
        _ => true,
    };
    if let Some(r) = rigid
        && (!scale_matters || n < auto.rigid_below)
    {
        let fit = summarise(r, pairs, t2, sim.iterations);
        if fit.inliers + 1 >= n && fit.inliers >= required {
            return Ok((fit.into_homography(), ModelKind::Rigid));
        }
    }
    let fit = match sim_refit.map(|m| summarise(m, pairs, t2, sim.iterations)) {
        Some(refit) if refit.inliers >= required => refit,
        _ => sim,
    };
    Ok((fit.into_homography(), ModelKind::Similarity))
}

/// F at which the homography's four extra parameters count as explaining more than noise
/// (about the 1 % point of F(4, 2n - 8) for the hundred-odd pairs a neighbour gives).
const F_HOMOGRAPHY: f64 = 4.0;

/// The same for the similarity's one extra parameter, the scale (F(1, 2n - 4) at 1 %).
const F_SCALE: f64 = 7.0;

/// Whether the richer model's residual sum `rich` is significantly below the simpler one's
/// `simple`: the F statistic `((simple - rich) / extra) / (rich / (observations - params))`
/// above `limit`. Exact data (a zero `rich`) is significant wherever `simple` is not zero.
fn significant(
    simple: f64,
    rich: f64,
    extra: usize,
    observations: usize,
    params: usize,
    limit: f64,
) -> bool {
    let Some(dof) = observations.checked_sub(params).filter(|d| *d > 0) else {
        return false;
    };
    let gain = (simple - rich).max(0.0) / extra as f64;
    let noise = rich / dof as f64;
    if noise <= f64::MIN_POSITIVE {
        return gain > 1e-18;
    }
    gain / noise > limit
}

/// The homography through the similarity's inliers, refitted on its own inliers until their
/// set stops growing; `None` unless it keeps at least the similarity's support and passes the
/// conditioning tests.
fn grow_homography<M: Transform2>(
    pairs: &[Correspondence],
    sim: &Fit<M>,
    auto: &AutoConfig,
    t2: f64,
    image_side: f64,
) -> Option<Homography> {
    let mut model = Homography::from(&sim.model);
    let mut support = sim.inliers;
    let mut refitted = false;
    for _ in 0..HOMOGRAPHY_ROUNDS {
        let inliers = pairs.iter().filter(|p| model.residual_squared(p) < t2);
        let Some(refit) = HomographyEstimator.fit(inliers) else {
            break;
        };
        let count = pairs
            .iter()
            .filter(|p| refit.residual_squared(p) < t2)
            .count();
        if count < support {
            break;
        }
        let grew = count > support;
        (model, support, refitted) = (refit, count, true);
        if !grew {
            break;
        }
    }
    if !refitted {
        return None;
    }
    let fit = summarise(model, pairs, t2, sim.iterations);
    let well_conditioned = spread_ok(
        pairs,
        &model,
        t2,
        fit.centroid_px,
        auto.homography_min_spread * image_side,
    ) && perspective_ok(pairs, &model, t2, auto.max_perspective)
        && model
            .scale_at(fit.centroid_px)
            .is_some_and(|s| s >= auto.min_scale && s <= auto.max_scale);
    well_conditioned.then_some(model)
}

/// Whether the inliers' root-mean-square distance from `centroid` along each axis is at least
/// `min_px`.
fn spread_ok(
    pairs: &[Correspondence],
    model: &Homography,
    t2: f64,
    centroid: [f64; 2],
    min_px: f64,
) -> bool {
    let (mut n, mut sx, mut sy) = (0usize, 0.0f64, 0.0f64);
    for p in pairs.iter().filter(|p| model.residual_squared(p) < t2) {
        n += 1;
        sx += (p.src[0] - centroid[0]) * (p.src[0] - centroid[0]);
        sy += (p.src[1] - centroid[1]) * (p.src[1] - centroid[1]);
    }
    let n = n.max(1) as f64;
    let limit = min_px * min_px;
    sx / n >= limit && sy / n >= limit
}

/// Whether the homography's denominator `h20 u + h21 v + h22` stays within `1 +- max` of its
/// mean over the inliers.
fn perspective_ok(pairs: &[Correspondence], model: &Homography, t2: f64, max: f64) -> bool {
    let h = &model.h;
    let w = |p: &Correspondence| h[2][0] * p.src[0] + h[2][1] * p.src[1] + h[2][2];
    let inliers = || pairs.iter().filter(|p| model.residual_squared(p) < t2);
    let (mut n, mut sum) = (0usize, 0.0f64);
    for p in inliers() {
        n += 1;
        sum += w(p);
    }
    if n == 0 {
        return false;
    }
    let mean = sum / n as f64;
    mean > 0.0 && inliers().all(|p| libm::fabs(w(p) / mean - 1.0) <= max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transform::{Rigid, Similarity};
    use floor_graph::random::unit_f64_closed_u32;
    use rand_core::SeedableRng;
    use rand_pcg::Pcg64;

    fn grid(step: usize) -> std::vec::Vec<[f64; 2]> {
        let mut out = std::vec::Vec::new();
        for v in (0..304).step_by(step) {
            for u in (0..404).step_by(step) {
                out.push([u as f64, v as f64]);
            }
        }
        out
    }

    /// [`fit_auto`] with the default settings on a 404 px wide image.
    fn fit_default(pairs: &[Correspondence], seed: u64) -> (Fit<Homography>, ModelKind) {
        let mut rng = Pcg64::seed_from_u64(seed);
        fit_auto(
            pairs,
            &AutoConfig::default(),
            &RansacConfig::default(),
            404.0,
            &mut rng,
        )
        .unwrap()
    }

    /// A level camera 2 % higher, turned by 0.3 rad: the query sees the floor 2 % smaller.
    fn scaled() -> Similarity {
        Similarity {
            scale: 1.02,
            angle: 0.3,
            t: [30.0, -12.0],
        }
    }

    #[test]
    fn a_tilted_view_gets_a_homography_whose_local_rotation_is_right() {
        // A homography with perspective (a degree of tilt), as a query to map fit sees it.
        let sim = Homography::from(&scaled());
        let tilt = Homography {
            h: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5e-5, -3e-5, 1.0]],
        };
        let mut h = [[0.0; 3]; 3];
        for (r, row) in h.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|k| sim.h[r][k] * tilt.h[k][c]).sum();
            }
        }
        let truth = Homography { h };
        let pairs: std::vec::Vec<_> = grid(20)
            .into_iter()
            .map(|s| Correspondence::new(s, truth.apply(s).unwrap()))
            .collect();
        let (fit, kind) = fit_default(&pairs, 3);
        assert_eq!(kind, ModelKind::Homography);
        let c = [201.5, 151.5];
        let (got, want) = (fit.model.apply(c).unwrap(), truth.apply(c).unwrap());
        assert!(
            (got[0] - want[0]).hypot(got[1] - want[1]) < 1e-6,
            "{got:?} {want:?}"
        );
        let rot = fit.model.rotation_at(c).unwrap();
        assert!((rot - truth.rotation_at(c).unwrap()).abs() < 1e-9);
    }

    #[test]
    fn a_scaled_view_without_perspective_is_a_similarity_or_its_exact_homography() {
        let truth = scaled();
        let pairs: std::vec::Vec<_> = grid(25)
            .into_iter()
            .map(|s| Correspondence::new(s, truth.apply(s).unwrap()))
            .collect();
        let (fit, _) = fit_default(&pairs, 4);
        let c = [201.5, 151.5];
        let (got, want) = (fit.model.apply(c).unwrap(), truth.apply(c).unwrap());
        assert!((got[0] - want[0]).hypot(got[1] - want[1]) < 1e-6);
        assert!((fit.model.scale_at(c).unwrap() - 1.02).abs() < 1e-9);
    }

    #[test]
    fn few_or_bunched_inliers_do_not_get_a_homography() {
        let truth = scaled();
        // Nine pairs: rigid (below rigid_below).
        let few: std::vec::Vec<_> = grid(120)
            .into_iter()
            .take(9)
            .map(|s| Correspondence::new(s, truth.apply(s).unwrap()))
            .collect();
        let mut rng = Pcg64::seed_from_u64(5);
        let config = RansacConfig::default();
        let (_, kind) = fit_auto(&few, &AutoConfig::default(), &config, 404.0, &mut rng).unwrap();
        assert_ne!(kind, ModelKind::Homography);
        // Many pairs, all in one 40 px corner, with a little noise: never a homography.
        let mut noise = Pcg64::seed_from_u64(6);
        let corner: std::vec::Vec<_> = (0..60)
            .map(|i| {
                let s = [(i % 8) as f64 * 5.0, (i / 8) as f64 * 5.0];
                let d = truth.apply(s).unwrap();
                let e = (unit_f64_closed_u32(&mut noise) - 0.5) * 0.5;
                Correspondence::new(s, [d[0] + e, d[1] - e])
            })
            .collect();
        let (_, kind) =
            fit_auto(&corner, &AutoConfig::default(), &config, 404.0, &mut rng).unwrap();
        assert_ne!(kind, ModelKind::Homography);
    }

    /// Pairs on a grid through `truth`, with Gaussian-like noise of about `sigma` px.
    fn noisy<T: Transform2>(truth: &T, sigma: f64, seed: u64) -> std::vec::Vec<Correspondence> {
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut e = || {
            // The sum of four uniforms: close enough to normal, unit variance times sigma.
            let u: f64 = (0..4).map(|_| unit_f64_closed_u32(&mut rng) - 0.5).sum();
            u * sigma * 3f64.sqrt()
        };
        grid(18)
            .into_iter()
            .map(|s| {
                let d = truth.apply(s).unwrap();
                Correspondence::new(s, [d[0] + e(), d[1] + e()])
            })
            .collect()
    }

    #[test]
    fn each_view_gets_the_simplest_model_that_explains_it() {
        let config = RansacConfig::default();
        let auto = AutoConfig::default();
        let rigid = Rigid {
            angle: 0.3,
            t: [30.0, -12.0],
        };
        let mut tilted = Homography::from(&scaled());
        tilted.h[2] = [6e-5, -4e-5, 1.0];
        for seed in 0..5 {
            let mut rng = Pcg64::seed_from_u64(seed);
            let pick = |pairs: &[Correspondence], rng: &mut Pcg64| {
                fit_auto(pairs, &auto, &config, 404.0, rng).unwrap().1
            };
            assert_eq!(pick(&noisy(&rigid, 0.3, seed), &mut rng), ModelKind::Rigid);
            assert_eq!(
                pick(&noisy(&scaled(), 0.3, seed), &mut rng),
                ModelKind::Similarity
            );
            assert_eq!(
                pick(&noisy(&tilted, 0.3, seed), &mut rng),
                ModelKind::Homography
            );
        }
    }

    #[test]
    fn bad_limits_are_refused() {
        let pairs = [Correspondence::new([0.0, 0.0], [1.0, 1.0]); 10];
        let mut rng = Pcg64::seed_from_u64(1);
        let bad = AutoConfig {
            max_perspective: f64::NAN,
            ..AutoConfig::default()
        };
        let e = fit_auto(&pairs, &bad, &RansacConfig::default(), 404.0, &mut rng).unwrap_err();
        assert_eq!(e, PoseError::BadParameter(Parameter::AutoLimits));
        let bad = AutoConfig {
            min_scale: 2.0,
            ..AutoConfig::default()
        };
        assert!(fit_auto(&pairs, &bad, &RansacConfig::default(), 404.0, &mut rng).is_err());
    }
}
