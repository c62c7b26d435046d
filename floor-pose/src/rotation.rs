//! The circular median of angles.

use crate::PoseError;
use crate::pose::wrap_angle;

/// Angular distance on the circle, in `[0, pi]`.
pub fn angle_distance(a: f64, b: f64) -> f64 {
    wrap_angle(a - b).abs()
}

/// Two costs closer than this (radians, summed) count as equal when looking for the flat
/// bottom of the cost function.
const COST_TIE: f64 = 1e-12;

/// The circular median of `angles`: the angle minimising the sum of arc distances to them.
///
/// The minimum is always attained at one of the angles; when it is attained on an arc (an
/// even count, as for the linear median), the middle of that arc is returned. For angles
/// that lie within a half circle this equals the ordinary median of the unwrapped values.
/// Costs `O(n^2)`, fine for the handful of neighbours fusion sees. The result is in
/// `[-pi, pi)`.
///
/// # Errors
///
/// [`PoseError::NoCandidates`] for an empty slice, [`PoseError::NonFinite`] for a NaN or
/// infinite angle.
pub fn circular_median(angles: &[f64]) -> Result<f64, PoseError> {
    if let Some(index) = angles.iter().position(|a| !a.is_finite()) {
        return Err(PoseError::NonFinite { index });
    }
    let cost = |c: f64| angles.iter().map(|&a| angle_distance(a, c)).sum::<f64>();
    let mut min = f64::INFINITY;
    let mut argmin = 0usize;
    for (i, &a) in angles.iter().enumerate() {
        let c = cost(a);
        if c < min {
            (min, argmin) = (c, i);
        }
    }
    let Some(&anchor) = angles.get(argmin) else {
        return Err(PoseError::NoCandidates);
    };
    // The minimisers lie on one arc around the anchor: take its middle.
    let tie = COST_TIE * (1.0 + min);
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for &a in angles {
        if cost(a) <= min + tie {
            let d = wrap_angle(a - anchor);
            lo = lo.min(d);
            hi = hi.max(d);
        }
    }
    Ok(wrap_angle(anchor + 0.5 * (lo + hi)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    fn runner(seed: u8) -> TestRunner {
        let config = Config {
            cases: 256,
            failure_persistence: None,
            ..Config::default()
        };
        TestRunner::new_with_rng(
            config,
            TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
        )
    }

    fn cost(angles: &[f64], c: f64) -> f64 {
        angles.iter().map(|&a| angle_distance(a, c)).sum()
    }

    #[test]
    fn across_the_wrap() {
        let m = circular_median(&[PI - 0.1, -PI + 0.1, -PI + 0.2]).unwrap();
        assert!((m - (-PI + 0.1)).abs() < 1e-12, "{m}");
        let even = circular_median(&[PI - 0.1, -PI + 0.1]).unwrap();
        assert!(angle_distance(even, PI) < 1e-12, "{even}");
        assert!(circular_median(&[]).is_err());
        assert_eq!(
            circular_median(&[0.0, f64::NAN]),
            Err(PoseError::NonFinite { index: 1 })
        );
        assert_eq!(circular_median(&[1.0]).unwrap(), 1.0);
    }

    /// Reference 1: a dense grid search for the minimum of the cost; ours may not cost more.
    #[test]
    fn minimises_the_cost_like_a_grid_search() {
        // The grid step is 2 pi / 20000; the cost is Lipschitz with constant n.
        const GRID: usize = 20_000;
        runner(1)
            .run(&prop::collection::vec(-10.0f64..10.0, 1..16), |angles| {
                let ours = circular_median(&angles).unwrap();
                let grid_min = (0..GRID)
                    .map(|i| cost(&angles, -PI + 2.0 * PI * i as f64 / GRID as f64))
                    .fold(f64::INFINITY, f64::min);
                prop_assert!((-PI..PI).contains(&ours));
                prop_assert!(
                    cost(&angles, ours) <= grid_min + 1e-9,
                    "{} > {}",
                    cost(&angles, ours),
                    grid_min
                );
                Ok(())
            })
            .unwrap();
    }

    /// Reference 2: angles within a half circle around any centre, shifted by whole turns,
    /// have the ordinary median of the unwrapped values.
    #[test]
    fn equals_the_linear_median_on_a_half_circle() {
        let strategy = (
            -PI..PI,
            prop::collection::vec(-1.5f64..1.5, 1..16),
            prop::collection::vec(-3i32..3, 16),
        );
        runner(2)
            .run(&strategy, |(centre, offsets, turns)| {
                let angles: std::vec::Vec<f64> = offsets
                    .iter()
                    .zip(&turns)
                    .map(|(&o, &k)| centre + o + 2.0 * PI * f64::from(k))
                    .collect();
                let mut sorted = offsets.clone();
                sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
                let n = sorted.len();
                let linear = if n % 2 == 1 {
                    sorted[n / 2]
                } else {
                    0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
                };
                let ours = circular_median(&angles).unwrap();
                prop_assert!(
                    angle_distance(ours, centre + linear) < 1e-9,
                    "{ours} vs {}",
                    centre + linear
                );
                Ok(())
            })
            .unwrap();
    }
}
