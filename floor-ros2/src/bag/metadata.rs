//! `metadata.yaml`, as rosbag2 writes it beside the storage file, in the bag-format version
//! both Humble and Jazzy read.
//!
//! Version 8 is the newest whose `offered_qos_profiles` is a YAML document inside a string
//! with the policies as integers: Humble (which writes version 5) reads that field as a
//! string and ignores the fields it does not know, Jazzy and later read version 8 as they
//! read their own older bags. Version 9 (Jazzy's own) makes the profiles a YAML list with
//! policy names, which Humble cannot parse.

use std::fmt::Write as _;

/// The bag-format version written.
pub const VERSION: u32 = 8;

/// The QoS a recorder stores for a reliable, volatile publisher: history `3` (unknown:
/// discovery does not carry it) with depth 0, reliability `1` (reliable), durability `2`
/// (volatile), liveliness `1` (automatic), and no deadline, lifespan or lease (rmw's
/// "infinite", 9223372036 s 854775807 ns).
pub const OFFERED_QOS_RELIABLE_VOLATILE: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  \
     durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    \
     sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    \
     sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false";

/// One topic's line in the metadata.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    /// `/floor/pose`.
    pub name: String,
    /// `geometry_msgs/msg/PoseWithCovarianceStamped`.
    pub type_name: String,
    /// `RIHS01_...`, or empty.
    pub type_hash: String,
    /// Messages written.
    pub message_count: u64,
}

/// What `metadata.yaml` says about one bag of one storage file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagInfo {
    /// The storage file's name, relative to the bag folder.
    pub file_name: String,
    /// Earliest log time, nanoseconds (0 without messages).
    pub start_ns: u64,
    /// Latest minus earliest log time, nanoseconds.
    pub duration_ns: u64,
    /// Messages in all.
    pub message_count: u64,
    /// The topics, in the order they were first written.
    pub topics: Vec<TopicInfo>,
}

/// A YAML double-quoted scalar.
fn quoted(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04x}", u32::from(c));
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

impl BagInfo {
    /// The bag information block (the mapping under `rosbag2_bagfile_information`, as
    /// rosbag2 also stores it in the MCAP file's `rosbag2` metadata record), indented by
    /// `indent` spaces.
    pub fn to_yaml(&self, indent: usize) -> String {
        let p = " ".repeat(indent);
        let mut y = String::new();
        let mut line = |depth: usize, text: &str| {
            y.push_str(&p);
            y.push_str(&"  ".repeat(depth));
            y.push_str(text);
            y.push('\n');
        };
        line(0, &format!("version: {VERSION}"));
        line(0, "storage_identifier: mcap");
        line(0, "duration:");
        line(1, &format!("nanoseconds: {}", self.duration_ns));
        line(0, "starting_time:");
        line(1, &format!("nanoseconds_since_epoch: {}", self.start_ns));
        line(0, &format!("message_count: {}", self.message_count));
        if self.topics.is_empty() {
            line(0, "topics_with_message_count: []");
        } else {
            line(0, "topics_with_message_count:");
        }
        for t in &self.topics {
            line(1, "- topic_metadata:");
            line(3, &format!("name: {}", quoted(&t.name)));
            line(3, &format!("type: {}", quoted(&t.type_name)));
            line(3, "serialization_format: cdr");
            line(
                3,
                &format!(
                    "offered_qos_profiles: {}",
                    quoted(OFFERED_QOS_RELIABLE_VOLATILE)
                ),
            );
            line(
                3,
                &format!("type_description_hash: {}", quoted(&t.type_hash)),
            );
            line(2, &format!("message_count: {}", t.message_count));
        }
        line(0, "compression_format: \"\"");
        line(0, "compression_mode: \"\"");
        line(0, "relative_file_paths:");
        line(1, &format!("- {}", quoted(&self.file_name)));
        line(0, "files:");
        line(1, &format!("- path: {}", quoted(&self.file_name)));
        line(2, "starting_time:");
        line(3, &format!("nanoseconds_since_epoch: {}", self.start_ns));
        line(2, "duration:");
        line(3, &format!("nanoseconds: {}", self.duration_ns));
        line(2, &format!("message_count: {}", self.message_count));
        line(0, "custom_data: ~");
        line(0, "ros_distro: \"\"");
        y
    }

    /// The whole `metadata.yaml`.
    pub fn metadata_yaml(&self) -> String {
        format!("rosbag2_bagfile_information:\n{}", self.to_yaml(2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_matches_rosbag2() {
        let info = BagInfo {
            file_name: "run_0.mcap".into(),
            start_ns: 1_000,
            duration_ns: 500,
            message_count: 3,
            topics: vec![TopicInfo {
                name: "/floor/pose".into(),
                type_name: "geometry_msgs/msg/PoseWithCovarianceStamped".into(),
                type_hash: "RIHS01_ab".into(),
                message_count: 3,
            }],
        };
        let y = info.metadata_yaml();
        let expected_head = "rosbag2_bagfile_information:\n  version: 8\n  \
             storage_identifier: mcap\n  duration:\n    nanoseconds: 500\n  starting_time:\n    \
             nanoseconds_since_epoch: 1000\n  message_count: 3\n  topics_with_message_count:\n    \
             - topic_metadata:\n        name: \"/floor/pose\"\n        \
             type: \"geometry_msgs/msg/PoseWithCovarianceStamped\"\n        \
             serialization_format: cdr\n        \
             offered_qos_profiles: \"- history: 3\\n  depth: 0\\n  reliability: 1\\n";
        assert!(y.starts_with(expected_head), "{y}");
        assert!(
            y.contains("        type_description_hash: \"RIHS01_ab\"\n      message_count: 3\n")
        );
        assert!(y.ends_with("  custom_data: ~\n  ros_distro: \"\"\n"));
        assert_eq!(quoted("a\"b\\c\n\u{1}"), "\"a\\\"b\\\\c\\n\\u0001\"");
    }
}
