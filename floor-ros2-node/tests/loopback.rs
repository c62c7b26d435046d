//! The node over real DDS, loopback only: a test participant publishes camera frames,
//! odometry and priors, the node localizes them with a stand-in localizer, the test
//! participant receives every fix and transform and checks them.
//!
//! Each test re-runs itself in a private network namespace whose only interface is `lo`
//! (`unshare --net`, when this process may make one), so nothing can leave the machine even
//! if the configuration were wrong; `discovery_stays_on_loopback` runs on the host's own
//! network on purpose, to check the configuration itself (`FLOOR_ROS2_NODE_HOST_NET=1` runs
//! them all there). Every test has its own domain.

use std::{
    process::Command,
    sync::{
        Arc, Mutex, OnceLock,
        atomic::{AtomicBool, Ordering},
    },
    thread::JoinHandle,
    time::{Duration, Instant},
};

use floor_graph::Pose2;
use floor_ros2::{
    GreyImage,
    convert::{self, covariance_3x3, map_to_odom, planar_to_pose},
    msg::{
        Header, Image, Odometry, PoseWithCovariance, PoseWithCovarianceStamped, TfMessage, Time,
    },
};
use floor_ros2_node::{
    Fix, Localize, Network, NodeConfig, Prior, Qos, Stats,
    dds::{Participant, Publisher, Subscription},
};

const INSIDE: &str = "FLOOR_ROS2_NODE_IN_NETNS";
/// Set: run every test on the host's network (loopback-only by configuration alone), e.g.
/// to watch its traffic with `strace`.
const HOST_NET: &str = "FLOOR_ROS2_NODE_HOST_NET";
const RECV: Duration = Duration::from_secs(5);
const T0: i64 = 1_700_000_000_000_000_000;
const PERIOD: i64 = 16_666_667; // 60 Hz

// ---------------------------------------------------------------- isolation

/// Whether `unshare --net` works here (root or user namespaces, `ip` present).
fn can_isolate() -> bool {
    static CAN: OnceLock<bool> = OnceLock::new();
    *CAN.get_or_init(|| {
        Command::new("unshare")
            .args(["--net", "--", "ip", "link", "set", "lo", "up"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// `true`: run the test body in this process (already isolated, or isolation unavailable:
/// the node's loopback-only configuration still holds). `false`: the body ran, and passed,
/// in a copy of this test in a private network namespace.
fn isolated(test: &str) -> bool {
    isolated_with(test, "ip link set lo up")
}

/// As [`isolated`], with `setup` run in the namespace before the test.
fn isolated_with(test: &str, setup: &str) -> bool {
    if std::env::var_os(INSIDE).is_some() {
        return true;
    }
    if std::env::var_os(HOST_NET).is_some() {
        eprintln!("{HOST_NET} set: {test} runs on this host's loopback");
        return true;
    }
    if !can_isolate() {
        eprintln!("no private network namespace here: {test} runs on this host's loopback");
        return true;
    }
    let exe = std::env::current_exe().unwrap();
    let out = Command::new("unshare")
        .args([
            "--net",
            "--",
            "sh",
            "-c",
            &format!("{setup} && exec \"$0\" \"$@\""),
        ])
        .arg(exe)
        .args([test, "--exact", "--nocapture", "--test-threads=1"])
        .env(INSIDE, "1")
        .output()
        .unwrap();
    print!("{}", String::from_utf8_lossy(&out.stdout));
    eprint!("{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        out.status.success(),
        "{test} failed in its network namespace"
    );
    let ran = String::from_utf8_lossy(&out.stdout).contains("1 passed");
    assert!(ran, "{test} did not run in its network namespace");
    false
}

/// The interfaces of this process's network namespace.
fn interfaces() -> Vec<String> {
    let text = std::fs::read_to_string("/proc/self/net/dev").unwrap_or_default();
    text.lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(|s| s.trim().to_owned())
        .collect()
}

/// Sockets of this namespace that joined 239.255.0.1 (RTPS's SPDP group), from
/// `/proc/self/net/igmp` (group `EF0000FF` written as little-endian hex).
fn spdp_group_users() -> u32 {
    let text = std::fs::read_to_string("/proc/self/net/igmp").unwrap_or_default();
    text.lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            (f.next()? == "0100FFEF").then(|| f.next()?.parse::<u32>().ok())?
        })
        .sum()
}

/// Multicast packets this namespace sent (`IpExt: OutMcastPkts`).
fn out_multicast_packets() -> u64 {
    let text = std::fs::read_to_string("/proc/self/net/netstat").unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("IpExt:")).collect();
    let (Some(names), Some(values)) = (lines.first(), lines.get(1)) else {
        return 0;
    };
    names
        .split_whitespace()
        .zip(values.split_whitespace())
        .find(|(n, _)| *n == "OutMcastPkts")
        .and_then(|(_, v)| v.parse().ok())
        .unwrap_or(0)
}

/// Inside the namespace: only `lo`, and no multicast sent or joined during the test.
struct NetnsGuard {
    mcast_before: u64,
}

impl NetnsGuard {
    fn new() -> Self {
        if std::env::var_os(INSIDE).is_some() {
            assert_eq!(interfaces(), vec!["lo".to_owned()]);
        }
        Self {
            mcast_before: out_multicast_packets(),
        }
    }

    fn check(&self) {
        if std::env::var_os(INSIDE).is_some() {
            assert_eq!(out_multicast_packets(), self.mcast_before, "multicast sent");
            assert_eq!(spdp_group_users(), 0, "SPDP multicast group joined");
        }
    }
}

// ---------------------------------------------------------------- the stand-in localizer

/// One `locate` call as the localizer saw it.
#[derive(Clone, Debug)]
struct Call {
    stamp_ns: i64,
    dimensions: (u32, u32),
    /// The first pixel, 16-bit frames as they are.
    first_pixel: u16,
    prior: Option<Prior>,
}

/// The pose the stand-in localizer gives the frame at `stamp_ns`.
fn pose_for(stamp_ns: i64) -> Pose2 {
    let k = ((stamp_ns - T0) / PERIOD) as f64;
    Pose2::new(0.25 + 0.01 * k, -1.5 + 0.02 * k, -3.0 + 0.37 * k)
}

fn cov_for(stamp_ns: i64) -> [[f64; 3]; 3] {
    let k = ((stamp_ns - T0) / PERIOD) as f64;
    let v = 1e-8 * (1.0 + k);
    [[v, 0.1 * v, 0.0], [0.1 * v, 2.0 * v, 0.0], [0.0, 0.0, 1e-5]]
}

/// Fix = `pose_for(stamp)`, or the prior's pose when one is given; records every call.
#[derive(Clone, Default)]
struct StandIn {
    calls: Arc<Mutex<Vec<Call>>>,
}

impl Localize for StandIn {
    fn locate(&mut self, stamp_ns: i64, image: GreyImage, prior: Option<Prior>) -> Option<Fix> {
        let first_pixel = match &image {
            GreyImage::Eight(g) => u16::from(g.as_raw()[0]),
            GreyImage::Sixteen(g) => g.as_raw()[0],
        };
        let pose = prior
            .as_ref()
            .map_or_else(|| pose_for(stamp_ns), |p| p.pose);
        self.calls.lock().unwrap().push(Call {
            stamp_ns,
            dimensions: image.dimensions(),
            first_pixel,
            prior,
        });
        Some(Fix {
            pose,
            covariance: cov_for(stamp_ns),
        })
    }
}

// ---------------------------------------------------------------- the other side

/// The node in a thread, and a test participant with the node's counterparts.
struct Rig {
    stop: Arc<AtomicBool>,
    node: Option<JoinHandle<Stats>>,
    localizer: StandIn,
    peer: Participant,
    images: Publisher<Image>,
    odom: Publisher<Odometry>,
    initial_pose: Publisher<PoseWithCovarianceStamped>,
    poses: Subscription<PoseWithCovarianceStamped>,
    tf: Subscription<TfMessage>,
}

impl Rig {
    fn new(domain_id: u16) -> Self {
        let config = NodeConfig {
            domain_id,
            network: Network::Loopback,
            stop_check: Duration::from_millis(10),
            ..NodeConfig::default()
        };
        let stop = Arc::new(AtomicBool::new(false));
        let localizer = StandIn::default();
        let node = {
            let (config, stop, localizer) = (config.clone(), stop.clone(), localizer.clone());
            std::thread::spawn(move || floor_ros2_node::run(&config, localizer, &stop).unwrap())
        };
        let peer = Participant::new(domain_id, &Network::Loopback).unwrap();
        let mut rig = Self {
            images: peer
                .publisher(&config.image_topic, Qos::sensor_data(5))
                .unwrap(),
            odom: peer.publisher("/odom", Qos::reliable(50)).unwrap(),
            initial_pose: peer.publisher("/initialpose", Qos::reliable(1)).unwrap(),
            poses: peer
                .subscription("/floor/pose", Qos::reliable(100))
                .unwrap(),
            tf: peer.subscription("/tf", Qos::reliable(100)).unwrap(),
            peer,
            stop,
            node: Some(node),
            localizer,
        };
        // Until the node's readers match ours, best-effort frames and volatile samples would
        // be lost: wait for the matches, then for one fix and one transform end to end.
        let deadline = Instant::now() + Duration::from_secs(20);
        while rig.images.matched_subscriptions() == 0
            || rig.odom.matched_subscriptions() == 0
            || rig.initial_pose.matched_subscriptions() == 0
        {
            assert!(
                Instant::now() < deadline,
                "the node's readers never matched"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        rig.warm_up();
        rig
    }

    /// A frame far before the test's stamps, repeated until its fix and transform come
    /// back (the node's writers match our readers meanwhile).
    fn warm_up(&mut self) {
        let t = T0 - 1_000 * PERIOD;
        let mut got = (false, false);
        for _ in 0..40 {
            // The node's odometry reader is best effort too: until it has matched our
            // writer, what we send is dropped, so odometry is repeated with the frame.
            self.odom.publish(odometry(t - 1, 0.0, 0.0, 0.0)).unwrap();
            self.odom.publish(odometry(t + 1, 0.0, 0.0, 0.0)).unwrap();
            self.images.publish(mono8(t, 8, 6, 0)).unwrap();
            let until = Instant::now() + Duration::from_millis(250);
            while Instant::now() < until && !(got.0 && got.1) {
                if let Some(p) = self.poses.recv_timeout(Duration::from_millis(10)) {
                    got.0 |= p.unwrap().header.stamp.to_nanos() == t;
                }
                if let Some(tf) = self.tf.take() {
                    got.1 |= tf.unwrap().transforms[0].header.stamp.to_nanos() == t;
                }
            }
            if got.0 && got.1 {
                // Drop what the repeats still produce.
                std::thread::sleep(Duration::from_millis(100));
                while self.poses.take().is_some() || self.tf.take().is_some() {}
                self.localizer.calls.lock().unwrap().clear();
                return;
            }
        }
        panic!("no fix and transform came back from the node");
    }

    /// Publishes a frame and returns the fix for it (republishing it, best effort, if none
    /// comes in time).
    fn fix_for(&mut self, frame: &Image) -> PoseWithCovarianceStamped {
        let stamp = frame.header.stamp.to_nanos();
        for attempt in 0..3 {
            if attempt > 0 {
                eprintln!("frame {stamp} republished (attempt {attempt})");
            }
            self.images.publish(frame.clone()).unwrap();
            let until = Instant::now() + RECV;
            while let Some(p) = self
                .poses
                .recv_timeout(until.saturating_duration_since(Instant::now()))
            {
                let p = p.unwrap();
                let got = p.header.stamp.to_nanos();
                if got == stamp {
                    return p;
                }
                // A late duplicate of an earlier, republished frame is fine; a later one is not.
                assert!(got < stamp, "fix for {got} while waiting for {stamp}");
            }
        }
        panic!("no fix for the frame at {stamp}");
    }

    fn calls(&self) -> Vec<Call> {
        self.localizer.calls.lock().unwrap().clone()
    }

    fn finish(mut self, guard: &NetnsGuard) -> Stats {
        for l in self.peer.discovered_locators() {
            assert!(l.addr.ip().is_loopback() && !l.multicast, "{l:?}");
        }
        guard.check();
        self.stop.store(true, Ordering::Relaxed);
        self.node.take().unwrap().join().unwrap()
    }
}

fn header(stamp_ns: i64, frame_id: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp_ns).unwrap(),
        frame_id: frame_id.to_owned(),
    }
}

fn mono8(stamp_ns: i64, width: u32, height: u32, value: u8) -> Image {
    Image {
        header: header(stamp_ns, "floor_camera"),
        height,
        width,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: width,
        data: vec![value; (width * height) as usize],
    }
}

fn odometry(stamp_ns: i64, x: f64, y: f64, yaw: f64) -> Odometry {
    Odometry {
        header: header(stamp_ns, "odom"),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose: planar_to_pose(&Pose2::new(x, y, yaw)),
            ..PoseWithCovariance::default()
        },
        ..Odometry::default()
    }
}

fn planar(pose: &floor_ros2::msg::Pose) -> Pose2 {
    convert::pose_to_planar(pose, "pose").unwrap()
}

fn assert_close(a: &Pose2, b: &Pose2, what: &str) {
    let ok = (a.x - b.x).abs() < 1e-12
        && (a.y - b.y).abs() < 1e-12
        && floor_graph::wrap_angle(a.yaw - b.yaw).abs() < 1e-12;
    assert!(ok, "{what}: {a:?} != {b:?}");
}

// ---------------------------------------------------------------- tests

/// Every usable frame, in every encoding, gives exactly its fix, stamped with the frame's
/// stamp; unusable frames give nothing and do not reach the localizer.
#[test]
fn every_frame_round_trips() {
    if !isolated("every_frame_round_trips") {
        return;
    }
    let guard = NetnsGuard::new();
    let mut rig = Rig::new(91);
    let (w, h) = (40, 30);
    let mut good = Vec::new();
    let mut bad = 0;
    // Ends on a good frame: its fix shows the node has handled every frame before it.
    for k in 0..49_i64 {
        let t = T0 + k * PERIOD;
        let v = (k * 5) as u8;
        let mut frame = mono8(t, w, h, v);
        let expected_pixel = match k % 6 {
            0 => u16::from(v),
            1 => {
                // mono16, big-endian, padded rows
                frame.encoding = "mono16".into();
                frame.is_bigendian = 1;
                frame.step = 2 * w + 4;
                frame.data = (0..h)
                    .flat_map(|_| {
                        let mut row: Vec<u8> = (0..w)
                            .flat_map(|_| (u16::from(v) * 257).to_be_bytes())
                            .collect();
                        row.extend([0; 4]);
                        row
                    })
                    .collect();
                u16::from(v) * 257
            }
            2 | 3 => {
                // a grey colour: its BT.601 luma is the grey value itself
                frame.encoding = if k % 6 == 2 { "bgr8" } else { "rgb8" }.into();
                frame.step = 3 * w;
                frame.data = vec![v; (3 * w * h) as usize];
                u16::from(v)
            }
            4 => {
                frame.encoding = "yuv422".into(); // unsupported
                u16::MAX
            }
            _ => {
                frame.data.truncate(frame.data.len() - 1); // not step * height bytes
                u16::MAX
            }
        };
        if expected_pixel == u16::MAX {
            // Nothing comes back for it; the next good frame's fix shows it was skipped.
            rig.images.publish(frame).unwrap();
            bad += 1;
            continue;
        }
        let fix = rig.fix_for(&frame);
        assert_eq!(fix.header.frame_id, "map");
        assert_close(&planar(&fix.pose.pose), &pose_for(t), "fix");
        assert_eq!(fix.pose.pose.position.z, 0.0);
        assert_eq!(covariance_3x3(&fix.pose.covariance), cov_for(t));
        assert_eq!(fix.pose.covariance[14], convert::UNMEASURED_VARIANCE);
        good.push((t, expected_pixel));
    }
    let calls = rig.calls();
    let seen: Vec<(i64, u16)> = calls.iter().map(|c| (c.stamp_ns, c.first_pixel)).collect();
    // A republished frame is located twice; each good frame at least once, in order.
    let mut deduped = seen.clone();
    deduped.dedup();
    assert_eq!(deduped, good);
    assert!(
        calls
            .iter()
            .all(|c| c.dimensions == (w, h) && c.prior.is_none())
    );
    let stats = rig.finish(&guard);
    assert_eq!(stats.bad_images, bad);
    // The warm-up's fixes count too.
    assert!(stats.fixes > seen.len() as u64);
}

/// With odometry, each fix comes with `map -> odom` at the frame's stamp, from the
/// odometry interpolated to that stamp, whether the odometry came before or after the frame.
#[test]
fn odometry_gives_map_to_odom() {
    if !isolated("odometry_gives_map_to_odom") {
        return;
    }
    let guard = NetnsGuard::new();
    let mut rig = Rig::new(92);
    let odom_at = |t: i64| {
        let s = (t - T0) as f64 * 1e-9;
        Pose2::new(0.3 * s, 0.1 * s * s, 0.5 * s)
    };
    let send_odom = |rig: &Rig, t: i64| {
        let p = odom_at(t);
        rig.odom.publish(odometry(t, p.x, p.y, p.yaw)).unwrap();
    };
    for k in 0..20_i64 {
        let t = T0 + k * PERIOD;
        // Odometry at 5 ms before and 7 ms after the frame; every other frame the later
        // sample comes only after the fix, so the transform waits for it.
        let (before, after) = (t - 5_000_000, t + 7_000_000);
        send_odom(&rig, before);
        let late = k % 2 == 1;
        if !late {
            send_odom(&rig, after);
            // Both samples must be there before the frame for the transform to come with it.
            std::thread::sleep(Duration::from_millis(2));
        }
        let fix = rig.fix_for(&mono8(t, 16, 12, 1));
        if late {
            send_odom(&rig, after);
        }
        let tf = rig.tf.recv_timeout(RECV).expect("no transform").unwrap();
        let tf = &tf.transforms[0];
        assert_eq!(tf.header.stamp.to_nanos(), t);
        assert_eq!(
            (tf.header.frame_id.as_str(), tf.child_frame_id.as_str()),
            ("map", "odom")
        );
        // Linear between the two samples (position) and along the shorter arc (yaw).
        let (a, b) = (odom_at(before), odom_at(after));
        let f = 5.0 / 12.0;
        let odom_base = Pose2::new(
            a.x + f * (b.x - a.x),
            a.y + f * (b.y - a.y),
            a.yaw + f * floor_graph::wrap_angle(b.yaw - a.yaw),
        );
        let map_odom = Pose2::new(
            tf.transform.translation.x,
            tf.transform.translation.y,
            tf.transform.rotation.yaw().unwrap(),
        );
        let map_base = planar(&fix.pose.pose);
        assert_close(
            &map_odom,
            &map_to_odom(&map_base, &odom_base),
            "map -> odom",
        );
        assert!((map_odom.compose(&odom_base).x - map_base.x).abs() < 1e-12);
    }
    let stats = rig.finish(&guard);
    assert_eq!(stats.transforms, stats.fixes);
}

/// `/initialpose` reaches the localizer as the prior of exactly one call, the next one.
#[test]
fn initial_pose_reaches_the_localizer() {
    if !isolated("initial_pose_reaches_the_localizer") {
        return;
    }
    let guard = NetnsGuard::new();
    let mut rig = Rig::new(93);
    let prior_pose = Pose2::new(12.5, -3.25, 2.0);
    let prior_cov = [[0.25, 0.0, 0.0], [0.0, 0.25, 0.0], [0.0, 0.0, 0.07]];
    let mut msg =
        floor_ros2::fix_to_pose_msg(Time::from_nanos(T0).unwrap(), &prior_pose, &prior_cov)
            .unwrap();
    msg.pose.covariance[14] = 0.0; // rviz leaves the unmeasured axes at 0
    rig.initial_pose.publish(msg).unwrap();
    // The prior and the frames travel on different topics: send frames until one is
    // located with it (the stand-in localizer then answers with the prior's pose).
    let mut with_prior = None;
    for k in 0..50_i64 {
        let t = T0 + k * PERIOD;
        let fix = rig.fix_for(&mono8(t, 16, 12, 1));
        if let Some(first) = with_prior {
            assert_close(&planar(&fix.pose.pose), &pose_for(t), "after the prior");
            if k > first + 3 {
                break;
            }
            continue;
        }
        let p = planar(&fix.pose.pose);
        if (p.x - prior_pose.x).abs() < 1e-12 {
            assert_close(&p, &prior_pose, "fix from the prior");
            with_prior = Some(k);
        } else {
            assert_close(&p, &pose_for(t), "before the prior");
        }
    }
    assert!(
        with_prior.is_some(),
        "the prior never reached the localizer"
    );
    let calls = rig.calls();
    let priors: Vec<&Prior> = calls.iter().filter_map(|c| c.prior.as_ref()).collect();
    assert_eq!(priors.len(), 1);
    assert_close(&priors[0].pose, &prior_pose, "prior");
    assert_eq!(priors[0].covariance, prior_cov);
    assert_eq!(priors[0].stamp.to_nanos(), T0);
    assert_eq!(priors[0].frame_id, "map");
    let stats = rig.finish(&guard);
    assert_eq!((stats.priors, stats.bad_priors), (1, 0));
}

/// On the host's own network (interfaces with multicast present): two loopback-only
/// participants find each other, announce only 127.0.0.1 unicast locators, and join no
/// multicast group.
#[test]
fn discovery_stays_on_loopback() {
    let joined_before = spdp_group_users();
    let a = Participant::new(94, &Network::Loopback).unwrap();
    let b = Participant::new(94, &Network::Loopback).unwrap();
    let out = a.publisher::<TfMessage>("/tf", Qos::reliable(10)).unwrap();
    let mut inp = b
        .subscription::<TfMessage>("/tf", Qos::reliable(10))
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while out.matched_subscriptions() == 0 {
        assert!(Instant::now() < deadline, "no discovery over 127.0.0.1");
        std::thread::sleep(Duration::from_millis(5));
    }
    let msg = TfMessage::default();
    out.publish(msg.clone()).unwrap();
    assert_eq!(inp.recv_timeout(RECV).unwrap().unwrap(), msg);
    for p in [&a, &b] {
        let locators = p.discovered_locators();
        assert!(!locators.is_empty());
        for l in locators {
            assert!(l.addr.ip().is_loopback() && !l.multicast, "{l:?}");
        }
    }
    assert_eq!(
        spdp_group_users(),
        joined_before,
        "SPDP multicast group joined"
    );
}

/// A bad topic name is refused before anything touches the network.
#[test]
fn bad_topic_names_are_refused() {
    let config = NodeConfig {
        domain_id: 95,
        image_topic: "/floor camera".into(),
        ..NodeConfig::default()
    };
    let err = floor_ros2_node::Node::new(&config).unwrap_err();
    assert!(err.to_string().contains("/floor camera"), "{err}");
}

/// Where the loopback interface is multicast-capable, RustDDS would multicast on it: the
/// loopback-only network is refused there (in a namespace made so; skipped where none can
/// be made).
#[test]
fn loopback_refused_on_a_multicast_loopback() {
    if std::env::var_os(INSIDE).is_none()
        && (std::env::var_os(HOST_NET).is_some() || !can_isolate())
    {
        eprintln!("no private network namespace: loopback_refused_on_a_multicast_loopback skipped");
        return;
    }
    if !isolated_with(
        "loopback_refused_on_a_multicast_loopback",
        "ip link set lo up && ip link set lo multicast on",
    ) {
        return;
    }
    let err = Participant::new(96, &Network::Loopback).unwrap_err();
    assert!(
        matches!(&err, floor_ros2_node::TransportError::LoopbackMulticast(iface) if iface == "lo"),
        "{err}"
    );
}
