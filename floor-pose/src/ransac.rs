//! RANSAC with adaptive iteration count, MSAC tie-breaking and local optimisation.

use rand_core::RngCore;

use crate::estimator::Estimator;
use crate::transform::{Correspondence, Transform2, check_finite};
use crate::{Parameter, PoseError};

/// The largest minimal sample any estimator may ask for.
pub const MAX_SAMPLE_SIZE: usize = 4;

/// RANSAC settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacConfig {
    /// A pair is an inlier if its transfer error is below this, pixels.
    pub threshold_px: f64,
    /// Stop once a better model would have been found with this probability, in `(0, 1)`.
    pub confidence: f64,
    /// Upper bound on the number of samples drawn (degenerate ones count too).
    pub max_iterations: u32,
    /// A model with fewer inliers than this is `failed`, counting inliers at the same query
    /// position (closer than `threshold_px`) once. Values below the estimator's sample size
    /// plus one are raised to it: a minimal sample fits itself.
    pub min_inliers: usize,
    /// Rounds of local optimisation (refit on inliers, re-score) after each new best model.
    pub lo_rounds: u32,
}

impl Default for RansacConfig {
    /// 3 px threshold (OpenCV's default), 0.999 confidence, 2000 iterations, 8 inliers, 4
    /// rounds of local optimisation.
    fn default() -> Self {
        Self {
            threshold_px: 3.0,
            confidence: 0.999,
            max_iterations: 2000,
            min_inliers: 8,
            lo_rounds: 4,
        }
    }
}

impl RansacConfig {
    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`PoseError::BadParameter`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), PoseError> {
        if !(self.threshold_px.is_finite() && self.threshold_px > 0.0) {
            return Err(PoseError::BadParameter(Parameter::Threshold));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(PoseError::BadParameter(Parameter::Confidence));
        }
        if self.max_iterations == 0 {
            return Err(PoseError::BadParameter(Parameter::MaxIterations));
        }
        Ok(())
    }
}

/// A model that passed RANSAC, with what fusion needs to weigh it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit<M> {
    /// The model, refitted on its inliers.
    pub model: M,
    /// Number of inliers.
    pub inliers: usize,
    /// Number of correspondences given.
    pub total: usize,
    /// Root mean square transfer error of the inliers, pixels.
    pub rms_px: f64,
    /// Centroid of the inliers' query points, pixels.
    pub centroid_px: [f64; 2],
    /// Mean squared distance of the inliers' query points from their centroid, pixels
    /// squared (how well the inliers pin down rotation).
    pub spread_px2: f64,
    /// Samples drawn.
    pub iterations: u32,
}

impl<M: Transform2> Fit<M> {
    /// The same fit with its model as a homography matrix (every model is one).
    pub fn into_homography(self) -> Fit<crate::transform::Homography> {
        Fit {
            model: crate::transform::Homography::from(&self.model),
            inliers: self.inliers,
            total: self.total,
            rms_px: self.rms_px,
            centroid_px: self.centroid_px,
            spread_px2: self.spread_px2,
            iterations: self.iterations,
        }
    }
}

/// Score of a model: inlier count first, then the MSAC cost (sum of truncated squared
/// errors, lower is better).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Score {
    inliers: usize,
    cost: f64,
}

impl Score {
    fn better_than(&self, other: &Score) -> bool {
        self.inliers > other.inliers || (self.inliers == other.inliers && self.cost < other.cost)
    }
}

/// A model's transfer error evaluated through its 3x3 matrix, computed once: no
/// trigonometry per point, and a division only for projective models. Agrees with
/// [`Transform2::residual_squared`] up to rounding.
#[derive(Clone, Copy, Debug)]
struct Residuals {
    m: [[f64; 3]; 3],
    projective: bool,
}

impl Residuals {
    fn new<M: Transform2>(model: &M) -> Self {
        let m = model.matrix();
        let projective = m[2] != [0.0, 0.0, 1.0];
        Self { m, projective }
    }

    #[inline]
    fn residual_squared(&self, p: &Correspondence) -> f64 {
        let m = &self.m;
        let [x, y] = p.src;
        let (mut u, mut v) = (
            m[0][0] * x + m[0][1] * y + m[0][2],
            m[1][0] * x + m[1][1] * y + m[1][2],
        );
        if self.projective {
            let w = m[2][0] * x + m[2][1] * y + m[2][2];
            let in_front = w > f64::EPSILON;
            if !in_front {
                return f64::INFINITY;
            }
            (u, v) = (u / w, v / w);
        }
        let (dx, dy) = (u - p.dst[0], v - p.dst[1]);
        let r = dx * dx + dy * dy;
        // NaN (from huge inputs) counts as an outlier.
        if r.is_nan() { f64::INFINITY } else { r }
    }
}

/// Inliers and truncated cost of `model` over `pairs`, compiled for the best instruction set
/// the CPU has ([`floor_graph::cpu::dispatch`]; no fused multiply-adds, so the same result
/// on every CPU).
fn score<M: Transform2>(model: &M, pairs: &[Correspondence], t2: f64) -> Score {
    floor_graph::cpu::dispatch(ScoreKernel { model, pairs, t2 })
}

/// [`score`] as a [`floor_graph::cpu::Kernel`].
struct ScoreKernel<'a, M> {
    model: &'a M,
    pairs: &'a [Correspondence],
    t2: f64,
}

impl<M: Transform2> floor_graph::cpu::Kernel for ScoreKernel<'_, M> {
    type Output = Score;

    #[inline(always)]
    fn run<I: floor_graph::cpu::Isa>(self, _isa: I) -> Score {
        score_body(self.model, self.pairs, self.t2)
    }
}

#[inline(always)]
fn score_body<M: Transform2>(model: &M, pairs: &[Correspondence], t2: f64) -> Score {
    let model = Residuals::new(model);
    let (mut inliers, mut cost) = (0usize, 0.0f64);
    for p in pairs {
        let r = model.residual_squared(p);
        if r < t2 {
            inliers += 1;
            cost += r;
        } else {
            cost += t2;
        }
    }
    Score { inliers, cost }
}

/// A uniform integer in `[0, n)` for `n >= 1` (Lemire's multiply-and-reject).
fn below<R: RngCore>(rng: &mut R, n: u32) -> u32 {
    let threshold = n.wrapping_neg() % n;
    loop {
        let m = u64::from(rng.next_u32()) * u64::from(n);
        if (m as u32) >= threshold {
            return (m >> 32) as u32;
        }
    }
}

/// Samples needed to draw one all-inlier sample with probability `confidence`, given the
/// inlier ratio `w` and sample size `m`.
fn needed_iterations(confidence: f64, w: f64, m: usize) -> f64 {
    let p = libm::pow(w, m as f64);
    if p >= 1.0 {
        return 0.0;
    }
    if p <= 0.0 {
        return f64::INFINITY;
    }
    libm::ceil(libm::log1p(-confidence) / libm::log1p(-p))
}

/// Robustly fits `estimator`'s model to `pairs`.
///
/// Draws minimal samples with `rng` until the adaptive bound for `config.confidence` (or
/// `config.max_iterations`) is reached; each new best model is refined by up to
/// `config.lo_rounds` least-squares refits on its inliers, kept while they score better.
/// The result is deterministic for a given RNG state.
///
/// # Errors
///
/// Invalid input: [`PoseError::BadParameter`], [`PoseError::NonFinite`] (index of the first
/// non-finite pair), [`PoseError::CapacityExceeded`] (more than `u32::MAX` pairs).
/// Failed: [`PoseError::TooFewCorrespondences`] (fewer pairs than the minimum inlier count),
/// [`PoseError::Degenerate`] (no sample gave a model), [`PoseError::NoConsensus`].
pub fn ransac<E: Estimator, R: RngCore>(
    estimator: &E,
    pairs: &[Correspondence],
    config: &RansacConfig,
    rng: &mut R,
) -> Result<Fit<E::Model>, PoseError> {
    const { assert!(E::SAMPLE_SIZE >= 1 && E::SAMPLE_SIZE <= MAX_SAMPLE_SIZE) };
    config.validate()?;
    check_finite(pairs)?;
    let n = u32::try_from(pairs.len()).map_err(|_| PoseError::CapacityExceeded {
        found: pairs.len(),
        capacity: u32::MAX as usize,
    })?;
    let m = E::SAMPLE_SIZE;
    let required = config.min_inliers.max(m + 1);
    if pairs.len() < required {
        return Err(PoseError::TooFewCorrespondences {
            found: pairs.len(),
            required,
        });
    }
    let t2 = config.threshold_px * config.threshold_px;
    let mut best: Option<(E::Model, Score)> = None;
    let mut limit = f64::from(config.max_iterations);
    let mut iterations = 0u32;
    let mut sample = [Correspondence::default(); MAX_SAMPLE_SIZE];
    while f64::from(iterations) < limit && iterations < config.max_iterations {
        iterations += 1;
        let mut idx = [0u32; MAX_SAMPLE_SIZE];
        for k in 0..m {
            // Distinct indices: redraw on a repeat (n > m, so this ends).
            loop {
                let i = below(rng, n);
                if !idx[..k].contains(&i) {
                    idx[k] = i;
                    break;
                }
            }
            sample[k] = pairs[idx[k] as usize];
        }
        let Some(model) = estimator.fit_sample(&sample[..m]) else {
            continue;
        };
        let s = score(&model, pairs, t2);
        if best.as_ref().is_some_and(|(_, b)| !s.better_than(b)) {
            continue;
        }
        let (model, s) = local_optimise(estimator, pairs, config, t2, model, s);
        best = Some((model, s));
        let w = s.inliers as f64 / pairs.len() as f64;
        limit = limit.min(needed_iterations(config.confidence, w, m));
    }
    let Some((model, s)) = best else {
        return Err(PoseError::Degenerate);
    };
    if s.inliers < required {
        return Err(PoseError::NoConsensus {
            inliers: s.inliers,
            required,
        });
    }
    // Repeated keypoints (SIFT emits one per dominant orientation) support a model no more
    // than one of them does: count inliers at distinct query positions.
    let distinct = distinct_inliers(&model, pairs, t2, required, config.threshold_px);
    if distinct < required.min(MAX_DISTINCT_CHECK) {
        return Err(PoseError::NoConsensus {
            inliers: distinct,
            required,
        });
    }
    Ok(summarise(model, pairs, t2, iterations))
}

/// How many distinct inlier positions [`ransac`] looks for at most (its buffer size); a
/// minimum inlier count above this is checked for distinctness up to this many.
pub const MAX_DISTINCT_CHECK: usize = 64;

/// Inliers whose query points lie more than `separation` pixels from every other counted
/// one, counting up to `min(target, MAX_DISTINCT_CHECK)`.
fn distinct_inliers<M: Transform2>(
    model: &M,
    pairs: &[Correspondence],
    t2: f64,
    target: usize,
    separation: f64,
) -> usize {
    let target = target.min(MAX_DISTINCT_CHECK);
    let model = Residuals::new(model);
    let s2 = separation * separation;
    let mut kept = [[0.0f64; 2]; MAX_DISTINCT_CHECK];
    let mut n = 0usize;
    for p in pairs {
        if n >= target {
            break;
        }
        if model.residual_squared(p) >= t2 {
            continue;
        }
        let far = kept[..n].iter().all(|k| {
            let (dx, dy) = (k[0] - p.src[0], k[1] - p.src[1]);
            dx * dx + dy * dy > s2
        });
        if far {
            kept[n] = p.src;
            n += 1;
        }
    }
    n
}

fn local_optimise<E: Estimator>(
    estimator: &E,
    pairs: &[Correspondence],
    config: &RansacConfig,
    t2: f64,
    mut model: E::Model,
    mut s: Score,
) -> (E::Model, Score) {
    for _ in 0..config.lo_rounds {
        if s.inliers <= E::SAMPLE_SIZE {
            break;
        }
        let current = Residuals::new(&model);
        let inliers = pairs.iter().filter(|p| current.residual_squared(p) < t2);
        let Some(refit) = estimator.fit(inliers) else {
            break;
        };
        let rs = score(&refit, pairs, t2);
        if !rs.better_than(&s) {
            break;
        }
        (model, s) = (refit, rs);
    }
    (model, s)
}

pub(crate) fn summarise<M: Transform2>(
    model: M,
    pairs: &[Correspondence],
    t2: f64,
    iterations: u32,
) -> Fit<M> {
    let res = Residuals::new(&model);
    let (mut k, mut sum_r, mut c) = (0usize, 0.0f64, [0.0f64; 2]);
    for p in pairs {
        let r = res.residual_squared(p);
        if r < t2 {
            k += 1;
            sum_r += r;
            c[0] += p.src[0];
            c[1] += p.src[1];
        }
    }
    let kf = k.max(1) as f64;
    let c = [c[0] / kf, c[1] / kf];
    let spread = pairs
        .iter()
        .filter(|p| res.residual_squared(p) < t2)
        .map(|p| {
            let d = [p.src[0] - c[0], p.src[1] - c[1]];
            d[0] * d[0] + d[1] * d[1]
        })
        .sum::<f64>()
        / kf;
    Fit {
        model,
        inliers: k,
        total: pairs.len(),
        rms_px: libm::sqrt(sum_r / kf),
        centroid_px: c,
        spread_px2: spread,
        iterations,
    }
}

/// Marks each pair whose transfer error under `model` is below `threshold_px` (evaluated as
/// [`ransac`] evaluates it), returning the count. Only the first `min(pairs.len(), mask.len())` entries are written.
pub fn inlier_mask<M: Transform2>(
    model: &M,
    pairs: &[Correspondence],
    threshold_px: f64,
    mask: &mut [bool],
) -> usize {
    let t2 = threshold_px * threshold_px;
    let model = Residuals::new(model);
    let mut count = 0;
    for (p, m) in pairs.iter().zip(mask.iter_mut()) {
        *m = model.residual_squared(p) < t2;
        count += usize::from(*m);
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_below_is_in_range_and_covers() {
        use rand_core::SeedableRng;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let mut seen = [0u32; 7];
        for _ in 0..7000 {
            seen[below(&mut rng, 7) as usize] += 1;
        }
        // Each bucket expects 1000; 5 sigma is about 150.
        assert!(seen.iter().all(|&c| (850..1150).contains(&c)), "{seen:?}");
        assert_eq!(below(&mut rng, 1), 0);
    }

    #[test]
    fn matrix_residuals_agree_with_the_models() {
        use crate::transform::{Homography, Rigid, Similarity};
        // Rounding differs (matrix products vs rotate-then-scale): allow 1e-9 px^2.
        const RESIDUAL_TOL: f64 = 1e-9;
        let pairs = [
            Correspondence::new([0.0, 0.0], [1.0, 2.0]),
            Correspondence::new([807.0, 3.0], [700.0, 80.0]),
            Correspondence::new([400.0, 607.0], [390.0, 600.0]),
            Correspondence::new([-50.0, 20.0], [0.0, 0.0]),
        ];
        let rigid = Rigid {
            angle: 2.0,
            t: [5.0, -3.0],
        };
        let sim = Similarity {
            scale: 1.2,
            angle: -0.4,
            t: [50.0, 10.0],
        };
        let hom = Homography {
            h: [[1.0, 0.1, 3.0], [-0.1, 0.9, 2.0], [0.01, 0.0, 1.0]],
        };
        for p in &pairs {
            let checks = [
                (
                    Residuals::new(&rigid).residual_squared(p),
                    rigid.residual_squared(p),
                ),
                (
                    Residuals::new(&sim).residual_squared(p),
                    sim.residual_squared(p),
                ),
                (
                    Residuals::new(&hom).residual_squared(p),
                    hom.residual_squared(p),
                ),
            ];
            for (fast, model) in checks {
                assert!(
                    fast == model || (fast - model).abs() <= RESIDUAL_TOL * model.max(1.0),
                    "{fast} vs {model}"
                );
            }
        }
        // Behind the horizon of the homography: infinite, as for the model.
        let behind = Correspondence::new([-100.0, 0.0], [0.0, 0.0]);
        assert_eq!(
            Residuals::new(&hom).residual_squared(&behind),
            f64::INFINITY
        );
    }

    #[test]
    fn iteration_bound() {
        // Textbook values: w = 0.5, m = 2, p = 0.99 -> 17 samples.
        assert_eq!(needed_iterations(0.99, 0.5, 2), 17.0);
        assert_eq!(needed_iterations(0.99, 1.0, 4), 0.0);
        assert_eq!(needed_iterations(0.99, 0.0, 4), f64::INFINITY);
    }
}
