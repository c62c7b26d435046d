//! Localization against the landmark map (`lmrk`, `lcel`): the frame's keypoints are matched
//! to landmarks in floor coordinates and the pose is fitted to them in one step, with no
//! per-image candidates.
//!
//! - [`LandmarkLocalizer::locate`] (kidnapped): each keypoint's nearest landmark codes in the
//!   map's kd-tree propose camera poses (`hypothesis.rs`); the pose most of them agree with is
//!   refined by least squares; then
//! - the landmarks in that pose's view become a virtual map image (`view.rs`) that the pose
//!   stage matches, guided, and fits as it fits a stored image (the estimator of
//!   [`Config::estimator`], RANSAC, the candidate projected through the fit).
//! - [`LandmarkLocalizer::track`] starts from a tracker's [`Prediction`] instead of the
//!   global search, so its cost does not grow with the map.

mod hypothesis;
mod view;
mod vote;

pub use view::for_each_in_view;

use floor_db::{Landmarks, Map, Projector, tag};
use floor_graph::{Descriptor, ImageSize, Keypoint};
use floor_pose::{Camera, FeaturesRef, Guide, Pose2};
use heapless::Vec as HVec;
use rand_core::RngCore;

use crate::error::LocalizeError;
use crate::pose::{fit_against, fuse_candidates};
use crate::vocabulary::config::Config;
use crate::vocabulary::fix::{Fix, Status};
use crate::vocabulary::prior::Prediction;
use hypothesis::{Correspondence, consensus, correspond};

/// Most frame keypoints a fix uses (the strongest come first).
pub const MAX_FRAME_KEYPOINTS: usize = 512;
/// Most landmarks in one view (the virtual map image the frame is fitted against): the pose
/// stage's capacity.
pub const MAX_VIEW: usize = crate::pose::MAX_NODES;
/// Most keypoint-landmark correspondences the global search weighs.
pub const MAX_CORRESPONDENCES: usize = 4096;

/// How the global search finds the camera pose most correspondences agree with.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Consensus {
    /// Each correspondence's pose is scored against every correspondence: exact, and
    /// quadratic in their number.
    Exhaustive,
    /// Each correspondence votes for the floor cell (side `cell_m` metres, `> 0`, at least
    /// twice `consensus_m`) of the camera position it implies, in four grids shifted by half
    /// a cell; only the members of the most voted cells are scored: about `n log n`, for the
    /// many correspondences a large map needs.
    CellVote {
        /// Cell side, metres.
        cell_m: f64,
    },
}

/// How the frame is matched to the landmarks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LandmarkConfig {
    /// Frame keypoints (the strongest) that look up their nearest landmark codes,
    /// `1..=MAX_FRAME_KEYPOINTS`.
    pub voters: usize,
    /// Nearest landmark codes per keypoint, `1..=floor_db::MAX_KD_NEIGHBOURS`.
    pub neighbours: usize,
    /// kd-tree leaves visited per lookup, `>= 1`.
    pub leaves: usize,
    /// Largest size ratio between a keypoint and its landmark, `>= 1` (the camera height is
    /// fixed, so sizes barely change).
    pub size_ratio: f32,
    /// A correspondence agrees with a pose when its keypoint lands within this many metres of
    /// its landmark, `> 0` (it covers the orientation error of one keypoint times its
    /// distance from the image centre).
    pub consensus_m: f64,
    /// ... and its own implied yaw is within this many radians of the pose's, `> 0`.
    pub consensus_angle: f64,
    /// Fewest agreeing keypoints for a global fix, `>= 2`.
    pub min_consensus: usize,
    /// Guided-matching window around the refined global pose, pixels, `> 0`.
    pub window_px: f64,
    /// How the correspondences' consensus is found.
    pub consensus: Consensus,
    /// Early stop: the voters are looked up `stop_batch` at a time, and the search stops once
    /// `stop_at` keypoints agree (`>= min_consensus`, `stop_batch >= 1`); 0 looks up every
    /// voter first.
    pub stop_at: usize,
    /// Voters per batch of the early stop.
    pub stop_batch: usize,
}

impl Default for LandmarkConfig {
    /// 256 voters, 2 neighbours each, 8 leaves, size ratio 1.5, consensus within 3 mm and
    /// 0.2 rad by at least 6 keypoints, a 4-pixel window; the cell vote in 1 cm cells, and an
    /// early stop once 12 keypoints agree, looked up 32 at a time (on the synthetic floors of
    /// floor-scale, 1 to 1 000 m^2, these cut the global search 3 to 5 times against the
    /// exhaustive consensus over every voter, with the same fixes: BENCHMARKS.md).
    fn default() -> Self {
        Self {
            voters: 256,
            neighbours: 2,
            leaves: 8,
            size_ratio: 1.5,
            consensus_m: 0.003,
            consensus_angle: 0.2,
            min_consensus: 6,
            window_px: 4.0,
            consensus: Consensus::CellVote { cell_m: 0.01 },
            stop_at: 12,
            stop_batch: 32,
        }
    }
}

impl LandmarkConfig {
    /// Checks every parameter's range.
    ///
    /// # Errors
    /// [`LocalizeError::BadParameter`] naming the first parameter out of range.
    pub fn validate(&self) -> Result<(), LocalizeError> {
        let bad = |name| Err(LocalizeError::BadParameter { name });
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(1..=MAX_FRAME_KEYPOINTS).contains(&self.voters) {
            return bad("voters");
        }
        if !(1..=floor_db::MAX_KD_NEIGHBOURS).contains(&self.neighbours) {
            return bad("neighbours");
        }
        if self.leaves == 0 {
            return bad("leaves");
        }
        if !(self.size_ratio.is_finite() && self.size_ratio >= 1.0) {
            return bad("size ratio");
        }
        if !positive(self.consensus_m) {
            return bad("consensus distance");
        }
        if !positive(self.consensus_angle) {
            return bad("consensus angle");
        }
        if self.min_consensus < 2 {
            return bad("minimum consensus");
        }
        if !positive(self.window_px) {
            return bad("window");
        }
        if let Consensus::CellVote { cell_m } = self.consensus
            && !(positive(cell_m) && cell_m >= 2.0 * self.consensus_m)
        {
            return bad("consensus cell");
        }
        if self.stop_at > 0 && (self.stop_at < self.min_consensus || self.stop_batch == 0) {
            return bad("early stop");
        }
        Ok(())
    }
}

/// Working memory of [`LandmarkLocalizer`] (about 560 KiB: keep it in a `static` or a `Box`).
pub struct LandmarkScratch {
    codes: [[u8; floor_db::MAX_PCA_DIMS]; MAX_FRAME_KEYPOINTS],
    query: [Descriptor; MAX_FRAME_KEYPOINTS],
    correspondences: [Correspondence; MAX_CORRESPONDENCES],
    votes: [u64; vote::GRIDS * MAX_CORRESPONDENCES],
    keypoints: [Keypoint; MAX_VIEW],
    descriptors: [Descriptor; MAX_VIEW],
    projector: Projector,
}

impl LandmarkScratch {
    /// Zeroed scratch.
    pub fn new() -> Self {
        Self {
            codes: [[0; floor_db::MAX_PCA_DIMS]; MAX_FRAME_KEYPOINTS],
            query: [Descriptor::ZERO; MAX_FRAME_KEYPOINTS],
            correspondences: [Correspondence::default(); MAX_CORRESPONDENCES],
            votes: [0; vote::GRIDS * MAX_CORRESPONDENCES],
            keypoints: [Keypoint::default(); MAX_VIEW],
            descriptors: [Descriptor::ZERO; MAX_VIEW],
            projector: Projector::new(),
        }
    }
}

impl Default for LandmarkScratch {
    fn default() -> Self {
        Self::new()
    }
}

/// One frame's keypoints in the map camera's pixels (rectified), strongest first, with their
/// descriptors.
#[derive(Clone, Copy, Debug)]
pub struct Frame<'f> {
    /// The image size, which must be the map camera's.
    pub image: ImageSize,
    /// Keypoints, strongest first.
    pub keypoints: &'f [Keypoint],
    /// Their descriptors.
    pub descriptors: &'f [Descriptor],
}

/// Localizes frames against a map's landmarks.
#[derive(Clone, Copy, Debug)]
pub struct LandmarkLocalizer<'a> {
    map: Map<'a>,
    landmarks: Landmarks<'a>,
    camera: Camera,
    config: Config,
    landmark: LandmarkConfig,
}

impl<'a> LandmarkLocalizer<'a> {
    /// A localizer over `map`'s landmarks; `config` gives the pose stage (estimator, matching,
    /// RANSAC, fusion), `landmark` the matching to landmarks.
    ///
    /// # Errors
    /// The map lacks landmarks ([`LocalizeError::Map`] naming `lmrk`) or the PCA basis; a
    /// parameter is out of range; the map's camera is invalid.
    pub fn new(
        map: Map<'a>,
        config: Config,
        landmark: LandmarkConfig,
    ) -> Result<Self, LocalizeError> {
        let landmarks = *map.landmarks().ok_or(LocalizeError::missing(tag::LMRK))?;
        if map.pca().is_none() {
            return Err(LocalizeError::missing(tag::PCAB));
        }
        landmark.validate()?;
        config.ransac.validate().map_err(LocalizeError::Pose)?;
        let camera = map.camera();
        camera
            .validate()
            .map_err(|e| LocalizeError::Pose(e.into()))?;
        Ok(Self {
            map,
            landmarks,
            camera,
            config,
            landmark,
        })
    }

    /// The map.
    pub const fn map(&self) -> &Map<'a> {
        &self.map
    }

    /// Localizes `frame` with no prior (the kidnapped robot).
    ///
    /// # Errors
    /// A frame from another camera size, keypoints and descriptors of different counts, more
    /// than [`MAX_FRAME_KEYPOINTS`]; a frame that cannot be placed is a failed [`Fix`].
    pub fn locate<R: RngCore>(
        &self,
        frame: &Frame<'_>,
        scratch: &mut LandmarkScratch,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        let n = self.load(frame, scratch)?;
        let config = &self.landmark;
        let voters = n.min(config.voters);
        // Voters are looked up in batches of `stop_batch`; the search stops at the first batch
        // after which `stop_at` keypoints agree (with `stop_at == 0`, one batch of all).
        let batch = if config.stop_at == 0 {
            voters.max(1)
        } else {
            config.stop_batch
        };
        let mut count = 0;
        let mut first = 0;
        let mut found = None;
        while first < voters {
            let end = (first + batch).min(voters);
            count += correspond(
                &self.landmarks,
                &self.camera,
                (first, &frame.keypoints[first..end]),
                &scratch.codes[first..end],
                config,
                scratch.correspondences.get_mut(count..).unwrap_or_default(),
            );
            first = end;
            let all = &scratch.correspondences[..count];
            found = match config.consensus {
                Consensus::Exhaustive => consensus(all, config),
                Consensus::CellVote { cell_m } => {
                    vote::cell_vote(all, config, cell_m, &mut scratch.votes)
                }
            };
            if config.stop_at > 0 && found.is_some_and(|(_, support)| support >= config.stop_at) {
                break;
            }
        }
        let Some((pose, _)) = found else {
            return Ok(Fix::failed(Status::NoVerifiedCandidate, HVec::new()));
        };
        self.fit_view(frame, n, &pose, self.landmark.window_px, scratch, rng)
    }

    /// Localizes `frame` near a tracker's `prediction`: only the landmarks in the predicted
    /// view are matched, within the prediction's error.
    ///
    /// # Errors
    /// As [`locate`](Self::locate), and a prediction that is not finite.
    pub fn track<R: RngCore>(
        &self,
        frame: &Frame<'_>,
        prediction: &Prediction,
        scratch: &mut LandmarkScratch,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        let n = self.load(frame, scratch)?;
        let window = prediction.radius_px(&self.camera);
        if !(prediction.camera_pose.is_finite() && window.is_finite() && window > 0.0) {
            return Err(LocalizeError::BadParameter { name: "prediction" });
        }
        self.fit_view(frame, n, &prediction.camera_pose, window, scratch, rng)
    }

    /// Checks the frame and projects its descriptors to the landmarks' codes; the number of
    /// keypoints used.
    fn load(
        &self,
        frame: &Frame<'_>,
        scratch: &mut LandmarkScratch,
    ) -> Result<usize, LocalizeError> {
        let camera = &self.camera;
        if (frame.image.width, frame.image.height) != (camera.width, camera.height) {
            return Err(LocalizeError::CameraMismatch {
                frame: (frame.image.width, frame.image.height),
                map: (camera.width, camera.height),
            });
        }
        let n = frame.keypoints.len();
        if n != frame.descriptors.len() {
            return Err(LocalizeError::Pose(floor_pose::PoseError::LengthMismatch {
                left: n,
                right: frame.descriptors.len(),
            }));
        }
        if n > MAX_FRAME_KEYPOINTS {
            return Err(LocalizeError::Pose(
                floor_pose::PoseError::CapacityExceeded {
                    found: n,
                    capacity: MAX_FRAME_KEYPOINTS,
                },
            ));
        }
        if let Some(index) = frame.keypoints.iter().position(|k| !k.is_finite()) {
            return Err(LocalizeError::Graph(floor_graph::GraphError::NonFinite {
                index,
            }));
        }
        if let Some(pca) = self.map.pca() {
            scratch.projector.load(pca);
        }
        let dims = self.landmarks.dims();
        for ((d, code), query) in frame
            .descriptors
            .iter()
            .zip(scratch.codes.iter_mut())
            .zip(scratch.query.iter_mut())
        {
            scratch.projector.project(&d.0, &mut code[..dims]);
            *query = Descriptor::ZERO;
            query.0[..dims].copy_from_slice(&code[..dims]);
        }
        Ok(n)
    }

    /// Fits the frame's first `n` keypoints against the landmarks in the view of a camera at
    /// `pose`, matching within `window_px` of where `pose` puts them.
    fn fit_view<R: RngCore>(
        &self,
        frame: &Frame<'_>,
        n: usize,
        pose: &Pose2,
        window_px: f64,
        scratch: &mut LandmarkScratch,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        let seen = view::gather(
            &self.landmarks,
            &self.camera,
            pose,
            window_px,
            &mut scratch.keypoints,
            &mut scratch.descriptors,
        );
        let query = FeaturesRef::new(&frame.keypoints[..n], &scratch.query[..n])
            .map_err(LocalizeError::Pose)?;
        let view = FeaturesRef::new(&scratch.keypoints[..seen], &scratch.descriptors[..seen])
            .map_err(LocalizeError::Pose)?;
        let guide = Guide {
            affine: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            radius_px: window_px,
        };
        let fit = fit_against(
            &query,
            &view,
            pose,
            Some(&guide),
            &self.config,
            &self.camera,
            rng,
        );
        match fit {
            Ok(c) => fuse_candidates(&self.map, &[(0, c)], HVec::new(), &self.config),
            Err(e) if e.kind() == floor_pose::ErrorKind::Failed => {
                Ok(Fix::failed(Status::NoVerifiedCandidate, HVec::new()))
            }
            Err(e) => Err(LocalizeError::Pose(e)),
        }
    }
}
