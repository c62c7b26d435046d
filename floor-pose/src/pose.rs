//! Poses on the floor plane and the pixel <-> world mapping of the project's frame convention
//! (docs/ARCHITECTURE.md, "Pixels and the ideal camera").
//!
//! The camera is floor-graph's [`Camera`]: one type for the whole workspace. The pose stage
//! works in the ideal camera (keypoints are rectified before they reach it), so its cameras
//! are [`Camera::ideal`].

pub use floor_graph::{Camera, CameraError, Pose2, wrap_angle};

use crate::{Parameter, PoseError};

impl From<CameraError> for PoseError {
    fn from(e: CameraError) -> Self {
        Self::BadParameter(match e {
            CameraError::EmptyImage => Parameter::ImageSize,
            CameraError::BadScale => Parameter::MetresPerPixel,
            _ => Parameter::Camera,
        })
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
    fn compose_inverse() {
        let a = Pose2::new(1.0, -2.0, 2.9);
        let i = a.compose(&a.inverse());
        assert!(i.x.abs() < 1e-12 && i.y.abs() < 1e-12 && i.yaw.abs() < 1e-12);
    }

    #[test]
    fn camera_errors_name_the_parameter() {
        let e = |c: Camera| PoseError::from(c.validate().unwrap_err());
        assert_eq!(
            e(Camera::ideal(0, 3, 1.0)),
            PoseError::BadParameter(Parameter::ImageSize)
        );
        assert_eq!(
            e(Camera::ideal(3, 3, f64::NAN)),
            PoseError::BadParameter(Parameter::MetresPerPixel)
        );
    }
}
