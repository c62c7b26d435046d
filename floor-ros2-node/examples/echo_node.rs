//! The floor-loc ROS 2 node with a stand-in localizer that answers every frame with one
//! fixed pose: for trying the node against rviz2, `ros2 topic echo /floor/pose` or a bag.
//!
//! ```text
//! cargo run -p floor-ros2-node --example echo_node -- [--domain N] [--network loopback|all|IP,IP..]
//!     [--image-topic /floor_camera/image_raw] [--pose X,Y,YAW] [--seconds S]
//! ```
//!
//! Loopback only unless `--network` says otherwise (`all`: standard DDS discovery on every
//! interface, as a stock ROS 2 node does; or a comma-separated list of this host's addresses).
//! The domain defaults to `ROS_DOMAIN_ID`, else 0. Runs until killed, or for `--seconds`.

#[path = "support/stderr_log.rs"]
mod stderr_log;

use std::{
    net::IpAddr,
    process::ExitCode,
    sync::{
        Arc,
        atomic::{AtomicBool, Ordering},
    },
    time::Duration,
};

use floor_graph::Pose2;
use floor_ros2::GreyImage;
use floor_ros2_node::{Fix, Localize, Network, NodeConfig, Prior};

/// Always the same fix; a prior moves it.
struct FixedPose(Pose2);

impl Localize for FixedPose {
    fn locate(&mut self, stamp_ns: i64, image: GreyImage, prior: Option<Prior>) -> Option<Fix> {
        if let Some(p) = prior {
            log::info!(
                "prior ({:.3}, {:.3}, {:.3}): answering with it from now on",
                p.pose.x,
                p.pose.y,
                p.pose.yaw
            );
            self.0 = p.pose;
        }
        let (w, h) = image.dimensions();
        log::debug!("frame {w}x{h} at {stamp_ns} ns");
        Some(Fix {
            pose: self.0,
            covariance: [[1e-8, 0.0, 0.0], [0.0, 1e-8, 0.0], [0.0, 0.0, 1e-6]],
        })
    }
}

fn parse_network(s: &str) -> Result<Network, String> {
    match s {
        "loopback" => Ok(Network::Loopback),
        "all" => Ok(Network::AllInterfaces),
        list => list
            .split(',')
            .map(|a| {
                a.parse::<IpAddr>()
                    .map_err(|e| format!("--network {a}: {e}"))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Network::Interfaces),
    }
}

fn parse_pose(s: &str) -> Result<Pose2, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.parse::<f64>().map_err(|e| format!("--pose {s}: {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, yaw] => Ok(Pose2::new(x, y, yaw)),
        _ => Err(format!("--pose {s}: expected X,Y,YAW")),
    }
}

fn main() -> ExitCode {
    stderr_log::init();
    let mut config = NodeConfig {
        domain_id: std::env::var("ROS_DOMAIN_ID")
            .ok()
            .and_then(|d| d.parse().ok())
            .unwrap_or(0),
        ..NodeConfig::default()
    };
    let mut pose = Pose2::new(1.0, 2.0, 0.5);
    let mut seconds = None;
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args.next().unwrap_or_default();
        let parsed = match flag.as_str() {
            "--domain" => value
                .parse()
                .map(|d| config.domain_id = d)
                .map_err(|e| format!("--domain: {e}")),
            "--network" => parse_network(&value).map(|n| config.network = n),
            "--image-topic" => {
                config.image_topic = value;
                Ok(())
            }
            "--pose" => parse_pose(&value).map(|p| pose = p),
            "--seconds" => value
                .parse::<f64>()
                .map(|s| seconds = Some(s))
                .map_err(|e| format!("--seconds: {e}")),
            other => Err(format!("unknown argument {other}")),
        };
        if let Err(e) = parsed {
            eprintln!("echo_node: {e}");
            return ExitCode::FAILURE;
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    if let Some(s) = seconds {
        let stop = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs_f64(s.max(0.0)));
            stop.store(true, Ordering::Relaxed);
        });
    }
    match floor_ros2_node::run(&config, FixedPose(pose), &stop) {
        Ok(stats) => {
            println!("{stats:?}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("echo_node: {e}");
            ExitCode::FAILURE
        }
    }
}
