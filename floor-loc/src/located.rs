//! A frame's answer ([`Located`]): the fix or the [`Failure`], the [`Timings`] of each stage
//! and the [`Search`] it came from.

use core::fmt;

use floor_graph::Pose2;
use floor_localize::Fix;

/// Why a frame has no pose.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Failure {
    /// The frame is not usable: wrong size, a buffer the detector refuses, a keypoint the
    /// graph refuses. Says what.
    BadInput(String),
    /// SIFT found fewer keypoints than a graph needs (a blank, dark or blurred frame).
    TooFewKeypoints {
        /// Keypoints found (after rectification).
        found: usize,
    },
    /// No retrieved map image gave a verified fit.
    NoVerifiedCandidate,
    /// Verified fits disagree on the place.
    Ambiguous,
}

impl Failure {
    /// A short machine-readable name: `bad_input`, `too_few_keypoints`,
    /// `no_verified_candidate`, `ambiguous`.
    pub const fn code(&self) -> &'static str {
        match self {
            Self::BadInput(_) => "bad_input",
            Self::TooFewKeypoints { .. } => "too_few_keypoints",
            Self::NoVerifiedCandidate => "no_verified_candidate",
            Self::Ambiguous => "ambiguous",
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadInput(what) => write!(f, "bad input: {what}"),
            Self::TooFewKeypoints { found } => write!(f, "too few keypoints ({found})"),
            Self::NoVerifiedCandidate => f.write_str("no verified candidate"),
            Self::Ambiguous => f.write_str("ambiguous candidates"),
        }
    }
}

/// Seconds spent per stage of one frame, on the calling thread.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Grey conversion, SIFT and rectification.
    pub features_s: f64,
    /// Building the graph.
    pub graph_s: f64,
    /// The embedding alone, measured separately (0 unless [`Options::time_embedding`](crate::Options::time_embedding)).
    pub embed_s: f64,
    /// Graph to pose: retrieval (embedding, search), matching, fits, fusion.
    pub locate_s: f64,
}

impl Timings {
    /// Image to pose: features, graph and graph to pose (the separate embedding timing is
    /// inside `locate_s` already).
    pub fn total_s(&self) -> f64 {
        self.features_s + self.graph_s + self.locate_s
    }
}

/// How the pose of a frame was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Search {
    /// The whole map (a kidnapped-robot solution).
    Global,
    /// Only map images within a prior's radius, ranked by the retrieval strategy.
    Near,
    /// The map images nearest a predicted pose, verified directly (tracking).
    Tracked,
}

/// One frame's answer.
#[derive(Clone, Debug)]
pub struct Located {
    /// The Localizer's fix when the pose stage ran (`fix.status` says whether it placed the
    /// frame); `fix.pose` is the query robot's `base_link` (the query camera's own mount).
    pub fix: Option<Fix>,
    /// Why the frame has no pose; `None` exactly when `fix` is `Some` with `Status::Ok`.
    pub failure: Option<Failure>,
    /// Keypoints found (after rectification).
    pub keypoints: usize,
    /// Time per stage.
    pub timings: Timings,
    /// The search the answer came from (the last one tried).
    pub search: Search,
}

impl Located {
    /// The `base_link` pose, if the frame was placed.
    pub fn pose(&self) -> Option<Pose2> {
        self.ok_fix().map(|f| f.pose)
    }

    /// The fix, if the frame was placed.
    pub fn ok_fix(&self) -> Option<&Fix> {
        self.fix.as_ref().filter(|f| f.status.is_ok())
    }

    /// A frame without a fix: `failure` says why.
    pub(crate) fn failed(failure: Failure, keypoints: usize, timings: Timings) -> Self {
        Self {
            fix: None,
            failure: Some(failure),
            keypoints,
            timings,
            search: Search::Global,
        }
    }
}
