use super::*;
use crate::Fix;
use floor_ros2::{
    GreyImage,
    convert::{covariance_3x3, map_to_odom, planar_to_pose},
};

/// Returns a fix derived from the stamp, records what it was called with.
#[derive(Default)]
struct Recorder {
    calls: Vec<(i64, (u32, u32), Option<Prior>)>,
    answer: Option<Fix>,
}

impl Localize for Recorder {
    fn locate(&mut self, stamp_ns: i64, image: GreyImage, prior: Option<Prior>) -> Option<Fix> {
        self.calls.push((stamp_ns, image.dimensions(), prior));
        self.answer
    }
}

const COV: [[f64; 3]; 3] = [[1e-6, 1e-8, 0.0], [1e-8, 2e-6, 0.0], [0.0, 0.0, 1e-4]];

fn fix(x: f64, y: f64, yaw: f64) -> Fix {
    Fix {
        pose: Pose2::new(x, y, yaw),
        covariance: COV,
    }
}

fn frame(stamp_ns: i64) -> Image {
    let header = Header {
        stamp: Time::from_nanos(stamp_ns).unwrap(),
        frame_id: "floor_camera".into(),
    };
    Image {
        header,
        height: 3,
        width: 4,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: 4,
        data: vec![0; 12],
    }
}

fn odometry(stamp_ns: i64, x: f64, y: f64, yaw: f64) -> Odometry {
    Odometry {
        header: Header {
            stamp: Time::from_nanos(stamp_ns).unwrap(),
            frame_id: "odom".into(),
        },
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose: planar_to_pose(&Pose2::new(x, y, yaw)),
            ..PoseWithCovariance::default()
        },
        ..Odometry::default()
    }
}

fn ok<T>(v: T) -> Result<T, String> {
    Ok(v)
}

fn tf_pose(tf: &TfMessage) -> Pose2 {
    let t = &tf.transforms[0].transform;
    Pose2::new(t.translation.x, t.translation.y, t.rotation.yaw().unwrap())
}

fn close(a: &Pose2, b: &Pose2) -> bool {
    (a.x - b.x).abs() < 1e-12
        && (a.y - b.y).abs() < 1e-12
        && floor_graph::wrap_angle(a.yaw - b.yaw).abs() < 1e-12
}

#[test]
fn a_fix_becomes_the_pose_message_with_the_frame_stamp() {
    let mut h = Handler::new(&NodeConfig::default());
    let mut loc = Recorder {
        answer: Some(fix(1.0, -2.0, 0.5)),
        ..Recorder::default()
    };
    let out = h.on_image(ok(frame(1_700_000_000_123_456_789)), &mut loc);
    let pose = out.pose.unwrap();
    assert_eq!(pose.header.stamp.to_nanos(), 1_700_000_000_123_456_789);
    assert_eq!(pose.header.frame_id, "map");
    assert_eq!(covariance_3x3(&pose.pose.covariance), COV);
    assert_eq!(pose.pose.covariance[14], convert::UNMEASURED_VARIANCE);
    assert_eq!(loc.calls, vec![(1_700_000_000_123_456_789, (4, 3), None)]);
    // No odometry yet: the transform waits.
    assert!(out.transforms.is_empty());
    assert_eq!(h.stats.fixes, 1);
}

#[test]
fn bad_frames_and_failed_fixes_publish_nothing() {
    let mut h = Handler::new(&NodeConfig::default());
    let mut loc = Recorder {
        answer: Some(fix(1.0, 2.0, 0.0)),
        ..Recorder::default()
    };
    let mut bad = frame(10);
    bad.encoding = "yuv422".into();
    assert!(h.on_image(ok(bad), &mut loc).pose.is_none());
    let mut short = frame(11);
    short.data.pop();
    assert!(h.on_image(ok(short), &mut loc).pose.is_none());
    assert!(
        h.on_image(Err::<Image, _>("truncated"), &mut loc)
            .pose
            .is_none()
    );
    assert!(loc.calls.is_empty());
    loc.answer = Some(fix(f64::NAN, 0.0, 0.0));
    assert!(h.on_image(ok(frame(12)), &mut loc).pose.is_none());
    loc.answer = None;
    assert!(h.on_image(ok(frame(13)), &mut loc).pose.is_none());
    let s = h.stats;
    assert_eq!(
        (s.images, s.bad_images, s.bad_fixes, s.no_fix, s.fixes),
        (5, 3, 1, 1, 0)
    );
}

#[test]
fn the_prior_goes_to_exactly_the_next_located_frame() {
    let mut h = Handler::new(&NodeConfig::default());
    let mut loc = Recorder::default();
    let prior = floor_ros2::fix_to_pose_msg(
        Time::from_nanos(5).unwrap(),
        &Pose2::new(3.0, 4.0, -1.0),
        &COV,
    )
    .unwrap();
    h.on_initial_pose(ok(prior.clone()));
    // A frame that cannot be used does not consume it.
    let mut bad = frame(6);
    bad.width = 0;
    h.on_image(ok(bad), &mut loc);
    h.on_image(ok(frame(7)), &mut loc);
    h.on_image(ok(frame(8)), &mut loc);
    assert_eq!(loc.calls.len(), 2);
    let got = loc.calls[0].2.as_ref().unwrap();
    assert!(close(&got.pose, &Pose2::new(3.0, 4.0, -1.0)));
    assert_eq!(got.covariance, COV);
    assert_eq!(got.stamp.to_nanos(), 5);
    assert!(loc.calls[1].2.is_none());
    // Not in map: refused.
    let mut elsewhere = prior;
    elsewhere.header.frame_id = "odom".into();
    h.on_initial_pose(ok(elsewhere));
    h.on_image(ok(frame(9)), &mut loc);
    assert!(loc.calls[2].2.is_none());
    assert_eq!((h.stats.priors, h.stats.bad_priors), (2, 1));
}

#[test]
fn map_to_odom_from_odometry_interpolated_to_the_frame() {
    let mut h = Handler::new(&NodeConfig::default());
    let map_base = Pose2::new(5.0, 1.0, 0.3);
    let mut loc = Recorder {
        answer: Some(Fix {
            pose: map_base,
            covariance: COV,
        }),
        ..Recorder::default()
    };
    assert!(h.on_odometry(ok(odometry(1_000, 0.0, 0.0, 0.1))).is_empty());
    assert!(h.on_odometry(ok(odometry(2_000, 1.0, 2.0, 0.3))).is_empty());
    let out = h.on_image(ok(frame(1_500)), &mut loc);
    assert_eq!(out.transforms.len(), 1);
    let tf = &out.transforms[0].transforms[0];
    assert_eq!(tf.header.stamp.to_nanos(), 1_500);
    assert_eq!(
        (tf.header.frame_id.as_str(), tf.child_frame_id.as_str()),
        ("map", "odom")
    );
    let expected = map_to_odom(&map_base, &Pose2::new(0.5, 1.0, 0.2));
    assert!(close(&tf_pose(&out.transforms[0]), &expected));
    // Composing back gives the fix.
    let back = tf_pose(&out.transforms[0]).compose(&Pose2::new(0.5, 1.0, 0.2));
    assert!(close(&back, &map_base));
}

#[test]
fn a_fix_ahead_of_odometry_waits_for_it_and_old_ones_are_dropped() {
    let config = NodeConfig {
        max_pending_tf: 2,
        tf_post_date: std::time::Duration::from_millis(100),
        ..NodeConfig::default()
    };
    let mut h = Handler::new(&config);
    let mut loc = Recorder {
        answer: Some(fix(1.0, 1.0, 0.0)),
        ..Recorder::default()
    };
    h.on_odometry(ok(odometry(1_000, 0.0, 0.0, 0.0)));
    for t in [3_000, 4_000, 5_000] {
        assert!(h.on_image(ok(frame(t)), &mut loc).transforms.is_empty());
    }
    assert_eq!(h.stats.untransformed, 1); // 3000 dropped: only 2 may wait
    let tfs = h.on_odometry(ok(odometry(4_500, 0.0, 0.0, 0.0)));
    assert_eq!(tfs.len(), 1);
    assert_eq!(
        tfs[0].transforms[0].header.stamp.to_nanos(),
        4_000 + 100_000_000
    );
    let tfs = h.on_odometry(ok(odometry(6_000, 0.0, 0.0, 0.0)));
    assert_eq!(tfs.len(), 1);
    // A frame older than all odometry kept gets no transform.
    let config = NodeConfig {
        odom_history: 2,
        ..NodeConfig::default()
    };
    let mut h = Handler::new(&config);
    for t in [10, 20, 30] {
        h.on_odometry(ok(odometry(t, 0.0, 0.0, 0.0)));
    }
    assert!(h.on_image(ok(frame(15)), &mut loc).transforms.is_empty());
    assert_eq!(h.stats.untransformed, 1);
    assert_eq!(h.on_image(ok(frame(25)), &mut loc).transforms.len(), 1);
}

#[test]
fn no_odometry_topic_no_transforms() {
    let config = NodeConfig {
        odom_topic: None,
        ..NodeConfig::default()
    };
    let mut h = Handler::new(&config);
    let mut loc = Recorder {
        answer: Some(fix(1.0, 1.0, 0.0)),
        ..Recorder::default()
    };
    h.on_odometry(ok(odometry(0, 0.0, 0.0, 0.0)));
    h.on_odometry(ok(odometry(10, 0.0, 0.0, 0.0)));
    assert!(h.on_image(ok(frame(5)), &mut loc).transforms.is_empty());
    assert_eq!(h.stats.untransformed, 0);
}

#[test]
fn sparse_warnings() {
    let logged: Vec<u64> = (1..=1000).filter(|&n| is_power_of_ten(n)).collect();
    assert_eq!(logged, vec![1, 10, 100, 1000]);
}
