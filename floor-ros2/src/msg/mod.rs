//! The ROS 2 messages floor-loc speaks, with their CDR encoding.
//!
//! Each type mirrors its `.msg` definition field for field (names in snake case, as the
//! generated code has them). [`Message::to_cdr`] gives the bytes a ROS 2 publisher sends (and
//! rosbag2 stores); [`Message::from_cdr`] reads them back and refuses malformed input with a
//! [`CdrError`] naming the field.

pub mod definition;

use crate::cdr::{CdrError, CdrReader, CdrWriter};
pub use definition::Definition;

/// A ROS 2 message type with its CDR encoding.
pub trait Message: Sized {
    /// The type's definition (name, `.msg` text, the types it uses).
    const DEFINITION: &'static Definition;

    /// Writes the fields (no header).
    fn write_fields(&self, w: &mut CdrWriter);

    /// Reads the fields (no header).
    ///
    /// # Errors
    /// Whatever field fails to read.
    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;

    /// The serialized message: the `CDR_LE` header, then the fields.
    fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write_fields(&mut w);
        w.into_bytes()
    }

    /// Reads a whole serialized message.
    ///
    /// # Errors
    /// [`CdrError`] for a bad header, a field that does not fit or is invalid, or more than
    /// 3 bytes after the message.
    fn from_cdr(bytes: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(bytes)?;
        let m = Self::read_fields(&mut r)?;
        r.finish()?;
        Ok(m)
    }
}

/// `builtin_interfaces/Time`: seconds and nanoseconds since the epoch (or of the sim clock).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, `0..1_000_000_000`.
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the epoch, or `None` where `sec` leaves `i32`
    /// (before 1901 or after January 2038).
    pub fn from_nanos(ns: i64) -> Option<Self> {
        let sec = i32::try_from(ns.div_euclid(1_000_000_000)).ok()?;
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Some(Self { sec, nanosec })
    }

    /// Nanoseconds since the epoch.
    pub fn to_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    fn write(&self, w: &mut CdrWriter) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }

    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, CdrError> {
        Ok(Self {
            sec: r.i32(field)?,
            nanosec: r.u32(field)?,
        })
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Header {
    /// Acquisition time of the data.
    pub stamp: Time,
    /// The frame the data is expressed in.
    pub frame_id: String,
}

impl Header {
    fn write(&self, w: &mut CdrWriter) {
        self.stamp.write(w);
        w.string(&self.frame_id);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            stamp: Time::read(r, "header.stamp")?,
            frame_id: r.string("header.frame_id")?,
        })
    }
}

/// `geometry_msgs/Point` (also the layout of `geometry_msgs/Vector3`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Point {
    /// Metres.
    pub x: f64,
    /// Metres.
    pub y: f64,
    /// Metres.
    pub z: f64,
}

/// `geometry_msgs/Vector3`.
pub type Vector3 = Point;

impl Point {
    fn write(&self, w: &mut CdrWriter) {
        w.f64_array(&[self.x, self.y, self.z]);
    }

    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, CdrError> {
        let [x, y, z] = r.f64_array(field)?;
        Ok(Self { x, y, z })
    }
}

/// `geometry_msgs/Quaternion`, `(x, y, z, w)`; the default is the identity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    /// `x`.
    pub x: f64,
    /// `y`.
    pub y: f64,
    /// `z`.
    pub z: f64,
    /// `w`.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Quaternion {
    /// No rotation.
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// The rotation by `yaw` radians about `+z`: `(0, 0, sin(yaw/2), cos(yaw/2))`.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (yaw / 2.0).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// The yaw (rotation about `+z`, in `(-pi, pi]`) of this rotation, for any unit or
    /// non-unit quaternion: the heading of the rotated `+x` axis projected on the floor.
    /// `None` for a zero or non-finite quaternion.
    pub fn yaw(&self) -> Option<f64> {
        let Self { x, y, z, w } = *self;
        let n2 = x * x + y * y + z * z + w * w;
        if !(n2.is_finite() && n2 > 0.0) {
            return None;
        }
        Some((2.0 * (w * z + x * y)).atan2(n2 - 2.0 * (y * y + z * z)))
    }

    fn write(&self, w: &mut CdrWriter) {
        w.f64_array(&[self.x, self.y, self.z, self.w]);
    }

    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, CdrError> {
        let [x, y, z, w] = r.f64_array(field)?;
        Ok(Self { x, y, z, w })
    }
}

/// `geometry_msgs/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Position, metres.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    fn write(&self, w: &mut CdrWriter) {
        self.position.write(w);
        self.orientation.write(w);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            position: Point::read(r, "pose.position")?,
            orientation: Quaternion::read(r, "pose.orientation")?,
        })
    }
}

/// `geometry_msgs/PoseWithCovariance`: the covariance is row-major 6x6 over
/// `(x, y, z, rotation about x, about y, about z)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6x6, square metres and square radians.
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

impl PoseWithCovariance {
    fn write(&self, w: &mut CdrWriter) {
        self.pose.write(w);
        w.f64_array(&self.covariance);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            pose: Pose::read(r)?,
            covariance: r.f64_array("pose.covariance")?,
        })
    }
}

/// `geometry_msgs/PoseWithCovarianceStamped`: what floor-loc publishes on `/floor/pose`, and
/// what rviz sends on `/initialpose`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PoseWithCovarianceStamped {
    /// Stamp and frame (`map`).
    pub header: Header,
    /// Pose and covariance.
    pub pose: PoseWithCovariance,
}

impl Message for PoseWithCovarianceStamped {
    const DEFINITION: &'static Definition = &definition::POSE_WITH_COVARIANCE_STAMPED;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write(w);
        self.pose.write(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            pose: PoseWithCovariance::read(r)?,
        })
    }
}

/// `geometry_msgs/Transform`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Transform {
    /// Metres.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

impl Transform {
    fn write(&self, w: &mut CdrWriter) {
        self.translation.write(w);
        self.rotation.write(w);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            translation: Point::read(r, "transform.translation")?,
            rotation: Quaternion::read(r, "transform.rotation")?,
        })
    }
}

/// `geometry_msgs/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Child in parent.
    pub transform: Transform,
}

impl Message for TransformStamped {
    const DEFINITION: &'static Definition = &definition::TRANSFORM_STAMPED;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.string(&self.child_frame_id);
        self.transform.write(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            child_frame_id: r.string("child_frame_id")?,
            transform: Transform::read(r)?,
        })
    }
}

/// `tf2_msgs/TFMessage`: what `/tf` carries.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// The fewest bytes one `TransformStamped` can take, whatever its alignment: the stamp (8),
/// two string lengths with no bytes (the reader takes a length of 0 as ""), 7 `f64` (56).
const MIN_TRANSFORM_STAMPED_LEN: usize = 8 + 4 + 4 + 56;

impl Message for TfMessage {
    const DEFINITION: &'static Definition = &definition::TF_MESSAGE;

    fn write_fields(&self, w: &mut CdrWriter) {
        w.sequence_len(self.transforms.len());
        for t in &self.transforms {
            t.write_fields(w);
        }
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let n = r.sequence_len("transforms", MIN_TRANSFORM_STAMPED_LEN)?;
        let mut transforms = Vec::with_capacity(n);
        for _ in 0..n {
            transforms.push(TransformStamped::read_fields(r)?);
        }
        Ok(Self { transforms })
    }
}

/// `sensor_msgs/Image`: `height` rows of `step` bytes in `data`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Image {
    /// Acquisition time and the camera's optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel layout, e.g. `mono8`, `mono16`, `bgr8`, `rgb8`.
    pub encoding: String,
    /// 1 if multi-byte samples are big-endian.
    pub is_bigendian: u8,
    /// Bytes per row (at least `width` times the bytes per pixel).
    pub step: u32,
    /// `step * height` bytes.
    pub data: Vec<u8>,
}

impl Message for Image {
    const DEFINITION: &'static Definition = &definition::IMAGE;

    fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::with_capacity(self.data.len() + self.encoding.len() + 64);
        self.write_fields(&mut w);
        w.into_bytes()
    }

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.u8(self.is_bigendian);
        w.u32(self.step);
        w.bytes(&self.data);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            encoding: r.string("encoding")?,
            is_bigendian: r.u8("is_bigendian")?,
            step: r.u32("step")?,
            data: r.bytes("data")?.to_vec(),
        })
    }
}

/// `geometry_msgs/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Metres per second.
    pub linear: Vector3,
    /// Radians per second.
    pub angular: Vector3,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Row-major 6x6.
    pub covariance: [f64; 36],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; 36],
        }
    }
}

impl TwistWithCovariance {
    fn write(&self, w: &mut CdrWriter) {
        self.twist.linear.write(w);
        self.twist.angular.write(w);
        w.f64_array(&self.covariance);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            twist: Twist {
                linear: Point::read(r, "twist.twist.linear")?,
                angular: Point::read(r, "twist.twist.angular")?,
            },
            covariance: r.f64_array("twist.covariance")?,
        })
    }
}

/// `nav_msgs/Odometry`: the pose of `child_frame_id` (`base_link`) in `header.frame_id`
/// (`odom`), and its twist in `child_frame_id`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Odometry {
    /// Stamp and the odometry frame.
    pub header: Header,
    /// The robot's frame.
    pub child_frame_id: String,
    /// `base_link` in `odom`.
    pub pose: PoseWithCovariance,
    /// Velocity in `base_link`.
    pub twist: TwistWithCovariance,
}

impl Message for Odometry {
    const DEFINITION: &'static Definition = &definition::ODOMETRY;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.string(&self.child_frame_id);
        self.pose.write(w);
        self.twist.write(w);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            child_frame_id: r.string("child_frame_id")?,
            pose: PoseWithCovariance::read(r)?,
            twist: TwistWithCovariance::read(r)?,
        })
    }
}

#[cfg(test)]
mod tests;
