//! [`Tracker`]: a stream of frames localized with the previous fix and a constant-velocity
//! prediction restricting the search, and a global relocalization whenever the tracked fix
//! fails or disagrees with the prediction.

use floor_graph::{Pose2, wrap_angle};
use floor_localize::{Prediction, Prior};

use crate::frame::Frame;
use crate::localizer::FrameLocalizer;
use crate::located::{Located, Search};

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
    /// Guided matching once the velocity is known: each keypoint is compared only with the
    /// map keypoints within this position error of where the prediction puts it, metres (plus
    /// `guide_yaw_rad`). A prediction worse than that fails to verify and the frame is
    /// relocalized globally; `None` matches exhaustively.
    pub guide_m: Option<f64>,
    /// As `guide_m`, the yaw error allowed for, radians.
    pub guide_yaw_rad: f64,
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
            guide_m: Some(0.002),
            guide_yaw_rad: 2f64.to_radians(),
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

    /// What the frame taken at `t` is searched with: the prediction, the images to verify,
    /// the guide for matching and the gate its fix must pass; `None` for a global search.
    fn plan(&self, t: f64) -> Option<Plan> {
        let predicted = self.predict(t)?;
        let s = self.state?;
        let dt = t - s.t;
        let known = s.velocity.is_some();
        let c = &self.config;
        // Without a velocity the prediction is the last pose: the camera may have moved as
        // far as its top speed allows, and matching is not guided.
        let (gate_m, gate_yaw_rad, reach) = if known {
            (c.gate_m, c.gate_yaw_rad, 0.0)
        } else {
            let reach = c.max_speed_mps * dt;
            (
                c.gate_m + reach,
                c.gate_yaw_rad + c.max_turn_rps * dt,
                reach,
            )
        };
        Some(Plan {
            predicted,
            prior: Prior {
                x: predicted.x,
                y: predicted.y,
                radius: c.radius_m + reach,
            },
            guide: c.guide_m.filter(|_| known).map(|position_m| Prediction {
                camera_pose: predicted,
                position_m,
                yaw_rad: c.guide_yaw_rad,
            }),
            bound: Prediction {
                camera_pose: predicted,
                position_m: gate_m,
                yaw_rad: gate_yaw_rad,
            },
            gate_m,
            gate_yaw_rad,
        })
    }

    /// Takes in the answer for the frame at `t`: a fix (`pose`, found by `mode`) or none.
    fn update(&mut self, t: f64, mode: Mode, pose: Option<Pose2>) {
        match pose {
            Some(pose) => {
                // A velocity only from two consecutive tracked fixes; a relocalization starts
                // over from the top-speed bound.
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
            }
            // Lost for longer than a prediction bridges (or time went backwards).
            None if self.predict(t).is_none() => self.state = None,
            None => {}
        }
    }

    /// Localizes the frame taken at `t` seconds.
    pub fn step(
        &mut self,
        localizer: &mut FrameLocalizer<'_>,
        t: f64,
        frame: &Frame<'_>,
    ) -> Tracked {
        let plan = self.plan(t);
        let located = match &plan {
            None => localizer.locate(frame),
            Some(plan) => {
                let guide = match plan.guide {
                    None if localizer.uses_landmarks() => Some(plan.bound),
                    guide => guide,
                };
                localizer.track(frame, &plan.prior, guide.as_ref(), |fix| {
                    plan.admits(&fix.camera_pose)
                })
            }
        };
        let mode = match (located.ok_fix(), located.search, &plan) {
            (None, _, _) => Mode::Lost,
            (Some(_), Search::Tracked, _) => Mode::Tracked,
            (Some(_), _, Some(_)) => Mode::Relocalized,
            (Some(_), _, None) => Mode::Global,
        };
        self.update(t, mode, located.ok_fix().map(|f| f.camera_pose));
        if mode == Mode::Relocalized {
            log::info!("relocalized at t = {t:.3} s: the tracked search failed or disagreed");
        }
        Tracked {
            located,
            mode,
            prediction: plan.map(|p| p.predicted),
        }
    }
}

/// How one tracked frame is searched.
#[derive(Clone, Copy, Debug)]
struct Plan {
    predicted: Pose2,
    prior: Prior,
    guide: Option<Prediction>,
    /// The prediction with the gate's error: what a landmark search needs when there is no
    /// guide yet (it has no nearby images to verify, only the view it predicts).
    bound: Prediction,
    gate_m: f64,
    gate_yaw_rad: f64,
}

impl Plan {
    /// Whether a tracked fix at camera pose `q` agrees with the prediction.
    fn admits(&self, q: &Pose2) -> bool {
        let p = self.predicted;
        (q.x - p.x).hypot(q.y - p.y) <= self.gate_m
            && wrap_angle(q.yaw - p.yaw).abs() <= self.gate_yaw_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Pose2, b: Pose2) -> bool {
        (a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12 && (a.yaw - b.yaw).abs() < 1e-12
    }

    #[test]
    fn without_a_state_every_frame_is_a_global_search() {
        let tracker = Tracker::new(TrackingConfig::default());
        assert!(tracker.predict(0.0).is_none());
        assert!(tracker.plan(0.0).is_none());
    }

    #[test]
    fn an_initial_pose_is_searched_around_within_the_top_speed() {
        let c = TrackingConfig::default();
        let mut tracker = Tracker::new(c);
        let start = Pose2::new(1.0, 2.0, 0.5);
        tracker.set_pose(10.0, start);
        let plan = tracker.plan(10.1).unwrap();
        assert!(close(plan.predicted, start));
        // 0.1 s at 2 m/s: 0.2 m more radius and gate, 2 rad more yaw gate, no guide.
        assert!((plan.prior.radius - (c.radius_m + 0.2)).abs() < 1e-12);
        assert!((plan.gate_m - (c.gate_m + 0.2)).abs() < 1e-12);
        assert!((plan.gate_yaw_rad - (c.gate_yaw_rad + 2.0)).abs() < 1e-12);
        assert!(plan.guide.is_none());
        // Past the longest gap, or back in time: global.
        assert!(tracker.plan(10.0 + c.max_gap_s + 0.01).is_none());
        assert!(tracker.plan(9.99).is_none());
        tracker.reset();
        assert!(tracker.plan(10.1).is_none());
    }

    #[test]
    fn two_tracked_fixes_give_a_velocity_a_guide_and_the_tight_gate() {
        let c = TrackingConfig::default();
        let mut tracker = Tracker::new(c);
        tracker.update(0.0, Mode::Global, Some(Pose2::new(0.0, 0.0, 3.1)));
        // Yaw across the +-pi seam: the turn is +0.1 rad, not -2 pi + 0.1.
        let yaw = wrap_angle(3.2);
        tracker.update(0.1, Mode::Tracked, Some(Pose2::new(0.01, -0.02, yaw)));
        let plan = tracker.plan(0.2).unwrap();
        assert!(close(
            Pose2::new(
                plan.predicted.x,
                plan.predicted.y,
                wrap_angle(plan.predicted.yaw)
            ),
            Pose2::new(0.02, -0.04, wrap_angle(3.3))
        ));
        assert_eq!((plan.gate_m, plan.gate_yaw_rad), (c.gate_m, c.gate_yaw_rad));
        assert_eq!(plan.prior.radius, c.radius_m);
        let guide = plan.guide.unwrap();
        assert_eq!(guide.position_m, c.guide_m.unwrap());
        assert!(close(guide.camera_pose, plan.predicted));
        // The gate: a fix 4 mm off passes, 6 mm or 11 degrees off does not.
        let p = plan.predicted;
        assert!(plan.admits(&Pose2::new(p.x + 0.004, p.y, p.yaw)));
        assert!(!plan.admits(&Pose2::new(p.x + 0.006, p.y, p.yaw)));
        assert!(!plan.admits(&Pose2::new(p.x, p.y, p.yaw + 11f64.to_radians())));
        // Without guided matching configured, none.
        let unguided = Tracker {
            config: TrackingConfig { guide_m: None, ..c },
            ..tracker.clone()
        };
        assert!(unguided.plan(0.2).unwrap().guide.is_none());
    }

    #[test]
    fn a_relocalization_forgets_the_velocity_and_a_long_loss_the_pose() {
        let c = TrackingConfig::default();
        let mut tracker = Tracker::new(c);
        tracker.update(0.0, Mode::Global, Some(Pose2::new(0.0, 0.0, 0.0)));
        tracker.update(0.1, Mode::Tracked, Some(Pose2::new(0.01, 0.0, 0.0)));
        tracker.update(0.2, Mode::Relocalized, Some(Pose2::new(5.0, 5.0, 1.0)));
        let plan = tracker.plan(0.3).unwrap();
        assert!(close(plan.predicted, Pose2::new(5.0, 5.0, 1.0)));
        assert!(plan.guide.is_none(), "no velocity after a jump");
        // A lost frame keeps the last pose while the gap is bridged...
        tracker.update(0.3, Mode::Lost, None);
        assert!(tracker.plan(0.4).is_some());
        // ...and forgets it after.
        tracker.update(0.2 + c.max_gap_s + 0.1, Mode::Lost, None);
        assert!(tracker.plan(0.2 + c.max_gap_s + 0.2).is_none());
    }
}
