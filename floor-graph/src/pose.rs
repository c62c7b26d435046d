//! Planar poses, shared by every stage that speaks of places on the floor.

use core::f64::consts::PI;

/// Wraps an angle to `[-pi, pi)`; non-finite angles stay non-finite. Exact for any finite
/// input, however large: the remainder by `2 pi` is taken with `fmod`, which does not round.
pub fn wrap_angle(a: f64) -> f64 {
    if (-PI..PI).contains(&a) {
        return a;
    }
    let r = libm::fmod(a + PI, 2.0 * PI);
    let r = if r < 0.0 { r + 2.0 * PI } else { r };
    let w = r - PI;
    // Rounding can land exactly on pi.
    if w >= PI { w - 2.0 * PI } else { w }
}

/// A pose on the floor plane: position in metres, yaw in radians counter-clockwise from `+x`
/// (REP-103), kept in `[-pi, pi)` by [`Pose2::new`].
///
/// For a camera frame, `(x, y)` is the floor point under the image centre and `yaw` the world
/// direction of the image's `+u` axis.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pose2 {
    /// Metres.
    pub x: f64,
    /// Metres.
    pub y: f64,
    /// Radians, in `[-pi, pi)` when made by [`Pose2::new`].
    pub yaw: f64,
}

impl Pose2 {
    /// The identity pose.
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };

    /// A pose; the yaw is wrapped to `[-pi, pi)`.
    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self {
            x,
            y,
            yaw: wrap_angle(yaw),
        }
    }

    /// Whether every field is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }

    /// `self * other`: `other` expressed in `self`'s frame, brought to the outer frame.
    pub fn compose(&self, other: &Self) -> Self {
        let [x, y] = self.transform_point([other.x, other.y]);
        Self::new(x, y, self.yaw + other.yaw)
    }

    /// The inverse, so that `p.compose(&p.inverse())` is the identity.
    pub fn inverse(&self) -> Self {
        let (s, c) = libm::sincos(self.yaw);
        Self::new(
            -(c * self.x + s * self.y),
            s * self.x - c * self.y,
            -self.yaw,
        )
    }

    /// Maps a point from this pose's frame to the outer frame.
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = libm::sincos(self.yaw);
        [self.x + c * p[0] - s * p[1], self.y + s * p[0] + c * p[1]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(PI), -PI);
        assert_eq!(wrap_angle(-PI), -PI);
        assert!((wrap_angle(3.0 * PI + 0.5) - (-PI + 0.5)).abs() < 1e-12);
        assert!(wrap_angle(f64::NAN).is_nan());
        // Huge angles (found by fuzzing the circular median) still land in range.
        for a in [
            -7.135_002_802_630_526e211,
            1e300,
            -1e17,
            4.0e15 * PI,
            f64::MAX,
            f64::MIN,
        ] {
            let w = wrap_angle(a);
            assert!((-PI..PI).contains(&w), "{a} -> {w}");
        }
    }

    #[test]
    fn compose_and_inverse() {
        let p = Pose2::new(1.0, -2.0, 0.7);
        let q = Pose2::new(0.3, 0.1, -2.9);
        let id = p.compose(&p.inverse());
        assert!(id.x.abs() < 1e-12 && id.y.abs() < 1e-12 && id.yaw.abs() < 1e-12);
        let back = p.compose(&q).compose(&q.inverse());
        assert!((back.x - p.x).abs() < 1e-12 && (back.y - p.y).abs() < 1e-12);
        assert!((back.yaw - p.yaw).abs() < 1e-12);
        // A quarter turn maps +x to +y.
        let r = Pose2::new(0.0, 0.0, PI / 2.0).transform_point([1.0, 0.0]);
        assert!(r[0].abs() < 1e-15 && (r[1] - 1.0).abs() < 1e-15);
    }
}
