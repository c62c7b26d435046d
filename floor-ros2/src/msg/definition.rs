//! Message definitions in the `ros2msg` schema encoding, as rosbag2 stores them in a bag.
//!
//! The schema of a topic is the root type's `.msg` text followed, for every type it uses
//! (each once, depth first, each type's dependencies in sorted order), by a line of 80 `=`, a
//! line `MSG: package/Type` and that type's text. The texts here hold the field lines (with
//! the constant defaults of `Quaternion`) without the upstream comments; readers parse fields,
//! and comments carry no meaning.

/// One message type: its name and `.msg` text, and the types its fields use.
#[derive(Debug)]
pub struct Definition {
    /// `package/Type`, as in a `MSG:` line.
    pub name: &'static str,
    /// The field lines, each ending in `\n`.
    pub text: &'static str,
    /// The non-primitive field types.
    pub uses: &'static [&'static Definition],
}

impl Definition {
    /// The name as rosbag2 writes it in a schema or `metadata.yaml`: `package/msg/Type`.
    pub fn ros2_name(&self) -> String {
        match self.name.split_once('/') {
            Some((package, ty)) => format!("{package}/msg/{ty}"),
            None => self.name.to_owned(),
        }
    }

    /// The type's REP-2011 hash (`RIHS01_` and the hex SHA-256 of its type description), as
    /// Iron and later put in a bag's `type_description_hash`; `None` for the types only used
    /// inside others. The values are the ones Python `rosbags` computes for Humble's and
    /// Jazzy's definitions (identical for these types); `scripts/check_bag.py` checks them.
    pub fn type_hash(&self) -> Option<&'static str> {
        TYPE_HASHES
            .iter()
            .find(|(name, _)| *name == self.name)
            .map(|&(_, hash)| hash)
    }

    /// The full schema text: this type, then each type it uses, once, depth first.
    pub fn full_text(&self) -> String {
        fn append(def: &Definition, seen: &mut Vec<&'static str>, out: &mut String) {
            out.push_str(def.text);
            let mut uses: Vec<&Definition> = def.uses.to_vec();
            uses.sort_by_key(|d| d.name);
            for dep in uses {
                if seen.contains(&dep.name) {
                    continue;
                }
                seen.push(dep.name);
                out.push('\n');
                out.push_str(&"=".repeat(80));
                out.push_str("\nMSG: ");
                out.push_str(dep.name);
                out.push('\n');
                append(dep, seen, out);
            }
        }
        let mut out = String::new();
        append(self, &mut Vec::new(), &mut out);
        out
    }
}

const TYPE_HASHES: [(&str, &str); 4] = [
    (
        "geometry_msgs/PoseWithCovarianceStamped",
        "RIHS01_26432f9803e43727d3c8f668d1fdb3c630f548af631e2f4e31382371bfea3b6e",
    ),
    (
        "sensor_msgs/Image",
        "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
    ),
    (
        "tf2_msgs/TFMessage",
        "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    ),
    (
        "nav_msgs/Odometry",
        "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    ),
];

/// `builtin_interfaces/Time`.
pub static TIME: Definition = Definition {
    name: "builtin_interfaces/Time",
    text: "int32 sec\nuint32 nanosec\n",
    uses: &[],
};

/// `std_msgs/Header`.
pub static HEADER: Definition = Definition {
    name: "std_msgs/Header",
    text: "builtin_interfaces/Time stamp\nstring frame_id\n",
    uses: &[&TIME],
};

/// `geometry_msgs/Point`.
pub static POINT: Definition = Definition {
    name: "geometry_msgs/Point",
    text: "float64 x\nfloat64 y\nfloat64 z\n",
    uses: &[],
};

/// `geometry_msgs/Vector3`.
pub static VECTOR3: Definition = Definition {
    name: "geometry_msgs/Vector3",
    text: "float64 x\nfloat64 y\nfloat64 z\n",
    uses: &[],
};

/// `geometry_msgs/Quaternion` (the identity by default).
pub static QUATERNION: Definition = Definition {
    name: "geometry_msgs/Quaternion",
    text: "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    uses: &[],
};

/// `geometry_msgs/Pose`.
pub static POSE: Definition = Definition {
    name: "geometry_msgs/Pose",
    text: "Point position\nQuaternion orientation\n",
    uses: &[&POINT, &QUATERNION],
};

/// `geometry_msgs/PoseWithCovariance`.
pub static POSE_WITH_COVARIANCE: Definition = Definition {
    name: "geometry_msgs/PoseWithCovariance",
    text: "Pose pose\nfloat64[36] covariance\n",
    uses: &[&POSE],
};

/// `geometry_msgs/PoseWithCovarianceStamped`.
pub static POSE_WITH_COVARIANCE_STAMPED: Definition = Definition {
    name: "geometry_msgs/PoseWithCovarianceStamped",
    text: "std_msgs/Header header\nPoseWithCovariance pose\n",
    uses: &[&HEADER, &POSE_WITH_COVARIANCE],
};

/// `geometry_msgs/Transform`.
pub static TRANSFORM: Definition = Definition {
    name: "geometry_msgs/Transform",
    text: "Vector3 translation\nQuaternion rotation\n",
    uses: &[&VECTOR3, &QUATERNION],
};

/// `geometry_msgs/TransformStamped`.
pub static TRANSFORM_STAMPED: Definition = Definition {
    name: "geometry_msgs/TransformStamped",
    text: "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
    uses: &[&HEADER, &TRANSFORM],
};

/// `geometry_msgs/Twist`.
pub static TWIST: Definition = Definition {
    name: "geometry_msgs/Twist",
    text: "Vector3 linear\nVector3 angular\n",
    uses: &[&VECTOR3],
};

/// `geometry_msgs/TwistWithCovariance`.
pub static TWIST_WITH_COVARIANCE: Definition = Definition {
    name: "geometry_msgs/TwistWithCovariance",
    text: "Twist twist\nfloat64[36] covariance\n",
    uses: &[&TWIST],
};

/// `tf2_msgs/TFMessage`.
pub static TF_MESSAGE: Definition = Definition {
    name: "tf2_msgs/TFMessage",
    text: "geometry_msgs/TransformStamped[] transforms\n",
    uses: &[&TRANSFORM_STAMPED],
};

/// `sensor_msgs/Image`.
pub static IMAGE: Definition = Definition {
    name: "sensor_msgs/Image",
    text: "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n\
           uint8 is_bigendian\nuint32 step\nuint8[] data\n",
    uses: &[&HEADER],
};

/// `nav_msgs/Odometry`.
pub static ODOMETRY: Definition = Definition {
    name: "nav_msgs/Odometry",
    text: "std_msgs/Header header\nstring child_frame_id\n\
           geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    uses: &[&HEADER, &POSE_WITH_COVARIANCE, &TWIST_WITH_COVARIANCE],
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_text_lists_each_dependency_once_depth_first() {
        let sep = "=".repeat(80);
        let expected = format!(
            "std_msgs/Header header\nPoseWithCovariance pose\n\
             \n{sep}\nMSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n\
             \n{sep}\nMSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n\
             \n{sep}\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n\
             \n{sep}\nMSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n\
             \n{sep}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
             \n{sep}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
        );
        assert_eq!(POSE_WITH_COVARIANCE_STAMPED.full_text(), expected);
        assert_eq!(
            POSE_WITH_COVARIANCE_STAMPED.ros2_name(),
            "geometry_msgs/msg/PoseWithCovarianceStamped"
        );
        // Odometry reaches Quaternion through two paths and Vector3 through Twist only.
        let odom = ODOMETRY.full_text();
        assert_eq!(odom.matches("MSG: geometry_msgs/Quaternion").count(), 1);
        assert_eq!(odom.matches("MSG: ").count(), 9);
    }
}
