//! floor-loc's planar fixes as ROS messages (REP-103 units, REP-105 frames), and back.
//!
//! A fix is `base_link` in `map`: `(x, y)` in metres, yaw in radians counter-clockwise from
//! `+x`, and the 3x3 covariance of `(x, y, yaw)`. As a `PoseWithCovarianceStamped` it has
//! `frame_id = "map"`, `z = 0`, the quaternion of a rotation about `+z`, and the 6x6
//! covariance over `(x, y, z, roll, pitch, yaw)` with the planar block at rows and columns
//! 0, 1, 5 and [`UNMEASURED_VARIANCE`] on the diagonal for z, roll and pitch.

use core::fmt;

use floor_graph::Pose2;

use crate::msg::{
    Header, Odometry, Point, Pose, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion,
    TfMessage, Time, Transform, TransformStamped,
};

/// REP-105's world-fixed frame, the frame of every fix.
pub const MAP_FRAME: &str = "map";
/// REP-105's odometry frame, used when an `Odometry` message leaves its frame empty.
pub const ODOM_FRAME: &str = "odom";
/// REP-105's robot frame.
pub const BASE_FRAME: &str = "base_link";

/// The variance written for the axes a floor camera does not measure (z, roll, pitch), in
/// square metres or square radians: 1e6, a standard deviation of 1000 m or rad, which any
/// filter that fuses the axis treats as no information. robot_localization ignores these
/// axes anyway once its `pose0_config` leaves them false (or with `two_d_mode`); AMCL, which
/// also measures only x, y and yaw, leaves them 0, which a consumer that fuses them would take
/// as perfect knowledge.
pub const UNMEASURED_VARIANCE: f64 = 1e6;

/// The indices of `x`, `y`, `yaw` in a ROS 6x6 pose covariance.
pub const PLANAR_AXES: [usize; 3] = [0, 1, 5];

/// Why a message or a fix cannot be converted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConvertError {
    /// A pose or covariance field is NaN or infinite.
    NonFinite {
        /// Which field.
        field: &'static str,
    },
    /// A quaternion is zero or non-finite, so it has no yaw.
    BadQuaternion {
        /// Which field.
        field: &'static str,
    },
}

impl fmt::Display for ConvertError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite { field } => write!(f, "`{field}` is not finite"),
            Self::BadQuaternion { field } => {
                write!(f, "`{field}` is a zero or non-finite quaternion")
            }
        }
    }
}

impl core::error::Error for ConvertError {}

/// The 6x6 row-major covariance of a planar `(x, y, yaw)` covariance: the 3x3 block at
/// [`PLANAR_AXES`], `unmeasured` on the z, roll and pitch diagonal, zero elsewhere.
pub fn covariance_6x6(planar: &[[f64; 3]; 3], unmeasured: f64) -> [f64; 36] {
    let mut out = [0.0; 36];
    for (i, &r) in PLANAR_AXES.iter().enumerate() {
        for (j, &c) in PLANAR_AXES.iter().enumerate() {
            out[r * 6 + c] = planar[i][j];
        }
    }
    for axis in [2, 3, 4] {
        out[axis * 7] = unmeasured;
    }
    out
}

/// The planar block of a 6x6 row-major covariance.
pub fn covariance_3x3(full: &[f64; 36]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for (i, &r) in PLANAR_AXES.iter().enumerate() {
        for (j, &c) in PLANAR_AXES.iter().enumerate() {
            out[i][j] = full[r * 6 + c];
        }
    }
    out
}

/// A fix of `base_link` in `map` as the message floor-loc publishes on `/floor/pose`.
///
/// # Errors
/// [`ConvertError::NonFinite`] if the pose or the covariance holds NaN or infinity: a
/// failed fix is not published.
pub fn fix_to_pose_msg(
    stamp: Time,
    pose: &Pose2,
    covariance: &[[f64; 3]; 3],
) -> Result<PoseWithCovarianceStamped, ConvertError> {
    if !pose.is_finite() {
        return Err(ConvertError::NonFinite { field: "pose" });
    }
    if !covariance.iter().flatten().all(|v| v.is_finite()) {
        return Err(ConvertError::NonFinite {
            field: "covariance",
        });
    }
    Ok(PoseWithCovarianceStamped {
        header: Header {
            stamp,
            frame_id: MAP_FRAME.to_owned(),
        },
        pose: PoseWithCovariance {
            pose: planar_to_pose(pose),
            covariance: covariance_6x6(covariance, UNMEASURED_VARIANCE),
        },
    })
}

/// `(x, y, 0)` and the rotation by `yaw` about `+z`.
pub fn planar_to_pose(pose: &Pose2) -> Pose {
    Pose {
        position: Point {
            x: pose.x,
            y: pose.y,
            z: 0.0,
        },
        orientation: Quaternion::from_yaw(pose.yaw),
    }
}

/// The floor-plane part of a 3D pose: `(x, y)` and the yaw of the orientation (z, roll and
/// pitch are dropped).
///
/// # Errors
/// [`ConvertError::NonFinite`] for a non-finite position, [`ConvertError::BadQuaternion`]
/// for a quaternion without a yaw.
pub fn pose_to_planar(pose: &Pose, field: &'static str) -> Result<Pose2, ConvertError> {
    let Point { x, y, .. } = pose.position;
    if !(x.is_finite() && y.is_finite()) {
        return Err(ConvertError::NonFinite { field });
    }
    let yaw = pose
        .orientation
        .yaw()
        .ok_or(ConvertError::BadQuaternion { field })?;
    Ok(Pose2::new(x, y, yaw))
}

/// A planar pose with its frame and stamp, read from a `PoseWithCovarianceStamped` (such as
/// rviz's `/initialpose`).
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarPose {
    /// The message's stamp.
    pub stamp: Time,
    /// The message's frame (rviz sends its fixed frame, normally `map`).
    pub frame_id: String,
    /// `(x, y, yaw)`.
    pub pose: Pose2,
    /// The covariance of `(x, y, yaw)`.
    pub covariance: [[f64; 3]; 3],
}

/// Reads a planar pose from a `PoseWithCovarianceStamped`.
///
/// # Errors
/// As [`pose_to_planar`].
pub fn pose_msg_to_planar(msg: &PoseWithCovarianceStamped) -> Result<PlanarPose, ConvertError> {
    Ok(PlanarPose {
        stamp: msg.header.stamp,
        frame_id: msg.header.frame_id.clone(),
        pose: pose_to_planar(&msg.pose.pose, "pose.pose")?,
        covariance: covariance_3x3(&msg.pose.covariance),
    })
}

/// `T_map_odom = T_map_base * T_odom_base^-1`: the transform a localizer publishes so that
/// `map -> odom -> base_link` puts the robot where the fix says, both poses taken at the
/// same instant (SE(2)).
pub fn map_to_odom(map_base: &Pose2, odom_base: &Pose2) -> Pose2 {
    map_base.compose(&odom_base.inverse())
}

/// The `/tf` message for a fix of `base_link` in `map` at `stamp`, given the odometry at the
/// same instant: one `map -> odom` transform, `odom` being the odometry's frame (or
/// [`ODOM_FRAME`] if it is empty). Interpolating odometry to the fix's stamp is the caller's
/// part.
///
/// # Errors
/// [`ConvertError::NonFinite`] for a non-finite fix or odometry position,
/// [`ConvertError::BadQuaternion`] for an odometry orientation without a yaw.
pub fn map_odom_tf(
    stamp: Time,
    map_base: &Pose2,
    odometry: &Odometry,
) -> Result<TfMessage, ConvertError> {
    if !map_base.is_finite() {
        return Err(ConvertError::NonFinite { field: "pose" });
    }
    let odom_base = pose_to_planar(&odometry.pose.pose, "odometry.pose.pose")?;
    let t = map_to_odom(map_base, &odom_base);
    let odom_frame = if odometry.header.frame_id.is_empty() {
        ODOM_FRAME
    } else {
        &odometry.header.frame_id
    };
    let pose = planar_to_pose(&t);
    Ok(TfMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp,
                frame_id: MAP_FRAME.to_owned(),
            },
            child_frame_id: odom_frame.to_owned(),
            transform: Transform {
                translation: pose.position,
                rotation: pose.orientation,
            },
        }],
    })
}

/// The odometry pose at `stamp_ns` between two odometry poses (`(stamp_ns, pose)`, `a` not
/// after `b`): position linear in time, yaw along the shorter arc. For giving
/// [`map_odom_tf`] the odometry at a fix's stamp when odometry runs at another rate.
/// `None` if `stamp_ns` is outside `[a, b]` (no extrapolation) or the poses are not finite.
pub fn interpolate_pose(a: (i64, &Pose2), b: (i64, &Pose2), stamp_ns: i64) -> Option<Pose2> {
    let ((ta, pa), (tb, pb)) = (a, b);
    if !(ta <= stamp_ns && stamp_ns <= tb && pa.is_finite() && pb.is_finite()) {
        return None;
    }
    if ta == tb {
        return Some(*pa);
    }
    // i128: the difference of two i64 stamps does not overflow.
    let f =
        (i128::from(stamp_ns) - i128::from(ta)) as f64 / (i128::from(tb) - i128::from(ta)) as f64;
    let dyaw = floor_graph::wrap_angle(pb.yaw - pa.yaw);
    Some(Pose2::new(
        pa.x + f * (pb.x - pa.x),
        pa.y + f * (pb.y - pa.y),
        pa.yaw + f * dyaw,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_takes_the_short_way_round() {
        let a = Pose2::new(0.0, 0.0, 3.0);
        let b = Pose2::new(2.0, -4.0, -3.0); // 0.28 rad further, across the wrap
        let m = interpolate_pose((10, &a), (20, &b), 15).unwrap();
        assert!((m.x - 1.0).abs() < 1e-15 && (m.y + 2.0).abs() < 1e-15);
        let expected = floor_graph::wrap_angle(3.0 + (2.0 * core::f64::consts::PI - 6.0) / 2.0);
        assert!((m.yaw - expected).abs() < 1e-12, "{}", m.yaw);
        assert_eq!(interpolate_pose((10, &a), (20, &b), 10), Some(a));
        assert_eq!(interpolate_pose((10, &a), (20, &b), 21), None);
        assert_eq!(interpolate_pose((10, &a), (10, &a), 10), Some(a));
        assert_eq!(
            interpolate_pose((i64::MIN, &a), (i64::MAX, &b), 0).map(|p| p.x),
            Some(1.0)
        );
    }

    #[test]
    fn covariance_lands_at_x_y_yaw() {
        let c = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]];
        let full = covariance_6x6(&c, UNMEASURED_VARIANCE);
        #[rustfmt::skip]
        let expected = [
            1.0, 2.0, 0.0, 0.0, 0.0, 3.0,
            4.0, 5.0, 0.0, 0.0, 0.0, 6.0,
            0.0, 0.0, 1e6, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 1e6, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 1e6, 0.0,
            7.0, 8.0, 0.0, 0.0, 0.0, 9.0,
        ];
        assert_eq!(full, expected);
        assert_eq!(covariance_3x3(&full), c);
    }

    #[test]
    fn fix_message_follows_rep_103_105() {
        let cov = [[1e-8, 0.0, 0.0], [0.0, 2e-8, 0.0], [0.0, 0.0, 1e-6]];
        let m = fix_to_pose_msg(
            Time { sec: 5, nanosec: 6 },
            &Pose2::new(1.0, 2.0, core::f64::consts::FRAC_PI_2),
            &cov,
        )
        .unwrap();
        assert_eq!(m.header.frame_id, "map");
        assert_eq!(m.pose.pose.position.z, 0.0);
        let q = m.pose.pose.orientation;
        let h = core::f64::consts::FRAC_1_SQRT_2;
        assert!(q.x == 0.0 && q.y == 0.0 && (q.z - h).abs() < 1e-15 && (q.w - h).abs() < 1e-15);
        assert_eq!(m.pose.covariance[0], 1e-8);
        assert_eq!(m.pose.covariance[7], 2e-8);
        assert_eq!(m.pose.covariance[35], 1e-6);
        let back = pose_msg_to_planar(&m).unwrap();
        assert_eq!(back.covariance, cov);
        assert!((back.pose.yaw - core::f64::consts::FRAC_PI_2).abs() < 1e-15);

        let nan = Pose2::new(f64::NAN, 0.0, 0.0);
        assert_eq!(
            fix_to_pose_msg(Time::default(), &nan, &cov),
            Err(ConvertError::NonFinite { field: "pose" })
        );
        let mut bad = cov;
        bad[2][2] = f64::INFINITY;
        assert!(fix_to_pose_msg(Time::default(), &Pose2::IDENTITY, &bad).is_err());
    }

    #[test]
    fn map_odom_puts_base_link_where_the_fix_says() {
        let map_base = Pose2::new(3.0, -1.0, 2.5);
        let odom_base = Pose2::new(0.4, 0.7, -0.9);
        let odometry = Odometry {
            header: Header {
                stamp: Time { sec: 1, nanosec: 0 },
                frame_id: String::new(),
            },
            child_frame_id: BASE_FRAME.into(),
            pose: PoseWithCovariance {
                pose: planar_to_pose(&odom_base),
                covariance: [0.0; 36],
            },
            ..Odometry::default()
        };
        let tf = map_odom_tf(Time { sec: 1, nanosec: 0 }, &map_base, &odometry).unwrap();
        let [t] = tf.transforms.as_slice() else {
            panic!("one transform")
        };
        assert_eq!(t.header.frame_id, "map");
        assert_eq!(t.child_frame_id, "odom");
        let map_odom = pose_to_planar(
            &Pose {
                position: t.transform.translation,
                orientation: t.transform.rotation,
            },
            "tf",
        )
        .unwrap();
        // map -> odom -> base_link must be the fix.
        let chained = map_odom.compose(&odom_base);
        assert!((chained.x - map_base.x).abs() < 1e-12);
        assert!((chained.y - map_base.y).abs() < 1e-12);
        assert!((chained.yaw - map_base.yaw).abs() < 1e-12);

        let mut bad = odometry;
        bad.pose.pose.orientation = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert_eq!(
            map_odom_tf(Time::default(), &map_base, &bad),
            Err(ConvertError::BadQuaternion {
                field: "odometry.pose.pose"
            })
        );
    }
}
