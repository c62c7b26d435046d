//! The node's logic without the wire: messages in, messages out. [`crate::Node`] feeds it
//! from DDS; the tests feed it directly.

use std::collections::VecDeque;

use floor_graph::Pose2;
use floor_ros2::{
    convert::{self, ODOM_FRAME},
    image_to_grey,
    msg::{
        Header, Image, Odometry, PoseWithCovariance, PoseWithCovarianceStamped, TfMessage, Time,
    },
};

use crate::{Localize, NodeConfig, Prior};

/// What the node has seen and done since it started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Image messages taken from the reader (good or bad).
    pub images: u64,
    /// Images skipped: not decodable, or not a frame `image_to_grey` accepts.
    pub bad_images: u64,
    /// Frames the localizer returned no fix for.
    pub no_fix: u64,
    /// Fixes refused before publishing (non-finite pose or covariance).
    pub bad_fixes: u64,
    /// Fixes published.
    pub fixes: u64,
    /// Odometry messages taken (good or bad).
    pub odometry: u64,
    /// Odometry messages skipped (not decodable, no yaw, non-finite).
    pub bad_odometry: u64,
    /// `map -> odom` transforms published.
    pub transforms: u64,
    /// Fixes that got no transform: older than the odometry kept, or dropped while waiting.
    pub untransformed: u64,
    /// Priors taken (good or bad).
    pub priors: u64,
    /// Priors skipped (not decodable, not in `map`, no yaw).
    pub bad_priors: u64,
}

/// What one input produced.
#[derive(Debug, Default)]
pub(crate) struct Output {
    pub pose: Option<PoseWithCovarianceStamped>,
    pub transforms: Vec<TfMessage>,
}

/// Logs the 1st, 10th, 100th, ... occurrence of a problem, so a broken stream at camera rate
/// does not flood the log.
fn warn_sparsely(count: u64, what: &str, detail: &dyn std::fmt::Display) {
    if is_power_of_ten(count) {
        log::warn!("{what} ({count} so far): {detail}");
    } else {
        log::debug!("{what}: {detail}");
    }
}

fn is_power_of_ten(mut n: u64) -> bool {
    while n >= 10 && n.is_multiple_of(10) {
        n /= 10;
    }
    n == 1
}

pub(crate) struct Handler {
    /// Odometry `(stamp_ns, odom -> base)`, oldest first, stamps non-decreasing.
    odom: VecDeque<(i64, Pose2)>,
    odom_frame: String,
    /// Fixes `(stamp, pose)` waiting for odometry at or after their stamp, oldest first.
    pending: VecDeque<(Time, Pose2)>,
    prior: Option<Prior>,
    odom_history: usize,
    max_pending: usize,
    tf_post_date_ns: i64,
    publish_tf: bool,
    pub stats: Stats,
}

impl Handler {
    pub fn new(config: &NodeConfig) -> Self {
        Self {
            odom: VecDeque::new(),
            odom_frame: ODOM_FRAME.to_owned(),
            pending: VecDeque::new(),
            prior: None,
            odom_history: config.odom_history.max(2),
            max_pending: config.max_pending_tf,
            tf_post_date_ns: i64::try_from(config.tf_post_date.as_nanos()).unwrap_or(i64::MAX),
            publish_tf: config.odom_topic.is_some(),
            stats: Stats::default(),
        }
    }

    /// One camera message: convert, localize (with the prior, if one came), publish.
    pub fn on_image<E: std::fmt::Display>(
        &mut self,
        message: Result<Image, E>,
        localizer: &mut dyn Localize,
    ) -> Output {
        self.stats.images += 1;
        let image = match message {
            Ok(image) => image,
            Err(e) => {
                self.stats.bad_images += 1;
                warn_sparsely(self.stats.bad_images, "undecodable image skipped", &e);
                return Output::default();
            }
        };
        let stamp = image.header.stamp;
        let grey = match image_to_grey(&image) {
            Ok(grey) => grey,
            Err(e) => {
                self.stats.bad_images += 1;
                warn_sparsely(self.stats.bad_images, "image skipped", &e);
                return Output::default();
            }
        };
        let Some(fix) = localizer.locate(stamp.to_nanos(), grey, self.prior.take()) else {
            self.stats.no_fix += 1;
            log::debug!("no fix for the frame at {} ns", stamp.to_nanos());
            return Output::default();
        };
        let pose = match floor_ros2::fix_to_pose_msg(stamp, &fix.pose, &fix.covariance) {
            Ok(pose) => pose,
            Err(e) => {
                self.stats.bad_fixes += 1;
                warn_sparsely(self.stats.bad_fixes, "fix not published", &e);
                return Output::default();
            }
        };
        self.stats.fixes += 1;
        let mut out = Output {
            pose: Some(pose),
            transforms: Vec::new(),
        };
        if self.publish_tf {
            self.pending.push_back((stamp, fix.pose));
            while self.pending.len() > self.max_pending {
                self.pending.pop_front();
                self.stats.untransformed += 1;
                log::debug!("fix dropped while waiting for odometry");
            }
            self.resolve_pending(&mut out.transforms);
        }
        out
    }

    /// One odometry message: kept for interpolation; transforms for the fixes that waited
    /// for it.
    pub fn on_odometry<E: std::fmt::Display>(
        &mut self,
        message: Result<Odometry, E>,
    ) -> Vec<TfMessage> {
        self.stats.odometry += 1;
        let parsed = message.map_err(|e| e.to_string()).and_then(|odom| {
            convert::pose_to_planar(&odom.pose.pose, "pose.pose")
                .map(|pose| (odom, pose))
                .map_err(|e| e.to_string())
        });
        let (odom, pose) = match parsed {
            Ok(p) => p,
            Err(e) => {
                self.stats.bad_odometry += 1;
                warn_sparsely(self.stats.bad_odometry, "odometry skipped", &e);
                return Vec::new();
            }
        };
        let frame = if odom.header.frame_id.is_empty() {
            ODOM_FRAME
        } else {
            &odom.header.frame_id
        };
        if frame != self.odom_frame {
            log::info!("odometry frame is `{frame}`");
            self.odom_frame = frame.to_owned();
        }
        let t = odom.header.stamp.to_nanos();
        // Usually appended; a late sample goes to its place.
        let at = self.odom.partition_point(|&(s, _)| s <= t);
        self.odom.insert(at, (t, pose));
        while self.odom.len() > self.odom_history {
            self.odom.pop_front();
        }
        let mut out = Vec::new();
        self.resolve_pending(&mut out);
        out
    }

    /// One `/initialpose`: the prior for the next frame.
    pub fn on_initial_pose<E: std::fmt::Display>(
        &mut self,
        message: Result<PoseWithCovarianceStamped, E>,
    ) {
        self.stats.priors += 1;
        let prior = message
            .map_err(|e| e.to_string())
            .and_then(|m| convert::pose_msg_to_planar(&m).map_err(|e| e.to_string()))
            .and_then(|p| {
                if p.frame_id.is_empty() || p.frame_id == convert::MAP_FRAME {
                    Ok(p)
                } else {
                    Err(format!(
                        "frame `{}`, not `{}` (no tf lookups here)",
                        p.frame_id,
                        convert::MAP_FRAME
                    ))
                }
            });
        match prior {
            Ok(p) => {
                log::info!(
                    "prior ({:.3} m, {:.3} m, {:.3} rad) for the next frame",
                    p.pose.x,
                    p.pose.y,
                    p.pose.yaw
                );
                self.prior = Some(p);
            }
            Err(e) => {
                self.stats.bad_priors += 1;
                warn_sparsely(self.stats.bad_priors, "initial pose skipped", &e);
            }
        }
    }

    /// Publishes `map -> odom` for every waiting fix that odometry now brackets; drops
    /// fixes older than the odometry kept.
    fn resolve_pending(&mut self, out: &mut Vec<TfMessage>) {
        let Some(&(newest, _)) = self.odom.back() else {
            return;
        };
        while let Some(&(stamp, fix)) = self.pending.front() {
            let t = stamp.to_nanos();
            if t > newest {
                break; // waits for odometry to catch up
            }
            self.pending.pop_front();
            let Some(odom_base) = self.odometry_at(t) else {
                self.stats.untransformed += 1;
                log::debug!("fix at {t} ns is older than the odometry kept: no transform");
                continue;
            };
            match self.map_odom(stamp, &fix, &odom_base) {
                Ok(tf) => {
                    self.stats.transforms += 1;
                    out.push(tf);
                }
                Err(e) => {
                    self.stats.untransformed += 1;
                    log::debug!("no transform for the fix at {t} ns: {e}");
                }
            }
        }
    }

    /// The odometry pose at `t`, interpolated between the samples around it.
    fn odometry_at(&self, t: i64) -> Option<Pose2> {
        let after = self.odom.partition_point(|&(s, _)| s < t);
        let &(tb, ref pb) = self.odom.get(after)?;
        if tb == t {
            return Some(*pb);
        }
        let &(ta, ref pa) = self.odom.get(after.checked_sub(1)?)?;
        convert::interpolate_pose((ta, pa), (tb, pb), t)
    }

    fn map_odom(&self, stamp: Time, fix: &Pose2, odom_base: &Pose2) -> Result<TfMessage, String> {
        let tf_stamp = Time::from_nanos(stamp.to_nanos().saturating_add(self.tf_post_date_ns))
            .ok_or("stamp out of range")?;
        let odometry = Odometry {
            header: Header {
                stamp,
                frame_id: self.odom_frame.clone(),
            },
            pose: PoseWithCovariance {
                pose: convert::planar_to_pose(odom_base),
                ..PoseWithCovariance::default()
            },
            ..Odometry::default()
        };
        convert::map_odom_tf(tf_stamp, fix, &odometry).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests;
