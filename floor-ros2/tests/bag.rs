//! Bags written by `BagWriter`, read back with the MCAP reader and our decoders.

use std::path::PathBuf;

use floor_graph::Pose2;
use floor_ros2::bag::{self, BagError, BagWriter, IMAGE_TOPIC, POSE_TOPIC, TF_TOPIC};
use floor_ros2::convert::{self, pose_msg_to_planar};
use floor_ros2::msg::{
    Header, Image, Odometry, PoseWithCovariance, PoseWithCovarianceStamped, TfMessage, Time,
};

/// A fresh folder under the system temp dir, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("floor-ros2-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const T0: i64 = 1_700_000_000_000_000_000;

#[test]
fn a_bag_reads_back_with_every_message() {
    let dir = Scratch::new("roundtrip");
    let path = dir.0.join("run");
    let mut w = BagWriter::create(&path).unwrap();
    let cov = [[1e-8, 2e-9, 0.0], [2e-9, 3e-8, 0.0], [0.0, 0.0, 4e-6]];
    let mut poses = Vec::new();
    for i in 0..50i64 {
        let stamp = T0 + i * 16_666_667;
        let pose = Pose2::new(0.01 * i as f64, -0.002 * i as f64, 0.05 * i as f64);
        let grey =
            image::GrayImage::from_fn(8, 6, |x, y| image::Luma([(x * 30 + y + i as u32) as u8]));
        w.write_grey(stamp, "floor_camera", &grey).unwrap();
        w.write_pose(stamp, &pose, &cov).unwrap();
        let odom = Odometry {
            header: Header {
                stamp: Time::from_nanos(stamp).unwrap(),
                frame_id: "odom".into(),
            },
            child_frame_id: "base_link".into(),
            pose: PoseWithCovariance {
                pose: convert::planar_to_pose(&Pose2::new(0.009 * i as f64, 0.0, 0.049 * i as f64)),
                covariance: [0.0; 36],
            },
            ..Odometry::default()
        };
        w.write_map_odom(stamp, &pose, &odom).unwrap();
        poses.push((stamp, pose));
    }
    // Nothing under the final name until finish.
    assert!(!path.exists());
    let info = w.finish().unwrap();
    assert_eq!(info.message_count, 150);
    assert_eq!(info.duration_ns, 49 * 16_666_667);
    assert!(path.join("metadata.yaml").is_file());
    assert!(path.join("run_0.mcap").is_file());
    assert_eq!(
        std::fs::read_dir(&dir.0).unwrap().count(),
        1,
        "no temporary left"
    );

    let yaml = std::fs::read_to_string(path.join("metadata.yaml")).unwrap();
    assert!(yaml.contains("  message_count: 150\n"));
    assert!(yaml.contains("name: \"/floor/pose\""));
    assert!(yaml.contains("type: \"sensor_msgs/msg/Image\""));
    assert!(yaml.contains("- \"run_0.mcap\""));

    // The summary is there, so readers can seek: statistics, chunk indexes, channels.
    let bytes = std::fs::read(path.join("run_0.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary section");
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 150);
    assert_eq!(stats.channel_count, 3);
    assert!(!summary.chunk_indexes.is_empty());
    assert_eq!(summary.metadata_indexes.len(), 1);
    assert_eq!(summary.metadata_indexes[0].name, "rosbag2");
    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    assert!(matches!(header, mcap::records::Record::Header(h) if h.profile == "ros2"));
    for ch in summary.channels.values() {
        assert_eq!(ch.message_encoding, "cdr");
        assert!(ch.metadata["offered_qos_profiles"].starts_with("- history: 3\n"));
        assert!(ch.metadata["topic_type_hash"].starts_with("RIHS01_"));
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
    }

    let messages = bag::read_bag(&path).unwrap();
    assert_eq!(messages.len(), 150);
    let mut fixes = messages.iter().filter(|m| m.topic == POSE_TOPIC);
    for (stamp, pose) in &poses {
        let m = fixes.next().unwrap();
        assert!(m.is::<PoseWithCovarianceStamped>());
        assert_eq!(m.log_time, *stamp as u64);
        let p = pose_msg_to_planar(&m.decode::<PoseWithCovarianceStamped>().unwrap()).unwrap();
        assert_eq!(p.stamp.to_nanos(), *stamp);
        assert!((p.pose.x - pose.x).abs() < 1e-15 && (p.pose.y - pose.y).abs() < 1e-15);
        assert!((p.pose.yaw - pose.yaw).abs() < 1e-12);
        assert_eq!(p.covariance, cov);
    }
    for m in messages.iter().filter(|m| m.topic == IMAGE_TOPIC) {
        let img = m.decode::<Image>().unwrap();
        assert_eq!(
            (img.width, img.height, img.encoding.as_str()),
            (8, 6, "mono8")
        );
    }
    for m in messages.iter().filter(|m| m.topic == TF_TOPIC) {
        let tf = m.decode::<TfMessage>().unwrap();
        assert_eq!(tf.transforms[0].child_frame_id, "odom");
    }
}

#[test]
fn an_unfinished_bag_leaves_nothing() {
    let dir = Scratch::new("dropped");
    let path = dir.0.join("run");
    let mut w = BagWriter::create(&path).unwrap();
    w.write_pose(T0, &Pose2::IDENTITY, &[[0.0; 3]; 3]).unwrap();
    drop(w);
    assert!(!path.exists());
    assert_eq!(std::fs::read_dir(&dir.0).unwrap().count(), 0);
}

#[test]
fn bad_writes_are_refused() {
    let dir = Scratch::new("refused");
    let path = dir.0.join("run");
    std::fs::create_dir(&path).unwrap();
    assert!(matches!(BagWriter::create(&path), Err(BagError::Exists(_))));
    let path = dir.0.join("run2");
    let mut w = BagWriter::create(&path).unwrap();
    assert!(matches!(
        w.write_pose(-1, &Pose2::IDENTITY, &[[0.0; 3]; 3]),
        Err(BagError::Stamp(-1))
    ));
    assert!(matches!(
        w.write_pose(T0, &Pose2::new(f64::NAN, 0.0, 0.0), &[[0.0; 3]; 3]),
        Err(BagError::Convert(_))
    ));
    w.write_pose(T0, &Pose2::IDENTITY, &[[0.0; 3]; 3]).unwrap();
    let e = w.write(POSE_TOPIC, T0, &TfMessage::default()).unwrap_err();
    assert!(
        e.to_string()
            .contains("geometry_msgs/msg/PoseWithCovarianceStamped"),
        "{e}"
    );
    let info = w.finish().unwrap();
    assert_eq!(info.message_count, 1);
    // A corrupted message names the topic and field when decoded.
    let mut m = bag::read_bag(&path).unwrap().remove(0);
    m.data.truncate(20);
    let e = m.decode::<PoseWithCovarianceStamped>().unwrap_err();
    assert!(e.to_string().contains("/floor/pose"), "{e}");
    // An empty bag is still a valid bag.
    let empty = dir.0.join("empty");
    let info = BagWriter::create(&empty).unwrap().finish().unwrap();
    assert_eq!(info.message_count, 0);
    assert!(bag::read_bag(&empty).unwrap().is_empty());
}

#[test]
fn two_writers_to_one_target_do_not_clobber_each_other() {
    let dir = Scratch::new("twice");
    let path = dir.0.join("run");
    let mut a = BagWriter::create(&path).unwrap();
    let mut b = BagWriter::create(&path).unwrap();
    a.write_pose(T0, &Pose2::IDENTITY, &[[0.0; 3]; 3]).unwrap();
    b.write_pose(T0, &Pose2::IDENTITY, &[[0.0; 3]; 3]).unwrap();
    b.write_pose(T0 + 1, &Pose2::IDENTITY, &[[0.0; 3]; 3])
        .unwrap();
    assert_eq!(a.finish().unwrap().message_count, 1);
    assert!(matches!(b.finish(), Err(BagError::Exists(_))));
    assert_eq!(bag::read_bag(&path).unwrap().len(), 1);
    assert_eq!(
        std::fs::read_dir(&dir.0).unwrap().count(),
        1,
        "the loser's folder is gone"
    );
}
