//! Planar transforms between two images' pixel frames, and the point pairs they are fitted to.

use crate::PoseError;

/// A pair of pixel positions believed to show the same floor point: `src` in the query image,
/// `dst` in the neighbour (map) image. Fitted transforms map `src` to `dst`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Correspondence {
    /// Query pixel `(u, v)`.
    pub src: [f64; 2],
    /// Neighbour pixel `(u, v)`.
    pub dst: [f64; 2],
}

impl Correspondence {
    /// A pair from two pixel positions.
    pub const fn new(src: [f64; 2], dst: [f64; 2]) -> Self {
        Self { src, dst }
    }

    /// Whether all four coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.src
            .iter()
            .chain(self.dst.iter())
            .all(|c| c.is_finite())
    }
}

/// Checks that every pair is finite.
///
/// # Errors
///
/// [`PoseError::NonFinite`] with the index of the first pair that is not.
pub fn check_finite(pairs: &[Correspondence]) -> Result<(), PoseError> {
    match pairs.iter().position(|p| !p.is_finite()) {
        Some(index) => Err(PoseError::NonFinite { index }),
        None => Ok(()),
    }
}

/// A transform of pixel coordinates `(u, v)` (v pointing down), from the query image to the
/// neighbour image.
pub trait Transform2: Copy + core::fmt::Debug {
    /// The image of `p`, or `None` where the transform is undefined (a homography's line at
    /// infinity) or the result is not finite.
    fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]>;

    /// Rotation angle of the linear part in the pixel frame, radians, positive from `+u`
    /// towards `+v` (clockwise on screen). For a homography: the rotation of the polar
    /// decomposition of its upper-left 2x2 block, which is not its local rotation anywhere
    /// in particular once it has perspective; see [`rotation_at`](Self::rotation_at).
    fn rotation(&self) -> f64;

    /// The 3x3 matrix acting on homogeneous pixel coordinates, row-major.
    fn matrix(&self) -> [[f64; 3]; 3];

    /// The Jacobian `d apply / d p` at `p`, row-major; `None` where
    /// [`apply`](Self::apply) is. Constant for rigid and similarity transforms; for a
    /// homography it varies across the image, and a tilted camera makes it differ from the
    /// upper-left block most far from the origin.
    fn jacobian_at(&self, p: [f64; 2]) -> Option<[[f64; 2]; 2]> {
        let m = self.matrix();
        let w = m[2][0] * p[0] + m[2][1] * p[1] + m[2][2];
        let q = self.apply(p)?;
        let in_front = w > f64::EPSILON;
        if !in_front {
            return None;
        }
        // d(a / w) = (da - (a / w) dw) / w, row by row.
        let j = [
            [
                (m[0][0] - q[0] * m[2][0]) / w,
                (m[0][1] - q[0] * m[2][1]) / w,
            ],
            [
                (m[1][0] - q[1] * m[2][0]) / w,
                (m[1][1] - q[1] * m[2][1]) / w,
            ],
        ];
        j.iter().flatten().all(|v| v.is_finite()).then_some(j)
    }

    /// The rotation of the transform's local linear part at `p`: the angle of the polar
    /// decomposition of [`jacobian_at`](Self::jacobian_at), same sign convention as
    /// [`rotation`](Self::rotation). Where the query's centre lands is where the pose is
    /// read, so this, not the rotation at the pixel origin, is the query's yaw.
    fn rotation_at(&self, p: [f64; 2]) -> Option<f64> {
        let j = self.jacobian_at(p)?;
        Some(libm::atan2(j[1][0] - j[0][1], j[0][0] + j[1][1]))
    }

    /// The local scale at `p`: the square root of the Jacobian's determinant (1 for a rigid
    /// transform, the camera's height ratio for a level camera at another height); `None`
    /// where the Jacobian is undefined or reverses orientation.
    fn scale_at(&self, p: [f64; 2]) -> Option<f64> {
        let j = self.jacobian_at(p)?;
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        (det > 0.0).then(|| libm::sqrt(det))
    }

    /// Squared transfer error `|T(src) - dst|^2` in pixels squared; infinite where
    /// [`apply`](Self::apply) is `None`.
    fn residual_squared(&self, pair: &Correspondence) -> f64 {
        match self.apply(pair.src) {
            Some(q) => {
                let (dx, dy) = (q[0] - pair.dst[0], q[1] - pair.dst[1]);
                dx * dx + dy * dy
            }
            None => f64::INFINITY,
        }
    }
}

/// Rotation by `angle` then translation by `t`: `dst = R(angle) src + t` (3 DoF).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Rotation, radians, in the pixel frame (see [`Transform2::rotation`]).
    pub angle: f64,
    /// Translation, pixels.
    pub t: [f64; 2],
}

/// Uniform scale, rotation and translation: `dst = scale R(angle) src + t` (4 DoF).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// Scale factor, positive.
    pub scale: f64,
    /// Rotation, radians, in the pixel frame (see [`Transform2::rotation`]).
    pub angle: f64,
    /// Translation, pixels.
    pub t: [f64; 2],
}

/// A projective transform (8 DoF), row-major with `h[2][2] = 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography {
    /// The matrix.
    pub h: [[f64; 3]; 3],
}

fn rotate(angle: f64, p: [f64; 2]) -> [f64; 2] {
    let (s, c) = libm::sincos(angle);
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

fn finite2(p: [f64; 2]) -> Option<[f64; 2]> {
    (p[0].is_finite() && p[1].is_finite()).then_some(p)
}

impl Transform2 for Rigid {
    fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let r = rotate(self.angle, p);
        finite2([r[0] + self.t[0], r[1] + self.t[1]])
    }

    fn rotation(&self) -> f64 {
        self.angle
    }

    fn matrix(&self) -> [[f64; 3]; 3] {
        Similarity {
            scale: 1.0,
            angle: self.angle,
            t: self.t,
        }
        .matrix()
    }
}

impl Transform2 for Similarity {
    fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let r = rotate(self.angle, p);
        finite2([self.scale * r[0] + self.t[0], self.scale * r[1] + self.t[1]])
    }

    fn rotation(&self) -> f64 {
        self.angle
    }

    fn matrix(&self) -> [[f64; 3]; 3] {
        let (s, c) = libm::sincos(self.angle);
        let (a, b) = (self.scale * c, self.scale * s);
        [[a, -b, self.t[0]], [b, a, self.t[1]], [0.0, 0.0, 1.0]]
    }
}

impl Transform2 for Homography {
    fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let h = &self.h;
        let w = h[2][0] * p[0] + h[2][1] * p[1] + h[2][2];
        // Points on or behind the line at infinity have no image.
        let in_front = w > f64::EPSILON;
        if !in_front {
            return None;
        }
        finite2([
            (h[0][0] * p[0] + h[0][1] * p[1] + h[0][2]) / w,
            (h[1][0] * p[0] + h[1][1] * p[1] + h[1][2]) / w,
        ])
    }

    fn rotation(&self) -> f64 {
        // The closest rotation to [[a, b], [c, d]] (positive determinant) has angle
        // atan2(c - b, a + d).
        let h = &self.h;
        libm::atan2(h[1][0] - h[0][1], h[0][0] + h[1][1])
    }

    fn matrix(&self) -> [[f64; 3]; 3] {
        self.h
    }
}

impl From<Rigid> for Similarity {
    fn from(r: Rigid) -> Self {
        Self {
            scale: 1.0,
            angle: r.angle,
            t: r.t,
        }
    }
}

impl<T: Transform2> From<&T> for Homography {
    fn from(t: &T) -> Self {
        Self { h: t.matrix() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn models_agree_with_their_matrices() {
        let sim = Similarity {
            scale: 1.3,
            angle: 0.7,
            t: [10.0, -4.0],
        };
        let hom = Homography::from(&sim);
        for p in [[0.0, 0.0], [3.0, -2.0], [400.0, 300.0]] {
            let a = sim.apply(p).unwrap();
            let b = hom.apply(p).unwrap();
            assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
        }
        assert!((hom.rotation() - 0.7).abs() < 1e-12);
        let rigid = Rigid {
            angle: -3.0,
            t: [1.0, 2.0],
        };
        assert!((Homography::from(&rigid).rotation() + 3.0).abs() < 1e-12);
    }

    #[test]
    fn polar_rotation_of_a_sheared_block() {
        // R(0.4) * [[2, 0.3], [0, 1.5]]: the polar rotation is not 0.4, but a brute-force
        // search for the closest rotation in Frobenius norm must agree with the closed form.
        let (s, c) = (0.4f64.sin(), 0.4f64.cos());
        let m = [[c * 2.0, c * 0.3 - s * 1.5], [s * 2.0, s * 0.3 + c * 1.5]];
        let hom = Homography {
            h: [
                [m[0][0], m[0][1], 0.0],
                [m[1][0], m[1][1], 0.0],
                [0.0, 0.0, 1.0],
            ],
        };
        let mut best = (f64::INFINITY, 0.0);
        for i in 0..200_000 {
            let a = -core::f64::consts::PI + i as f64 * (2.0 * core::f64::consts::PI / 200_000.0);
            let (sa, ca) = (a.sin(), a.cos());
            let e = (m[0][0] - ca).powi(2)
                + (m[0][1] + sa).powi(2)
                + (m[1][0] - sa).powi(2)
                + (m[1][1] - ca).powi(2);
            if e < best.0 {
                best = (e, a);
            }
        }
        assert!(
            (hom.rotation() - best.1).abs() < 1e-4,
            "{} vs {}",
            hom.rotation(),
            best.1
        );
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let hom = Homography {
            h: [[0.98, -0.21, 12.0], [0.2, 1.01, -7.0], [2e-5, -3e-5, 1.0]],
        };
        for p in [[0.0, 0.0], [201.5, 151.5], [400.0, 10.0]] {
            let j = hom.jacobian_at(p).unwrap();
            let e = 1e-3;
            for k in 0..2 {
                let (mut a, mut b) = (p, p);
                a[k] -= e;
                b[k] += e;
                let (qa, qb) = (hom.apply(a).unwrap(), hom.apply(b).unwrap());
                for r in 0..2 {
                    let d = (qb[r] - qa[r]) / (2.0 * e);
                    assert!(
                        (d - j[r][k]).abs() < 1e-8,
                        "{p:?} {r}{k}: {d} vs {}",
                        j[r][k]
                    );
                }
            }
        }
        // Away from the origin the local rotation differs from the block's.
        let at_centre = hom.rotation_at([201.5, 151.5]).unwrap();
        assert!((at_centre - hom.rotation()).abs() > 1e-3);
        // Where the homography maps the origin to itself, its block is the local part there.
        let mut through_origin = hom;
        through_origin.h[0][2] = 0.0;
        through_origin.h[1][2] = 0.0;
        let at_origin = through_origin.rotation_at([0.0, 0.0]).unwrap();
        assert!((at_origin - through_origin.rotation()).abs() < 1e-12);
        // Constant for a similarity.
        let sim = Similarity {
            scale: 1.02,
            angle: 0.3,
            t: [1.0, 2.0],
        };
        assert!((sim.rotation_at([300.0, 7.0]).unwrap() - 0.3).abs() < 1e-12);
        assert!((sim.scale_at([300.0, 7.0]).unwrap() - 1.02).abs() < 1e-12);
        // Undefined beyond the horizon.
        let far = Homography {
            h: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.01, 0.0, 1.0]],
        };
        assert!(far.jacobian_at([-150.0, 0.0]).is_none());
    }

    #[test]
    fn homography_undefined_beyond_the_horizon() {
        let hom = Homography {
            h: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.01, 0.0, 1.0]],
        };
        assert!(hom.apply([-100.0, 0.0]).is_none());
        assert!(hom.apply([-200.0, 0.0]).is_none());
        assert_eq!(
            hom.residual_squared(&Correspondence::new([-150.0, 0.0], [0.0, 0.0])),
            f64::INFINITY
        );
        assert!(hom.apply([50.0, 0.0]).is_some());
    }
}
