//! What a node is told: domain, network, topics, queue depths.

use std::time::Duration;

use crate::dds::Network;

/// The node's settings. `NodeConfig::default()` is ROS 2 domain 0, loopback only, the
/// topics of the crate's README.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeConfig {
    /// The DDS domain (`ROS_DOMAIN_ID`).
    pub domain_id: u16,
    /// Which interfaces DDS uses; [`Network::Loopback`] unless set.
    pub network: Network,
    /// `sensor_msgs/Image` in (default `/floor_camera/image_raw`).
    pub image_topic: String,
    /// `geometry_msgs/PoseWithCovarianceStamped` out (default `/floor/pose`).
    pub pose_topic: String,
    /// `tf2_msgs/TFMessage` out, `map -> odom` (default `/tf`).
    pub tf_topic: String,
    /// `nav_msgs/Odometry` in (default `/odom`); `None`: no odometry, no `/tf`.
    pub odom_topic: Option<String>,
    /// `geometry_msgs/PoseWithCovarianceStamped` priors in (default `/initialpose`);
    /// `None`: no priors.
    pub initial_pose_topic: Option<String>,
    /// Keep-last depth of the image reader (rclcpp's sensor-data depth, 5). Frames that
    /// arrive while the localizer is busy wait here, oldest dropped first; 1 means "only
    /// the newest frame".
    pub image_depth: u16,
    /// Odometry samples kept for interpolating to a frame's stamp (default 200: 2 s at
    /// 100 Hz).
    pub odom_history: usize,
    /// Fixes kept waiting for odometry at or after their stamp (default 16). Older ones are
    /// dropped first.
    pub max_pending_tf: usize,
    /// Added to a fix's stamp for the `map -> odom` transform's stamp (AMCL's and
    /// slam_toolbox's `transform_tolerance`): lets tf users look the transform up for a
    /// little while after the frame without extrapolating. Default zero: the frame's stamp.
    pub tf_post_date: Duration,
    /// How often [`crate::run`] looks at its stop flag when no sample arrives (default
    /// 50 ms).
    pub stop_check: Duration,
}

impl Default for NodeConfig {
    fn default() -> Self {
        Self {
            domain_id: 0,
            network: Network::Loopback,
            image_topic: "/floor_camera/image_raw".to_owned(),
            pose_topic: floor_ros2::bag::POSE_TOPIC.to_owned(),
            tf_topic: floor_ros2::bag::TF_TOPIC.to_owned(),
            odom_topic: Some("/odom".to_owned()),
            initial_pose_topic: Some("/initialpose".to_owned()),
            image_depth: 5,
            odom_history: 200,
            max_pending_tf: 16,
            tf_post_date: Duration::ZERO,
            stop_check: Duration::from_millis(50),
        }
    }
}
