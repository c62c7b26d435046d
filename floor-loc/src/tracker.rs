//! [`Tracker`]: a stream of frames localized with the previous fix and a constant-velocity
//! prediction restricting the search, and a global relocalization whenever the tracked fix
//! fails or disagrees with the prediction.

use floor_graph::{Pose2, wrap_angle};
use floor_localize::Prior;

use crate::frame::Frame;
use crate::localizer::{FrameLocalizer, Located, Search};

/// How a [`Tracker`] predicts and when it stops trusting the prediction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingConfig {
    /// Map images whose camera position lies within this distance of the predicted one are
    /// verified, metres. About half a footprint finds the overlapping ones.
    pub radius_m: f64,
    /// A tracked fix farther than this from the prediction is not believed (the robot was
    /// kidnapped, or the fix is wrong): the frame is localized against the whole map, metres.
    pub gate_m: f64,
    /// As `gate_m`, for the yaw, radians.
    pub gate_yaw_rad: f64,
    /// The fastest the camera moves, metres per second: bounds the prediction's error while
    /// the velocity is not known yet (the first frame after a global fix).
    pub max_speed_mps: f64,
    /// The fastest it turns, radians per second.
    pub max_turn_rps: f64,
    /// The longest gap between fixes a prediction bridges, seconds; after it, the next frame
    /// is a global search.
    pub max_gap_s: f64,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            radius_m: 0.06,
            gate_m: 0.005,
            gate_yaw_rad: 10f64.to_radians(),
            max_speed_mps: 2.0,
            max_turn_rps: 20.0,
            max_gap_s: 0.5,
        }
    }
}

/// What a tracked frame's answer came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Placed by the images nearest the prediction, within the gate.
    Tracked,
    /// The tracked search failed or disagreed; the whole map placed the frame.
    Relocalized,
    /// No prediction (the first frame, after a gap or a loss); the whole map placed it.
    Global,
    /// Not placed.
    Lost,
}

impl Mode {
    /// `tracked`, `relocalized`, `global`, `lost`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Tracked => "tracked",
            Self::Relocalized => "relocalized",
            Self::Global => "global",
            Self::Lost => "lost",
        }
    }
}

/// One tracked frame.
#[derive(Clone, Debug)]
pub struct Tracked {
    /// The frame's answer.
    pub located: Located,
    /// How it was found.
    pub mode: Mode,
    /// The predicted camera pose, if there was one.
    pub prediction: Option<Pose2>,
}

#[derive(Clone, Copy, Debug)]
struct State {
    t: f64,
    pose: Pose2,
    /// Metres and radians per second; `None` until two consecutive fixes agree.
    velocity: Option<[f64; 3]>,
}

/// Tracking state over a stream; frames must come in time order.
#[derive(Clone, Debug, Default)]
pub struct Tracker {
    config: TrackingConfig,
    state: Option<State>,
}

impl Tracker {
    /// A tracker with no state (its first frame is a global search).
    pub fn new(config: TrackingConfig) -> Self {
        Self {
            config,
            state: None,
        }
    }

    /// Forgets the state: the next frame is a global search.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Sets the camera pose at time `t` from outside (an operator's initial pose): the next
    /// frame is searched around it, the velocity unknown.
    pub fn set_pose(&mut self, t: f64, camera_pose: Pose2) {
        self.state = Some(State {
            t,
            pose: camera_pose,
            velocity: None,
        });
    }

    /// The camera pose predicted for time `t`, if the state is recent enough.
    pub fn predict(&self, t: f64) -> Option<Pose2> {
        let s = self.state?;
        let dt = t - s.t;
        let bridged = (0.0..=self.config.max_gap_s).contains(&dt);
        if !bridged {
            return None;
        }
        let [vx, vy, w] = s.velocity.unwrap_or([0.0; 3]);
        Some(Pose2::new(
            s.pose.x + vx * dt,
            s.pose.y + vy * dt,
            s.pose.yaw + w * dt,
        ))
    }

    /// Localizes the frame taken at `t` seconds.
    pub fn step(
        &mut self,
        localizer: &mut FrameLocalizer<'_>,
        t: f64,
        frame: &Frame<'_>,
    ) -> Tracked {
        let prediction = self.predict(t);
        let located = match prediction {
            None => localizer.locate(frame),
            Some(p) => {
                let dt = self.state.map_or(0.0, |s| t - s.t);
                let known = self.state.is_some_and(|s| s.velocity.is_some());
                let c = &self.config;
                // Without a velocity the prediction is the last pose: the camera may have
                // moved as far as its top speed allows.
                let (gate, gate_yaw) = if known {
                    (c.gate_m, c.gate_yaw_rad)
                } else {
                    (
                        c.gate_m + c.max_speed_mps * dt,
                        c.gate_yaw_rad + c.max_turn_rps * dt,
                    )
                };
                let prior = Prior {
                    x: p.x,
                    y: p.y,
                    radius: c.radius_m + if known { 0.0 } else { c.max_speed_mps * dt },
                };
                localizer.track(frame, &prior, |fix| {
                    let q = fix.camera_pose;
                    (q.x - p.x).hypot(q.y - p.y) <= gate
                        && wrap_angle(q.yaw - p.yaw).abs() <= gate_yaw
                })
            }
        };
        let mode = match (located.ok_fix(), located.search, prediction) {
            (None, _, _) => Mode::Lost,
            (Some(_), Search::Tracked, _) => Mode::Tracked,
            (Some(_), _, Some(_)) => Mode::Relocalized,
            (Some(_), _, None) => Mode::Global,
        };
        if let Some(fix) = located.ok_fix() {
            let pose = fix.camera_pose;
            let velocity = match (mode, self.state) {
                (Mode::Tracked, Some(s)) if t > s.t => {
                    let dt = t - s.t;
                    Some([
                        (pose.x - s.pose.x) / dt,
                        (pose.y - s.pose.y) / dt,
                        wrap_angle(pose.yaw - s.pose.yaw) / dt,
                    ])
                }
                _ => None,
            };
            self.state = Some(State { t, pose, velocity });
        } else if self.predict(t).is_none() {
            // Lost for longer than a prediction bridges (or time went backwards).
            self.state = None;
        }
        if mode == Mode::Relocalized {
            log::info!("relocalized at t = {t:.3} s: the tracked search failed or disagreed");
        }
        Tracked {
            located,
            mode,
            prediction,
        }
    }
}
