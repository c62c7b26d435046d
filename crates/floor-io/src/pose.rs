//! Planar poses and the camera model of DESIGN.md.
pub use floor_graph::{Pose2, wrap_angle};
/// The camera of a dataset: image size and scale on the floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Metres on the floor per pixel.
    pub meters_per_pixel: f64,
}

impl CameraModel {
    /// The paper's camera: 808 x 608 px at 0.135 mm per pixel.
    pub const PAPER: Self = Self {
        width: 808,
        height: 608,
        meters_per_pixel: 0.135e-3,
    };

    /// Half the paper's resolution over the same footprint: 404 x 304 px at 0.27 mm per pixel.
    pub const HALF: Self = Self {
        width: 404,
        height: 304,
        meters_per_pixel: 0.27e-3,
    };

    /// The image centre `((W-1)/2, (H-1)/2)`, pixels.
    pub fn centre(&self) -> [f64; 2] {
        [
            (f64::from(self.width) - 1.0) / 2.0,
            (f64::from(self.height) - 1.0) / 2.0,
        ]
    }

    /// The footprint on the floor, `(width, height)` in metres.
    pub fn footprint(&self) -> [f64; 2] {
        [
            f64::from(self.width) * self.meters_per_pixel,
            f64::from(self.height) * self.meters_per_pixel,
        ]
    }

    /// Where pixel `(u, v)` lies on the floor for a camera at `pose`:
    /// `p = t + R(yaw) * s * [u - c_u, -(v - c_v)]^T`.
    pub fn pixel_to_floor(&self, pose: &Pose2, u: f64, v: f64) -> [f64; 2] {
        let [cu, cv] = self.centre();
        let s = self.meters_per_pixel;
        pose.transform_point([s * (u - cu), -s * (v - cv)])
    }

    /// The pixel `(u, v)` that sees floor point `p` from a camera at `pose` (inverse of
    /// [`pixel_to_floor`](Self::pixel_to_floor)).
    pub fn floor_to_pixel(&self, pose: &Pose2, p: [f64; 2]) -> [f64; 2] {
        let [cu, cv] = self.centre();
        let s = self.meters_per_pixel;
        let q = pose.inverse().transform_point(p);
        [cu + q[0] / s, cv - q[1] / s]
    }

    /// Checks that the sizes are positive and the scale is finite and positive.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`](crate::Error::InvalidArgument) naming the bad field.
    pub fn validate(&self) -> Result<(), crate::Error> {
        if self.width == 0 || self.height == 0 {
            return Err(crate::Error::invalid(
                "camera width and height must be at least 1 px",
            ));
        }
        if !(self.meters_per_pixel.is_finite() && self.meters_per_pixel > 0.0) {
            return Err(crate::Error::invalid(
                "camera meters_per_pixel must be finite and > 0",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(PI), -PI);
        assert!((wrap_angle(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
    }

    #[test]
    fn compose_inverse_is_identity() {
        let p = Pose2::new(0.3, -1.2, 2.9);
        let q = p.compose(&p.inverse());
        assert!(q.x.abs() < 1e-12 && q.y.abs() < 1e-12 && q.yaw.abs() < 1e-12);
    }

    #[test]
    fn pixel_convention_matches_design() {
        let cam = CameraModel {
            width: 5,
            height: 3,
            meters_per_pixel: 0.001,
        };
        // Yaw 0: +u is +x, +v is -y; the centre pixel (2, 1) is at the pose.
        let pose = Pose2::new(1.0, 2.0, 0.0);
        assert_eq!(cam.pixel_to_floor(&pose, 2.0, 1.0), [1.0, 2.0]);
        let p = cam.pixel_to_floor(&pose, 4.0, 2.0);
        assert!((p[0] - 1.002).abs() < 1e-12 && (p[1] - 1.999).abs() < 1e-12);
        // Yaw 90 degrees: +u points to +y.
        let pose = Pose2::new(0.0, 0.0, PI / 2.0);
        let p = cam.pixel_to_floor(&pose, 3.0, 1.0);
        assert!(p[0].abs() < 1e-12 && (p[1] - 0.001).abs() < 1e-12);
        let back = cam.floor_to_pixel(&pose, p);
        assert!((back[0] - 3.0).abs() < 1e-9 && (back[1] - 1.0).abs() < 1e-9);
    }
}
