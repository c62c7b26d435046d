//! The other end of `floor node`: publishes a sequence of frames as `sensor_msgs/Image` over
//! DDS on 127.0.0.1 and receives the node's `/floor/pose`, one frame at a time (the next goes
//! out when the fix is in, or after a timeout), so that every fix is matched to its frame.
//!
//! ```text
//! floor node --map M.fmap --camera dataset.toml --domain 97 &
//! cargo run --release -p floor-cli --example ros2_replay -- --images 'DIR/*.png'
//!     [--domain 97] [--rate 60] [--truth groundtruth.tum] [--timeout-ms 1000]
//! ```
//!
//! Frame `i` is stamped `i / rate` seconds (the node tracks on those stamps). Prints how many
//! frames went out, how many fixes came back, the latency from publishing a frame to receiving
//! its fix (median, p99, max) and, given the frames' truth (a TUM file in frame order), the
//! largest position error of a received fix. Loopback only: nothing leaves the machine.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use floor_cli::stats::quantile;
use floor_ros2::msg::{Header, Image, PoseWithCovarianceStamped, Time};
use floor_ros2_node::{Network, NodeConfig, Qos, dds::Participant};

struct Args {
    images: String,
    domain: u16,
    rate: f64,
    truth: Option<String>,
    timeout: Duration,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        images: String::new(),
        domain: 97,
        rate: 60.0,
        truth: None,
        timeout: Duration::from_millis(1000),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it.next().ok_or(format!("{flag} needs a value"))?;
        let bad = |e: &dyn std::fmt::Display| format!("{flag} {value}: {e}");
        match flag.as_str() {
            "--images" => a.images = value,
            "--domain" => a.domain = value.parse().map_err(|e| bad(&e))?,
            "--rate" => a.rate = value.parse().map_err(|e| bad(&e))?,
            "--truth" => a.truth = Some(value),
            "--timeout-ms" => {
                a.timeout = Duration::from_millis(value.parse().map_err(|e| bad(&e))?);
            }
            _ => return Err(format!("unknown argument {flag}")),
        }
    }
    if a.images.is_empty() {
        return Err("--images DIR|PATTERN is required".into());
    }
    if !(a.rate.is_finite() && a.rate > 0.0) {
        return Err(format!("--rate {}: must be finite and > 0", a.rate));
    }
    Ok(a)
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ros2_replay: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let args = parse()?;
    let files = floor_io::list_images(&args.images).map_err(|e| e.to_string())?;
    let truth = match &args.truth {
        Some(path) => {
            Some(floor_io::tum::read_tum(std::path::Path::new(path)).map_err(|e| e.to_string())?)
        }
        None => None,
    };
    let config = NodeConfig::default();
    let peer = Participant::new(args.domain, &Network::Loopback).map_err(|e| e.to_string())?;
    let images = peer
        .publisher::<Image>(&config.image_topic, Qos::sensor_data(5))
        .map_err(|e| e.to_string())?;
    let mut poses = peer
        .subscription::<PoseWithCovarianceStamped>(&config.pose_topic, Qos::reliable(10))
        .map_err(|e| e.to_string())?;
    let load = |i: usize| -> Result<Image, String> {
        let g = floor_io::image::load_grey(&files[i]).map_err(|e| e.to_string())?;
        let stamp_ns = (i as f64 / args.rate * 1e9).round() as i64;
        Ok(Image {
            header: Header {
                stamp: Time::from_nanos(stamp_ns).unwrap_or_default(),
                frame_id: "floor_camera".into(),
            },
            height: g.height(),
            width: g.width(),
            encoding: "mono8".into(),
            is_bigendian: 0,
            step: g.width(),
            data: g.into_raw(),
        })
    };
    // Discovery: the first frame again and again until a fix comes back. The tracker sees
    // the same stamp each time, so the later copies are only global searches of frame 0.
    let first = load(0)?;
    let started = Instant::now();
    let mut warm = false;
    while started.elapsed() < Duration::from_secs(30) {
        images.publish(first.clone()).map_err(|e| e.to_string())?;
        if poses.recv_timeout(Duration::from_millis(200)).is_some() {
            warm = true;
            break;
        }
    }
    if !warm {
        return Err(format!(
            "no fix from a node on domain {} within 30 s (is `floor node --domain {}` running?)",
            args.domain, args.domain
        ));
    }
    std::thread::sleep(Duration::from_millis(300));
    while poses.take().is_some() {}

    let (mut latency_ms, mut received, mut worst_mm) = (Vec::new(), 0usize, 0f64);
    for i in 1..files.len() {
        let msg = load(i)?;
        let stamp = msg.header.stamp.to_nanos();
        let sent = Instant::now();
        images.publish(msg).map_err(|e| e.to_string())?;
        while let Some(got) = poses.recv_timeout(args.timeout.saturating_sub(sent.elapsed())) {
            let Ok(p) = got else { continue };
            if p.header.stamp.to_nanos() != stamp {
                continue;
            }
            latency_ms.push(sent.elapsed().as_secs_f64() * 1e3);
            received += 1;
            if let Some(t) = truth.as_ref().and_then(|t| t.get(i)) {
                let q = p.pose.pose.position;
                let e = (q.x - t.pose.x).hypot(q.y - t.pose.y) * 1e3;
                worst_mm = worst_mm.max(e);
            }
            break;
        }
    }
    let sent = files.len() - 1;
    latency_ms.sort_by(f64::total_cmp);
    println!("{sent} frames published after discovery, {received} fixes received");
    if !latency_ms.is_empty() {
        println!(
            "frame published -> fix received: median {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            quantile(&mut latency_ms, 0.5),
            quantile(&mut latency_ms, 0.99),
            latency_ms[latency_ms.len() - 1]
        );
    }
    if truth.is_some() {
        println!("largest position error of a received fix: {worst_mm:.4} mm");
    }
    Ok(())
}
