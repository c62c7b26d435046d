//! A survey's map frame against a truth: one rigid alignment, then the errors.

use floor_graph::{Pose2, wrap_angle};
use serde::Serialize;

/// The rigid motion `T` that brings `estimate` closest to `truth` in the least-squares sense
/// over the positions (`truth ~ T * estimate`), or `None` for fewer than two pairs or
/// coincident points (then only the first pair's motion is known: see
/// [`single_alignment`]).
pub fn rigid_alignment(pairs: &[(Pose2, Pose2)]) -> Option<Pose2> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let mean = |f: &dyn Fn(&(Pose2, Pose2)) -> [f64; 2]| {
        let s = pairs
            .iter()
            .map(f)
            .fold([0.0, 0.0], |a, p| [a[0] + p[0], a[1] + p[1]]);
        [s[0] / n, s[1] / n]
    };
    let ce = mean(&|(e, _)| [e.x, e.y]);
    let ct = mean(&|(_, t)| [t.x, t.y]);
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (e, t) in pairs {
        let (a, b) = ([e.x - ce[0], e.y - ce[1]], [t.x - ct[0], t.y - ct[1]]);
        sxx += a[0] * b[0] + a[1] * b[1];
        sxy += a[0] * b[1] - a[1] * b[0];
    }
    if sxx.abs() + sxy.abs() < 1e-30 {
        return None;
    }
    let yaw = sxy.atan2(sxx);
    let (s, c) = yaw.sin_cos();
    Some(Pose2::new(
        ct[0] - (c * ce[0] - s * ce[1]),
        ct[1] - (s * ce[0] + c * ce[1]),
        yaw,
    ))
}

/// The motion that maps `estimate` exactly onto `truth`.
pub fn single_alignment(estimate: &Pose2, truth: &Pose2) -> Pose2 {
    truth.compose(&estimate.inverse())
}

/// Errors of estimated poses against the truth after an alignment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PoseErrors {
    /// Poses compared.
    pub count: usize,
    /// RMS position error, metres.
    pub rms_m: f64,
    /// Median position error, metres.
    pub median_m: f64,
    /// Largest position error, metres.
    pub max_m: f64,
    /// Median absolute yaw error, radians.
    pub median_yaw_rad: f64,
    /// Largest absolute yaw error, radians.
    pub max_yaw_rad: f64,
}

/// The median (sorted in place; `0.0` for an empty slice): floor-graph's, kept here for the
/// callers of `floor_survey::align::median`.
pub use floor_graph::stats::median;

/// Position and yaw errors of `alignment * estimate` against `truth`, pair by pair.
pub fn pose_errors(pairs: &[(Pose2, Pose2)], alignment: &Pose2) -> PoseErrors {
    let mut d: Vec<f64> = Vec::with_capacity(pairs.len());
    let mut a: Vec<f64> = Vec::with_capacity(pairs.len());
    for (e, t) in pairs {
        let p = alignment.compose(e);
        d.push((p.x - t.x).hypot(p.y - t.y));
        a.push(wrap_angle(p.yaw - t.yaw).abs());
    }
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
    let max_m = d.iter().copied().fold(0.0, f64::max);
    let max_yaw_rad = a.iter().copied().fold(0.0, f64::max);
    PoseErrors {
        count: pairs.len(),
        rms_m: rms,
        median_m: median(&mut d),
        max_m,
        median_yaw_rad: median(&mut a),
        max_yaw_rad,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_motion() {
        let motion = Pose2::new(0.3, -1.2, 2.5);
        let pairs: Vec<(Pose2, Pose2)> = (0..10)
            .map(|i| {
                let e = Pose2::new(0.01 * i as f64, 0.02 * (i * i) as f64, 0.1 * i as f64);
                (e, motion.compose(&e))
            })
            .collect();
        let found = rigid_alignment(&pairs).expect("ten distinct points");
        assert!((found.x - motion.x).abs() < 1e-12 && (found.y - motion.y).abs() < 1e-12);
        assert!(wrap_angle(found.yaw - motion.yaw).abs() < 1e-12);
        let errors = pose_errors(&pairs, &found);
        assert!(errors.max_m < 1e-12 && errors.max_yaw_rad < 1e-12);
    }

    #[test]
    fn refuses_what_it_cannot_align() {
        let p = Pose2::new(1.0, 1.0, 0.0);
        assert_eq!(rigid_alignment(&[(p, p)]), None);
        assert_eq!(rigid_alignment(&[(p, p), (p, p)]), None);
    }
}
