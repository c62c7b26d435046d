//! Poses on the floor plane and the pixel <-> world mapping of DESIGN.md's frame convention.

use crate::{Parameter, PoseError};

pub use floor_graph::{Pose2, wrap_angle};

/// A downward camera: image size and ground sampling distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    width: u32,
    height: u32,
    metres_per_pixel: f64,
}

impl Camera {
    /// A camera description.
    ///
    /// # Errors
    ///
    /// [`PoseError::BadParameter`] for a zero side or a non-finite or non-positive scale.
    pub fn new(width: u32, height: u32, metres_per_pixel: f64) -> Result<Self, PoseError> {
        if width == 0 || height == 0 {
            return Err(PoseError::BadParameter(Parameter::ImageSize));
        }
        if !(metres_per_pixel.is_finite() && metres_per_pixel > 0.0) {
            return Err(PoseError::BadParameter(Parameter::MetresPerPixel));
        }
        Ok(Self {
            width,
            height,
            metres_per_pixel,
        })
    }

    /// Width in pixels.
    pub const fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub const fn height(&self) -> u32 {
        self.height
    }

    /// Metres per pixel on the floor.
    pub const fn metres_per_pixel(&self) -> f64 {
        self.metres_per_pixel
    }

    /// The image centre `((W - 1) / 2, (H - 1) / 2)`, pixels.
    pub fn centre(&self) -> [f64; 2] {
        [
            (f64::from(self.width) - 1.0) / 2.0,
            (f64::from(self.height) - 1.0) / 2.0,
        ]
    }

    /// Where pixel `(u, v)` of a frame with `pose` lies on the floor:
    /// `t + R(yaw) * s * [u - c_u, -(v - c_v)]`.
    pub fn pixel_to_world(&self, pose: &Pose2, uv: [f64; 2]) -> [f64; 2] {
        let c = self.centre();
        let s = self.metres_per_pixel;
        let (a, b) = (s * (uv[0] - c[0]), -s * (uv[1] - c[1]));
        let (sy, cy) = libm::sincos(pose.yaw);
        [pose.x + cy * a - sy * b, pose.y + sy * a + cy * b]
    }

    /// The pixel of a frame with `pose` that shows floor point `p` (inverse of
    /// [`pixel_to_world`](Self::pixel_to_world)).
    pub fn world_to_pixel(&self, pose: &Pose2, p: [f64; 2]) -> [f64; 2] {
        let c = self.centre();
        let s = self.metres_per_pixel;
        let (dx, dy) = (p[0] - pose.x, p[1] - pose.y);
        let (sy, cy) = libm::sincos(pose.yaw);
        let (a, b) = (cy * dx + sy * dy, -sy * dx + cy * dy);
        [c[0] + a / s, c[1] - b / s]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    #[test]
    fn wrap() {
        assert_eq!(wrap_angle(PI), -PI);
        assert_eq!(wrap_angle(-PI), -PI);
        assert!((wrap_angle(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
        assert!(wrap_angle(f64::NAN).is_nan());
        for k in -50..50 {
            let a = k as f64 * 0.77;
            let w = wrap_angle(a);
            assert!((-PI..PI).contains(&w));
            assert!(((a - w) / (2.0 * PI) - ((a - w) / (2.0 * PI)).round()).abs() < 1e-9);
        }
    }

    #[test]
    fn frame_convention() {
        let cam = Camera::new(5, 3, 0.5).unwrap();
        assert_eq!(cam.centre(), [2.0, 1.0]);
        // Yaw 0: +u is +x, +v is -y.
        let p = Pose2::new(10.0, 20.0, 0.0);
        assert_eq!(cam.pixel_to_world(&p, [2.0, 1.0]), [10.0, 20.0]);
        assert_eq!(cam.pixel_to_world(&p, [4.0, 1.0]), [11.0, 20.0]);
        assert_eq!(cam.pixel_to_world(&p, [2.0, 0.0]), [10.0, 20.5]);
        // Yaw pi/2: +u points to +y.
        let q = Pose2::new(0.0, 0.0, PI / 2.0);
        let w = cam.pixel_to_world(&q, [4.0, 1.0]);
        assert!(w[0].abs() < 1e-12 && (w[1] - 1.0).abs() < 1e-12);
        let back = cam.world_to_pixel(&q, w);
        assert!((back[0] - 4.0).abs() < 1e-12 && (back[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn compose_inverse() {
        let a = Pose2::new(1.0, -2.0, 2.9);
        let i = a.compose(&a.inverse());
        assert!(i.x.abs() < 1e-12 && i.y.abs() < 1e-12 && i.yaw.abs() < 1e-12);
    }

    #[test]
    fn camera_rejects_bad_values() {
        assert!(Camera::new(0, 3, 1.0).is_err());
        assert!(Camera::new(3, 3, 0.0).is_err());
        assert!(Camera::new(3, 3, f64::NAN).is_err());
    }
}
