//! What a survey did, for the user: stderr text and JSON.

use core::fmt;

use serde::Serialize;

use crate::adjust::{CameraFreedom, Perturbation};
use crate::register::{LinkKind, Rejection};

/// Why a frame has no pose.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "reason", content = "detail")]
pub enum DropReason {
    /// The image could not be read or SIFT refused it.
    Unreadable(String),
    /// Fewer keypoints than a verified pair needs.
    TooFewKeypoints(usize),
    /// No verified pair (or odometry) ties it to the mapped part of the survey.
    NotConnected,
}

/// A frame left out of the map.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DroppedFrame {
    /// Index in the dataset.
    pub frame: usize,
    /// Why.
    #[serde(flatten)]
    pub reason: DropReason,
}

/// One pair's fit after the adjustment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PairResidual {
    /// The earlier frame.
    pub from: usize,
    /// The later frame.
    pub to: usize,
    /// How it was found.
    pub kind: LinkKind,
    /// Inlier correspondences.
    pub inliers: usize,
    /// RMS residual of its correspondences under the adjusted poses, pixels.
    pub rms_px: f64,
}

/// A pair refused after it had been tried.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RejectedPair {
    /// The earlier frame.
    pub from: usize,
    /// The later frame.
    pub to: usize,
    /// How it was found.
    pub kind: LinkKind,
    /// Why it was refused.
    pub reason: Rejection,
}

/// Wall-clock seconds per stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StageSeconds {
    /// SIFT on every frame.
    pub features: f64,
    /// Registering each frame with the next few.
    pub sequential: f64,
    /// Finding and verifying loop closures.
    pub loop_closure: f64,
    /// The joint adjustments.
    pub adjustment: f64,
    /// Everything.
    pub total: f64,
}

/// What the adjustment made of the frames' cameras.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CameraPerturbations {
    /// What was estimated per frame.
    pub freedom: CameraFreedom,
    /// Focal length the tilts are measured with, pixels.
    pub focal_px: f64,
    /// RMS over the posed frames of the tilt (angle of the axis from the floor normal),
    /// degrees.
    pub tilt_rms_deg: f64,
    /// The largest tilt, degrees.
    pub tilt_max_deg: f64,
    /// RMS of the relative height change (the scale term).
    pub height_rms: f64,
    /// The largest relative height change, in absolute value.
    pub height_max: f64,
}

impl Default for CameraPerturbations {
    fn default() -> Self {
        Self {
            freedom: CameraFreedom::Rigid,
            focal_px: 0.0,
            tilt_rms_deg: 0.0,
            tilt_max_deg: 0.0,
            height_rms: 0.0,
            height_max: 0.0,
        }
    }
}

impl CameraPerturbations {
    /// The statistics of `perturbations`.
    pub fn of<'a>(
        freedom: CameraFreedom,
        perturbations: impl Iterator<Item = &'a Perturbation>,
        focal_px: f64,
    ) -> Self {
        let mut out = Self {
            freedom,
            focal_px,
            ..Self::default()
        };
        let (mut n, mut t2, mut h2) = (0usize, 0.0, 0.0);
        for p in perturbations {
            let t = p.tilt_rad(focal_px).to_degrees();
            n += 1;
            t2 += t * t;
            h2 += p.scale * p.scale;
            out.tilt_max_deg = out.tilt_max_deg.max(t);
            out.height_max = out.height_max.max(p.scale.abs());
        }
        let n = n.max(1) as f64;
        out.tilt_rms_deg = (t2 / n).sqrt();
        out.height_rms = (h2 / n).sqrt();
        out
    }
}

/// The survey's account of itself.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SurveyReport {
    /// Frames in the survey.
    pub frames: usize,
    /// Frames with a pose.
    pub posed: usize,
    /// Frames without one, and why.
    pub dropped: Vec<DroppedFrame>,
    /// Connected parts the verified pairs (and odometry) split the survey into, counting
    /// single frames; the largest is kept.
    pub components: usize,
    /// Verified pairs close in the sequence, used in the final adjustment.
    pub sequential_pairs: usize,
    /// Verified loop closures used in the final adjustment.
    pub loop_closures: usize,
    /// Loop-closure candidates tried.
    pub loop_candidates: usize,
    /// Appearance candidates between otherwise unconnected parts tried.
    pub retrieval_candidates: usize,
    /// Verified appearance closures that joined parts (counted in `loop_closures` too).
    pub retrieval_closures: usize,
    /// Sequential pairs tried.
    pub sequential_candidates: usize,
    /// Odometry priors used.
    pub odometry_priors: usize,
    /// Anchors (frames with known poses) used.
    pub anchors: usize,
    /// Inlier correspondences in the final adjustment.
    pub correspondences: usize,
    /// RMS of all correspondence residuals after the adjustment, pixels.
    pub residual_rms_px: f64,
    /// The same in millimetres on the floor.
    pub residual_rms_mm: f64,
    /// The pairs with the largest RMS residual, worst first.
    pub worst_pairs: Vec<PairResidual>,
    /// Verified pairs refused as inconsistent or as outliers of the adjustment (the failed
    /// registrations are only counted, in `unregistered_pairs`).
    pub rejected_pairs: Vec<RejectedPair>,
    /// Pairs tried that did not register.
    pub unregistered_pairs: usize,
    /// Gauss-Newton steps of the final adjustment.
    pub adjustment_iterations: usize,
    /// Metres per pixel used.
    pub metres_per_pixel: f64,
    /// The frames' estimated tilts and height changes.
    pub camera: CameraPerturbations,
    /// Time per stage.
    pub seconds: StageSeconds,
}

impl fmt::Display for SurveyReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "survey: {} of {} frames posed, {} dropped, {} part(s)",
            self.posed,
            self.frames,
            self.dropped.len(),
            self.components
        )?;
        writeln!(
            f,
            "  pairs: {} sequential of {} tried, {} loop closures of {} candidates ({} by appearance of {} between parts), {} did not register, {} refused",
            self.sequential_pairs,
            self.sequential_candidates,
            self.loop_closures,
            self.loop_candidates + self.retrieval_candidates,
            self.retrieval_closures,
            self.retrieval_candidates,
            self.unregistered_pairs,
            self.rejected_pairs.len()
        )?;
        writeln!(
            f,
            "  adjustment: {} correspondences, residual RMS {:.3} px = {:.4} mm, {} steps; {} anchors, {} odometry priors",
            self.correspondences,
            self.residual_rms_px,
            self.residual_rms_mm,
            self.adjustment_iterations,
            self.anchors,
            self.odometry_priors
        )?;
        let c = &self.camera;
        if c.freedom != CameraFreedom::Rigid {
            writeln!(
                f,
                "  camera per frame ({:?}): tilt RMS {:.3} deg, max {:.3} deg (focal {:.0} px); height change RMS {:.2} %, max {:.2} %",
                c.freedom,
                c.tilt_rms_deg,
                c.tilt_max_deg,
                c.focal_px,
                100.0 * c.height_rms,
                100.0 * c.height_max
            )?;
        }
        for p in self.worst_pairs.iter().take(3) {
            writeln!(
                f,
                "  worst pair {} - {} ({:?}): {:.3} px RMS over {} inliers",
                p.from, p.to, p.kind, p.rms_px, p.inliers
            )?;
        }
        for d in self.dropped.iter().take(5) {
            writeln!(f, "  dropped frame {}: {:?}", d.frame, d.reason)?;
        }
        if self.dropped.len() > 5 {
            writeln!(f, "  ... and {} more dropped", self.dropped.len() - 5)?;
        }
        let s = &self.seconds;
        write!(
            f,
            "  time: features {:.1} s, sequential {:.1} s, loop closure {:.1} s, adjustment {:.1} s, total {:.1} s",
            s.features, s.sequential, s.loop_closure, s.adjustment, s.total
        )
    }
}
