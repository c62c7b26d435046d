//! Model estimators behind one trait: rigid (3 DoF) and similarity (4 DoF) by Umeyama's
//! closed-form least squares; the homography lives in [`crate::homography`].

use crate::transform::{Correspondence, Rigid, Similarity, Transform2};
use crate::{Parameter, PoseError};

/// Points whose mean squared distance from their centroid is below this (pixels squared) are
/// treated as coincident: no rotation can be read from them.
pub const MIN_SPREAD_PX2: f64 = 1e-6;

/// Fits one kind of [`Transform2`] to correspondences.
///
/// [`fit_sample`](Self::fit_sample) is called by RANSAC on random minimal samples and may
/// reject degenerate ones; [`fit`](Self::fit) is the least-squares refit on inliers. Both
/// return `None` rather than a model they cannot stand behind. Inputs are assumed finite
/// (RANSAC checks once); non-finite or huge values give `None`, never a panic.
pub trait Estimator {
    /// The fitted model.
    type Model: Transform2;

    /// Number of correspondences in a minimal sample.
    const SAMPLE_SIZE: usize;

    /// The model through a minimal sample of [`SAMPLE_SIZE`](Self::SAMPLE_SIZE) pairs, or
    /// `None` if the sample is degenerate.
    fn fit_sample(&self, sample: &[Correspondence]) -> Option<Self::Model> {
        self.fit(sample.iter())
    }

    /// The least-squares model through all `pairs` (at least
    /// [`SAMPLE_SIZE`](Self::SAMPLE_SIZE) of them), or `None` if they are degenerate.
    /// The iterator is cloned for multi-pass algorithms.
    fn fit<'a, I>(&self, pairs: I) -> Option<Self::Model>
    where
        I: Iterator<Item = &'a Correspondence> + Clone;
}

/// Rigid motion in the image plane: rotation and translation, scale fixed at 1.
///
/// The physically right model for a downward camera at fixed height over a flat floor.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RigidEstimator;

/// Similarity: uniform scale, rotation and translation, the scale kept within a range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimilarityEstimator {
    min_scale: f64,
    max_scale: f64,
}

impl SimilarityEstimator {
    /// A similarity estimator that rejects fits with scale outside `[min_scale, max_scale]`.
    ///
    /// # Errors
    ///
    /// [`PoseError::BadParameter`] unless both are finite and `0 < min_scale <= max_scale`.
    pub fn new(min_scale: f64, max_scale: f64) -> Result<Self, PoseError> {
        if min_scale.is_finite()
            && max_scale.is_finite()
            && min_scale > 0.0
            && min_scale <= max_scale
        {
            Ok(Self {
                min_scale,
                max_scale,
            })
        } else {
            Err(PoseError::BadParameter(Parameter::ScaleRange))
        }
    }

    /// The accepted scale range.
    pub const fn scale_range(&self) -> (f64, f64) {
        (self.min_scale, self.max_scale)
    }
}

impl Default for SimilarityEstimator {
    /// Scale within `[0.5, 2]`: the same floor seen from a camera whose height differs by at
    /// most a factor of two.
    fn default() -> Self {
        Self {
            min_scale: 0.5,
            max_scale: 2.0,
        }
    }
}

/// Umeyama's least squares in 2-D: returns `(scale, angle, t)` minimising
/// `sum |scale R(angle) src + t - dst|^2` (scale fixed at 1 when `with_scale` is false).
fn umeyama<'a, I>(pairs: I, with_scale: bool) -> Option<(f64, f64, [f64; 2])>
where
    I: Iterator<Item = &'a Correspondence> + Clone,
{
    let (mut n, mut ms, mut md) = (0usize, [0.0f64; 2], [0.0f64; 2]);
    for p in pairs.clone() {
        n += 1;
        ms[0] += p.src[0];
        ms[1] += p.src[1];
        md[0] += p.dst[0];
        md[1] += p.dst[1];
    }
    if n < 2 {
        return None;
    }
    let inv = 1.0 / n as f64;
    let (ms, md) = ([ms[0] * inv, ms[1] * inv], [md[0] * inv, md[1] * inv]);
    let (mut dot, mut cross, mut ss, mut sd) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for p in pairs {
        let a = [p.src[0] - ms[0], p.src[1] - ms[1]];
        let b = [p.dst[0] - md[0], p.dst[1] - md[1]];
        dot += a[0] * b[0] + a[1] * b[1];
        cross += a[0] * b[1] - a[1] * b[0];
        ss += a[0] * a[0] + a[1] * a[1];
        sd += b[0] * b[0] + b[1] * b[1];
    }
    let norm = libm::sqrt(dot * dot + cross * cross);
    let spread_ok = |s: f64| s.is_finite() && s * inv > MIN_SPREAD_PX2;
    if !(spread_ok(ss) && spread_ok(sd) && norm.is_finite()) {
        return None;
    }
    // Uncorrelated point sets: no rotation can be read from them.
    let correlated = norm > 1e-9 * libm::sqrt(ss * sd);
    if !correlated {
        return None;
    }
    let angle = libm::atan2(cross, dot);
    let scale = if with_scale { norm / ss } else { 1.0 };
    let (s, c) = libm::sincos(angle);
    let t = [
        md[0] - scale * (c * ms[0] - s * ms[1]),
        md[1] - scale * (s * ms[0] + c * ms[1]),
    ];
    (t[0].is_finite() && t[1].is_finite() && scale.is_finite()).then_some((scale, angle, t))
}

impl Estimator for RigidEstimator {
    type Model = Rigid;
    const SAMPLE_SIZE: usize = 2;

    fn fit<'a, I>(&self, pairs: I) -> Option<Rigid>
    where
        I: Iterator<Item = &'a Correspondence> + Clone,
    {
        umeyama(pairs, false).map(|(_, angle, t)| Rigid { angle, t })
    }
}

impl Estimator for SimilarityEstimator {
    type Model = Similarity;
    const SAMPLE_SIZE: usize = 2;

    fn fit<'a, I>(&self, pairs: I) -> Option<Similarity>
    where
        I: Iterator<Item = &'a Correspondence> + Clone,
    {
        let (scale, angle, t) = umeyama(pairs, true)?;
        (scale >= self.min_scale && scale <= self.max_scale).then_some(Similarity {
            scale,
            angle,
            t,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use floor_graph::random::uniform_f64;
    use rand_core::SeedableRng;
    use rand_pcg::Pcg64;

    /// Brute force: minimise the squared error over a fine angle grid, with scale and
    /// translation solved in closed form for each angle.
    fn grid_fit(pairs: &[Correspondence], with_scale: bool) -> (f64, f64) {
        let n = pairs.len() as f64;
        let ms = [
            pairs.iter().map(|p| p.src[0]).sum::<f64>() / n,
            pairs.iter().map(|p| p.src[1]).sum::<f64>() / n,
        ];
        let md = [
            pairs.iter().map(|p| p.dst[0]).sum::<f64>() / n,
            pairs.iter().map(|p| p.dst[1]).sum::<f64>() / n,
        ];
        let mut best = (f64::INFINITY, 0.0, 0.0);
        let steps = 400_000;
        for i in 0..steps {
            let a = -core::f64::consts::PI + 2.0 * core::f64::consts::PI * i as f64 / steps as f64;
            let (s, c) = (a.sin(), a.cos());
            let (mut num, mut den) = (0.0, 0.0);
            for p in pairs {
                let x = [p.src[0] - ms[0], p.src[1] - ms[1]];
                let y = [p.dst[0] - md[0], p.dst[1] - md[1]];
                let r = [c * x[0] - s * x[1], s * x[0] + c * x[1]];
                num += r[0] * y[0] + r[1] * y[1];
                den += x[0] * x[0] + x[1] * x[1];
            }
            let k = if with_scale { num / den } else { 1.0 };
            let mut e = 0.0;
            for p in pairs {
                let x = [p.src[0] - ms[0], p.src[1] - ms[1]];
                let y = [p.dst[0] - md[0], p.dst[1] - md[1]];
                let r = [k * (c * x[0] - s * x[1]), k * (s * x[0] + c * x[1])];
                e += (r[0] - y[0]).powi(2) + (r[1] - y[1]).powi(2);
            }
            if e < best.0 {
                best = (e, a, k);
            }
        }
        (best.1, best.2)
    }

    #[test]
    fn least_squares_matches_grid_search() {
        let mut rng = Pcg64::seed_from_u64(11);
        let truth = Similarity {
            scale: 1.1,
            angle: 2.5,
            t: [40.0, -30.0],
        };
        let pairs: std::vec::Vec<Correspondence> = (0..12)
            .map(|_| {
                let s = [
                    uniform_f64(&mut rng, 0.0, 800.0),
                    uniform_f64(&mut rng, 0.0, 600.0),
                ];
                let d = truth.apply(s).unwrap();
                Correspondence::new(
                    s,
                    [
                        d[0] + uniform_f64(&mut rng, -2.0, 2.0),
                        d[1] + uniform_f64(&mut rng, -2.0, 2.0),
                    ],
                )
            })
            .collect();
        // Grid step 1.6e-5 rad: the closed form must land within two steps.
        const ANGLE_TOL: f64 = 4e-5;
        let sim = SimilarityEstimator::default().fit(pairs.iter()).unwrap();
        let (a, k) = grid_fit(&pairs, true);
        assert!(
            (sim.angle - a).abs() < ANGLE_TOL && (sim.scale - k).abs() < 1e-4,
            "{sim:?} vs {a} {k}"
        );
        let rigid = RigidEstimator.fit(pairs.iter()).unwrap();
        let (a, _) = grid_fit(&pairs, false);
        assert!((rigid.angle - a).abs() < ANGLE_TOL, "{rigid:?} vs {a}");
    }

    #[test]
    fn exact_data_is_recovered() {
        let truth = Similarity {
            scale: 0.9,
            angle: -1.2,
            t: [3.0, 7.0],
        };
        let pairs = [[0.0, 0.0], [100.0, 5.0], [30.0, 80.0]]
            .map(|s| Correspondence::new(s, truth.apply(s).unwrap()));
        let sim = SimilarityEstimator::default()
            .fit_sample(&pairs[..2])
            .unwrap();
        assert!((sim.scale - 0.9).abs() < 1e-12 && (sim.angle + 1.2).abs() < 1e-12);
        assert!((sim.t[0] - 3.0).abs() < 1e-9 && (sim.t[1] - 7.0).abs() < 1e-9);
    }

    #[test]
    fn degenerate_inputs_give_none() {
        let est = SimilarityEstimator::default();
        let p = Correspondence::new([5.0, 5.0], [6.0, 6.0]);
        assert!(est.fit([p].iter()).is_none());
        assert!(est.fit([p, p].iter()).is_none());
        assert!(RigidEstimator.fit([p, p, p].iter()).is_none());
        // Source spread but every destination the same point.
        let q = Correspondence::new([50.0, 5.0], [6.0, 6.0]);
        assert!(RigidEstimator.fit([p, q].iter()).is_none());
        // Scale out of range.
        let far = Correspondence::new([15.0, 5.0], [106.0, 6.0]);
        assert!(est.fit([p, far].iter()).is_none());
        // Non-finite and huge values.
        let nan = Correspondence::new([f64::NAN, 0.0], [0.0, 0.0]);
        assert!(est.fit([p, nan].iter()).is_none());
        let huge = Correspondence::new([1e300, -1e300], [1e300, 1e300]);
        assert!(est.fit([p, huge].iter()).is_none());
        assert!(RigidEstimator.fit([p, huge].iter()).is_none());
        assert!(SimilarityEstimator::new(0.0, 1.0).is_err());
        assert!(SimilarityEstimator::new(2.0, 1.0).is_err());
        assert!(SimilarityEstimator::new(0.5, f64::INFINITY).is_err());
    }
}
