//! The node on DDS: three readers, two writers, one poll loop in the caller's thread.

use core::fmt;
use std::{
    sync::atomic::{AtomicBool, Ordering},
    time::Duration,
};

use floor_ros2::msg::{Image, Odometry, PoseWithCovarianceStamped, TfMessage};
use rustdds::mio1::{Events, Poll, Token};

use crate::{
    Localize, NodeConfig, Stats,
    dds::{Participant, Publisher, Qos, Subscription, TransportError},
    handler::{Handler, Output},
};

const IMAGE: Token = Token(0);
const ODOM: Token = Token(1);
const INITIAL_POSE: Token = Token(2);

/// Depth of the reliable writers (rclcpp's default 10); `/tf` takes tf2's 100.
const POSE_DEPTH: u16 = 10;
const TF_DEPTH: u16 = 100;
/// Odometry is read best effort: it matches a reliable or a best-effort publisher alike.
const ODOM_DEPTH: u16 = 50;

/// Why the node stopped or could not start.
#[derive(Debug)]
#[non_exhaustive]
pub enum NodeError {
    /// The DDS side failed (see [`TransportError`]).
    Transport(TransportError),
    /// The poll that waits for samples failed.
    Poll(std::io::Error),
}

impl fmt::Display for NodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Transport(e) => e.fmt(f),
            Self::Poll(e) => write!(f, "waiting for samples failed: {e}"),
        }
    }
}

impl std::error::Error for NodeError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Transport(e) => Some(e),
            Self::Poll(e) => Some(e),
        }
    }
}

impl From<TransportError> for NodeError {
    fn from(e: TransportError) -> Self {
        Self::Transport(e)
    }
}

/// A running floor-loc ROS 2 node: subscribed and publishing as soon as it is made; it
/// handles samples while [`Node::spin_once`] or [`Node::spin`] runs.
pub struct Node {
    // Fields drop in order: endpoints before their participant.
    images: Subscription<Image>,
    odom: Option<Subscription<Odometry>>,
    initial_pose: Option<Subscription<PoseWithCovarianceStamped>>,
    pose_out: Publisher<PoseWithCovarianceStamped>,
    tf_out: Publisher<TfMessage>,
    handler: Handler,
    poll: Poll,
    events: Events,
    stop_check: Duration,
    participant: Participant,
}

impl fmt::Debug for Node {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Node")
            .field("participant", &self.participant)
            .field("stats", &self.handler.stats)
            .finish()
    }
}

impl Node {
    /// Joins the domain and opens the topics of `config`.
    ///
    /// # Errors
    /// [`NodeError::Transport`] for a bad topic name, a refused network setting or sockets
    /// that cannot be had; [`NodeError::Poll`] if the poll cannot be made.
    pub fn new(config: &NodeConfig) -> Result<Self, NodeError> {
        // Names first, so a typo fails before anything touches the network.
        let topics = [&config.image_topic, &config.pose_topic, &config.tf_topic];
        let optional = [&config.odom_topic, &config.initial_pose_topic];
        for topic in topics.into_iter().chain(optional.into_iter().flatten()) {
            crate::dds::dds_topic_name(topic)?;
        }
        let participant = Participant::new(config.domain_id, &config.network)?;
        let poll = Poll::new().map_err(NodeError::Poll)?;
        let mut images =
            participant.subscription(&config.image_topic, Qos::sensor_data(config.image_depth))?;
        images
            .register(poll.registry(), IMAGE)
            .map_err(NodeError::Poll)?;
        let mut odom = match &config.odom_topic {
            Some(topic) => Some(participant.subscription(topic, Qos::sensor_data(ODOM_DEPTH))?),
            None => None,
        };
        if let Some(odom) = odom.as_mut() {
            odom.register(poll.registry(), ODOM)
                .map_err(NodeError::Poll)?;
        }
        let mut initial_pose = match &config.initial_pose_topic {
            Some(topic) => Some(participant.subscription(topic, Qos::reliable(1))?),
            None => None,
        };
        if let Some(sub) = initial_pose.as_mut() {
            sub.register(poll.registry(), INITIAL_POSE)
                .map_err(NodeError::Poll)?;
        }
        let pose_out = participant.publisher(&config.pose_topic, Qos::reliable(POSE_DEPTH))?;
        let tf_out = participant.publisher(&config.tf_topic, Qos::reliable(TF_DEPTH))?;
        log::info!(
            "floor-loc node: {} -> {} (+ {} from {})",
            config.image_topic,
            config.pose_topic,
            config.tf_topic,
            config.odom_topic.as_deref().unwrap_or("no odometry"),
        );
        Ok(Self {
            images,
            odom,
            initial_pose,
            pose_out,
            tf_out,
            handler: Handler::new(config),
            poll,
            events: Events::with_capacity(16),
            stop_check: config.stop_check,
            participant,
        })
    }

    /// The participant (for its domain and the locators it sees).
    pub fn participant(&self) -> &Participant {
        &self.participant
    }

    /// The counts so far.
    pub fn stats(&self) -> Stats {
        self.handler.stats
    }

    /// Waits up to `timeout` for samples and handles every sample waiting: priors first,
    /// then odometry, then frames in arrival order (each through `localizer`).
    ///
    /// # Errors
    /// [`NodeError::Poll`] if waiting fails for another reason than a signal.
    pub fn spin_once(
        &mut self,
        localizer: &mut dyn Localize,
        timeout: Duration,
    ) -> Result<(), NodeError> {
        match self.poll.poll(&mut self.events, Some(timeout)) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(NodeError::Poll(e)),
        }
        // Events only wake the loop; every reader is drained each time, so a sample whose
        // notification was coalesced with another is not left behind.
        if let Some(sub) = &self.initial_pose {
            while let Some(sample) = sub.take() {
                self.handler.on_initial_pose(sample);
            }
        }
        if let Some(sub) = &self.odom {
            while let Some(sample) = sub.take() {
                let transforms = self.handler.on_odometry(sample);
                self.publish(Output {
                    pose: None,
                    transforms,
                });
            }
        }
        while let Some(sample) = self.images.take() {
            let out = self.handler.on_image(sample, localizer);
            self.publish(out);
        }
        Ok(())
    }

    /// Handles samples until `stop` is set (checked at least every
    /// [`NodeConfig::stop_check`]).
    ///
    /// # Errors
    /// As [`Node::spin_once`].
    pub fn spin(
        &mut self,
        localizer: &mut dyn Localize,
        stop: &AtomicBool,
    ) -> Result<(), NodeError> {
        while !stop.load(Ordering::Relaxed) {
            self.spin_once(localizer, self.stop_check)?;
        }
        Ok(())
    }

    fn publish(&self, out: Output) {
        if let Some(pose) = out.pose
            && let Err(e) = self.pose_out.publish(pose)
        {
            log::warn!("fix not sent: {e}");
        }
        for tf in out.transforms {
            if let Err(e) = self.tf_out.publish(tf) {
                log::warn!("map -> odom not sent: {e}");
            }
        }
    }
}

/// Runs a node with `config` and `localizer` in this thread until `stop` is set; the
/// counts at the end.
///
/// # Errors
/// As [`Node::new`] and [`Node::spin`].
pub fn run(
    config: &NodeConfig,
    mut localizer: impl Localize,
    stop: &AtomicBool,
) -> Result<Stats, NodeError> {
    let mut node = Node::new(config)?;
    node.spin(&mut localizer, stop)?;
    let stats = node.stats();
    log::info!("floor-loc node stopped: {stats:?}");
    Ok(stats)
}
