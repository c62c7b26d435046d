//! `floor node`: the ROS 2 node (floor-ros2-node) with floor-loc's tracked frame localizer
//! behind it: `sensor_msgs/Image` in, `/floor/pose` and `map -> odom` out, `/initialpose` in.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use clap::Args;
use floor_io::{DatasetMeta, Pose2};
use floor_loc::{Frame, FrameLocalizer, Tracker, TrackingConfig};
use floor_ros2::image::GreyImage;
use floor_ros2_node::{Fix, Localize, Network, NodeConfig, Prior};

use crate::CliError;
use crate::localizing::{LocateArgs, localizer_error};
use crate::map_file::{map_file_error, read_map};

/// Arguments of `floor node`.
#[derive(Debug, Args)]
pub struct NodeArgs {
    /// The map file.
    #[arg(long)]
    pub map: PathBuf,
    /// A `dataset.toml` describing the camera and its mount; default: the map's camera at
    /// the robot's origin.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// The ROS domain.
    #[arg(long, default_value_t = 0)]
    pub domain: u16,
    /// Standard DDS discovery on every interface (multicast); the default stays on
    /// 127.0.0.1, unicast only, as `ROS_LOCALHOST_ONLY=1` does.
    #[arg(long)]
    pub all_interfaces: bool,
    /// The image topic.
    #[arg(long, default_value = "/floor_camera/image_raw")]
    pub image_topic: String,
    /// Odometry (`nav_msgs/Odometry`) for the `map -> odom` transform.
    #[arg(long)]
    pub odom_topic: Option<String>,
    /// Every frame a kidnapped-robot solution: no tracking.
    #[arg(long)]
    pub no_tracking: bool,
    /// Localizer options.
    #[command(flatten)]
    pub locate: LocateArgs,
}

/// floor-loc's frame localizer and tracker as the node drives them.
struct Tracked<'a> {
    localizer: FrameLocalizer<'a>,
    tracker: Option<Tracker>,
    mount: Pose2,
}

impl Localize for Tracked<'_> {
    fn locate(&mut self, stamp_ns: i64, image: GreyImage, prior: Option<Prior>) -> Option<Fix> {
        let t = stamp_ns as f64 * 1e-9;
        let frame = match &image {
            GreyImage::Eight(g) => Frame::grey8(g.as_raw(), g.width(), g.height()),
            GreyImage::Sixteen(g) => Frame::grey16(g.as_raw(), g.width(), g.height()),
        };
        let frame = match frame {
            Ok(f) => f,
            Err(e) => {
                log::warn!("frame at {t:.3} s refused: {e}");
                return None;
            }
        };
        let located = match &mut self.tracker {
            Some(tracker) => {
                if let Some(p) = prior {
                    // An operator's initial pose of base_link: search around its camera.
                    tracker.set_pose(t, p.pose.compose(&self.mount));
                }
                tracker.step(&mut self.localizer, t, &frame).located
            }
            None => self.localizer.locate(&frame),
        };
        if let Some(failure) = &located.failure {
            log::debug!("frame at {t:.3} s: {failure}");
        }
        located.ok_fix().map(|f| Fix {
            pose: f.pose,
            covariance: f.covariance,
        })
    }
}

/// Runs `floor node` until interrupted.
///
/// # Errors
/// The map, model or camera is refused, or the DDS participant cannot be made.
pub fn run(args: &NodeArgs) -> Result<(), CliError> {
    let map = read_map("--map", &args.map)?;
    let map_name = format!("--map {}", args.map.display());
    let model = args.locate.load_model()?;
    let meta = match &args.camera {
        Some(path) => floor_io::dataset::read_meta(path)?,
        None => DatasetMeta::new(
            floor_db::Map::parse(&map)
                .map_err(|e| map_file_error(&map_name, e))?
                .camera(),
        ),
    };
    let options = floor_loc::Options {
        time_embedding: false,
        ..args.locate.options()
    };
    let localizer = FrameLocalizer::new(&map, &model.bytes, meta.camera, meta.mount, options)
        .map_err(|e| localizer_error(e, &map_name, &map, &model))?;
    let config = NodeConfig {
        domain_id: args.domain,
        network: if args.all_interfaces {
            Network::AllInterfaces
        } else {
            Network::Loopback
        },
        image_topic: args.image_topic.clone(),
        odom_topic: args.odom_topic.clone(),
        ..NodeConfig::default()
    };
    let tracked = Tracked {
        localizer,
        tracker: (!args.no_tracking).then(|| Tracker::new(TrackingConfig::default())),
        mount: meta.mount,
    };
    let stop = AtomicBool::new(false);
    eprintln!(
        "floor node: {} on domain {}, poses on {}; Ctrl-C stops",
        config.image_topic, config.domain_id, config.pose_topic
    );
    let stats = floor_ros2_node::run(&config, tracked, &stop)?;
    eprintln!(
        "floor node stopped: {} images ({} unreadable), {} fixes published ({} frames without a \
         fix, {} fixes refused), {} odometry messages ({} unreadable), {} map -> odom transforms \
         ({} fixes without one), {} initial poses ({} unreadable)",
        stats.images,
        stats.bad_images,
        stats.fixes,
        stats.no_fix,
        stats.bad_fixes,
        stats.odometry,
        stats.bad_odometry,
        stats.transforms,
        stats.untransformed,
        stats.priors,
        stats.bad_priors
    );
    Ok(())
}
