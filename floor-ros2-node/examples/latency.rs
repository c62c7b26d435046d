//! Round-trip latency of the node over DDS on 127.0.0.1: a peer publishes a camera frame,
//! the node converts it and asks a localizer that answers at once, the peer receives the
//! fix; one frame at a time (the next goes out when the fix is in).
//!
//! ```text
//! cargo run --release -p floor-ros2-node --example latency -- [--frames 1000]
//!     [--width 808] [--height 608] [--encoding mono8|bgr8] [--domain 96]
//! ```
//!
//! Prints the median, 90th and 99th percentile and the maximum from publishing the frame to
//! receiving its fix. Loopback only: nothing leaves the machine.

#[path = "support/stderr_log.rs"]
mod stderr_log;

use std::{
    process::ExitCode,
    sync::{
        Arc,
        atomic::{AtomicBool, Ordering},
    },
    time::{Duration, Instant},
};

use floor_graph::Pose2;
use floor_ros2::{
    GreyImage,
    msg::{Header, Image, PoseWithCovarianceStamped, Time},
};
use floor_ros2_node::{Fix, Localize, Network, NodeConfig, Prior, Qos, dds::Participant};

struct Instant0;

impl Localize for Instant0 {
    fn locate(&mut self, _: i64, _: GreyImage, _: Option<Prior>) -> Option<Fix> {
        Some(Fix {
            pose: Pose2::new(1.0, 2.0, 0.5),
            covariance: [[1e-8, 0.0, 0.0], [0.0, 1e-8, 0.0], [0.0, 0.0, 1e-6]],
        })
    }
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() -> ExitCode {
    stderr_log::init();
    let (mut frames, mut width, mut height, mut domain) = (1000_usize, 808_u32, 608_u32, 96_u16);
    let mut encoding = "mono8".to_owned();
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args.next().unwrap_or_default();
        let ok = match flag.as_str() {
            "--frames" => value.parse().map(|v| frames = v).is_ok(),
            "--width" => value.parse().map(|v| width = v).is_ok(),
            "--height" => value.parse().map(|v| height = v).is_ok(),
            "--domain" => value.parse().map(|v| domain = v).is_ok(),
            "--encoding" if value == "mono8" || value == "bgr8" => {
                encoding.clone_from(&value);
                true
            }
            _ => false,
        };
        if !ok || frames == 0 {
            eprintln!("latency: bad argument {flag} {value}");
            return ExitCode::FAILURE;
        }
    }
    let channels = if encoding == "bgr8" { 3 } else { 1 };
    let config = NodeConfig {
        domain_id: domain,
        network: Network::Loopback,
        odom_topic: None,
        ..NodeConfig::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    let node = {
        let (config, stop) = (config.clone(), stop.clone());
        std::thread::spawn(move || floor_ros2_node::run(&config, Instant0, &stop))
    };
    let peer = match Participant::new(domain, &Network::Loopback) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("latency: {e}");
            return ExitCode::FAILURE;
        }
    };
    let images = peer
        .publisher::<Image>(&config.image_topic, Qos::sensor_data(5))
        .expect("image publisher");
    let mut poses = peer
        .subscription::<PoseWithCovarianceStamped>(&config.pose_topic, Qos::reliable(10))
        .expect("pose subscription");
    let frame = |stamp_ns: i64| Image {
        header: Header {
            stamp: Time::from_nanos(stamp_ns).unwrap_or_default(),
            frame_id: "floor_camera".into(),
        },
        height,
        width,
        encoding: encoding.clone(),
        is_bigendian: 0,
        step: width * channels,
        data: (0..width * height * channels)
            .map(|i| (i % 251) as u8)
            .collect(),
    };
    // Warm up: until fixes come back (discovery done both ways), then drain.
    let t0 = 1_700_000_000_000_000_000_i64;
    let mut warm = false;
    for _ in 0..200 {
        images.publish(frame(t0)).expect("publish");
        if poses.recv_timeout(Duration::from_millis(100)).is_some() {
            warm = true;
            break;
        }
    }
    if !warm {
        eprintln!("latency: the node never answered");
        return ExitCode::FAILURE;
    }
    std::thread::sleep(Duration::from_millis(200));
    while poses.take().is_some() {}
    let mut rtt = Vec::with_capacity(frames);
    let mut lost = 0;
    for k in 1..=frames as i64 {
        let msg = frame(t0 + k * 16_666_667);
        let sent = Instant::now();
        images.publish(msg).expect("publish");
        loop {
            match poses.recv_timeout(Duration::from_secs(1)) {
                Some(Ok(p)) if p.header.stamp.to_nanos() == t0 + k * 16_666_667 => {
                    rtt.push(sent.elapsed());
                    break;
                }
                Some(_) => continue,
                None => {
                    lost += 1;
                    break;
                }
            }
        }
    }
    stop.store(true, Ordering::Relaxed);
    let stats = node.join().ok().and_then(Result::ok);
    rtt.sort();
    if rtt.is_empty() {
        eprintln!("latency: no fix came back");
        return ExitCode::FAILURE;
    }
    println!(
        "{frames} frames {width}x{height} {encoding} ({} bytes), image publish -> fix received:",
        width * height * channels
    );
    println!(
        "median {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms, lost {lost}",
        ms(percentile(&rtt, 0.5)),
        ms(percentile(&rtt, 0.9)),
        ms(percentile(&rtt, 0.99)),
        ms(rtt[rtt.len() - 1]),
    );
    if let Some(stats) = stats {
        println!("node: {stats:?}");
    }
    ExitCode::SUCCESS
}
