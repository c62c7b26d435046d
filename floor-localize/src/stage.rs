//! The pose stage shared by every localizer: match the frame against each retrieved map
//! image, fit a transform robustly, fuse the candidates.

use floor_db::Map;
use floor_graph::{Descriptor, Graph, Keypoint};
use floor_pose::{
    AutoConfig, Camera, Candidate, ErrorKind, Features, FusionConfig, Guide, HomographyEstimator,
    MatchConfig, ModelKind, Pose2, RansacConfig, RigidEstimator, SimilarityEstimator, candidate,
    fit_neighbour, fit_neighbour_auto, fuse,
};
use heapless::Vec as HVec;
use rand_core::RngCore;

use crate::LocalizeError;
use crate::retrieval::{FeatureVoting, MAX_VOTES_PER_NODE};

/// Most map images one frame is matched against.
pub const MAX_NEIGHBOURS: usize = floor_db::MAX_K;

/// The transform fitted between the frame and each neighbour.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum EstimatorKind {
    /// Chosen per neighbour (floor-pose's [`fit_auto`](floor_pose::fit_auto)): a homography
    /// where the inliers are many and spread enough to pin one down (a tilted camera), a
    /// similarity where they are not (a camera at another height), a rigid motion where they
    /// are few. The default: right under tilt and height change, and no worse than the fixed
    /// models on an ideal camera.
    #[default]
    Auto,
    /// Rotation and translation (3 DoF): a downward camera at a fixed height.
    Rigid,
    /// Rotation, translation and scale (4 DoF), as OpenCV's `estimateAffinePartial2D`; the
    /// scale is held to 0.9..1.1, since the camera's height above the floor is fixed.
    Similarity,
    /// A full homography (8 DoF), the paper's choice.
    Homography,
}

/// A tracker's prediction of the frame's camera pose, for guided matching: each keypoint is
/// compared only with the map image's keypoints near where the prediction puts it, instead of
/// with all of them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// The predicted camera pose in the map frame.
    pub camera_pose: Pose2,
    /// The largest position error of the prediction the matching allows for, metres.
    pub position_m: f64,
    /// The largest yaw error it allows for, radians.
    pub yaw_rad: f64,
}

impl Prediction {
    /// How far, pixels of `camera`, a keypoint may lie from where the prediction puts it: the
    /// position error over the scale plus the yaw error times the image's half diagonal.
    pub fn radius_px(&self, camera: &Camera) -> f64 {
        let half_diagonal = 0.5 * libm::hypot(f64::from(camera.width), f64::from(camera.height));
        self.position_m / camera.metres_per_pixel + self.yaw_rad.abs() * half_diagonal
    }
}

/// The first retrieval stage of the [`Localizer`](crate::Localizer).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Strategy {
    /// The paper's embedding kNN ([`EmbeddingKnn`](crate::EmbeddingKnn)): exact, or through
    /// the map's inverted file with `probes` lists.
    Embedding {
        /// Inverted-file lists probed; `None` scans every embedding.
        probes: Option<usize>,
    },
    /// Feature voting over the map's descriptor index ([`FeatureVoting`]).
    Voting(FeatureVoting),
    /// Feature voting if the map has a descriptor index, else exact embedding kNN: the
    /// default, since voting retrieves best and fastest where it can (see the README).
    Auto(FeatureVoting),
}

/// Localizer parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// Map images retrieved and matched (the paper's neighbours), `1..=MAX_NEIGHBOURS`.
    pub k: usize,
    /// How candidates are retrieved.
    pub strategy: Strategy,
    /// Geometric re-ranking: retrieve this many candidates (`1..=MAX_NEIGHBOURS`; at least
    /// `k` are retrieved), fit each, and keep the `k` with most RANSAC inliers. `None`: the
    /// first `k` retrieved, fitted and fused.
    pub rerank: Option<usize>,
    /// The transform fitted per neighbour.
    pub estimator: EstimatorKind,
    /// When [`EstimatorKind::Auto`] trusts each model.
    pub auto: AutoConfig,
    /// Descriptor matching.
    pub matching: MatchConfig,
    /// RANSAC.
    pub ransac: RansacConfig,
    /// Fusion, including the position mode (projected, or the paper's neighbour positions).
    pub fusion: FusionConfig,
}

impl Default for Config {
    /// `k = 3` (the paper's best), [`Strategy::Auto`] with the default [`FeatureVoting`],
    /// re-ranking of 4 candidates (with the 64 strongest nodes voting, the fastest
    /// configuration without failures on rendered SIFT floors, see the README), the estimator
    /// chosen per neighbour and the defaults of floor-pose.
    fn default() -> Self {
        Self {
            k: 3,
            strategy: Strategy::Auto(FeatureVoting::default()),
            rerank: Some(4),
            estimator: EstimatorKind::Auto,
            auto: AutoConfig::default(),
            matching: MatchConfig::default(),
            ransac: RansacConfig::default(),
            fusion: FusionConfig::default(),
        }
    }
}

/// Whether a fix is usable and, if not, why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The pose is the fused estimate.
    Ok,
    /// No retrieved map image gave a verified fit (too few inlier matches to any of them): the
    /// frame shows a part of the floor the map does not hold, or too little of it. The pose is
    /// not set.
    NoVerifiedCandidate,
    /// Verified fits exist but disagree: no two candidate positions lie within the fusion
    /// radius of each other, so no place is supported twice. The pose is not set.
    Ambiguous,
}

impl Status {
    /// Whether the pose is set.
    pub const fn is_ok(self) -> bool {
        matches!(self, Self::Ok)
    }

    /// A short lower-case name: `ok`, `no verified candidate`, `ambiguous candidates`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::NoVerifiedCandidate => "no verified candidate",
            Self::Ambiguous => "ambiguous candidates",
        }
    }
}

impl core::fmt::Display for Status {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One frame's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct Fix {
    /// `Ok` or `Failed`.
    pub status: Status,
    /// Pose of `base_link` in the map frame (the camera pose composed with the inverse of
    /// the camera mount); zero when failed.
    pub pose: Pose2,
    /// Pose of the camera (image centre, `+u` direction) in the map frame.
    pub camera_pose: Pose2,
    /// Covariance of `pose`, the `base_link` pose `(x, y, yaw)`, square metres and radians.
    pub covariance: [[f64; 3]; 3],
    /// Covariance of `camera_pose`.
    pub camera_covariance: [[f64; 3]; 3],
    /// Inliers summed over the neighbours that form the answer.
    pub inliers: usize,
    /// Neighbours whose candidates form the answer.
    pub used: usize,
    /// The transform fitted to most of the neighbours matched (ties: the richer one): with
    /// [`EstimatorKind::Auto`], what the frame was judged to need.
    pub model: ModelKind,
    /// The retrieved map images, best first.
    pub neighbours: HVec<u32, MAX_NEIGHBOURS>,
}

impl Fix {
    /// Puts `pose` and `covariance` on another `base_link`: the camera pose composed with the
    /// inverse of `mount` (`T_base_camera`), the covariance carried through that composition
    /// to first order. The localizer uses the map's mount; a query from another robot (or
    /// another mounting) rebases on its own.
    pub fn rebase(&mut self, mount: &Pose2) {
        if self.status != Status::Ok {
            return;
        }
        let (pose, covariance) = base_pose(&self.camera_pose, &self.camera_covariance, mount);
        self.pose = pose;
        self.covariance = covariance;
    }

    fn failed(status: Status, neighbours: HVec<u32, MAX_NEIGHBOURS>) -> Self {
        let zero = Pose2::new(0.0, 0.0, 0.0);
        Self {
            status,
            pose: zero,
            camera_pose: zero,
            covariance: [[0.0; 3]; 3],
            camera_covariance: [[0.0; 3]; 3],
            inliers: 0,
            used: 0,
            model: ModelKind::Rigid,
            neighbours,
        }
    }
}

/// Width of the encoder's node-feature rows: floor-gcn's default scratch width.
pub(crate) const ENCODER_WIDTH: usize = 64;

/// `f32` words of the arena per graph node: the encoder's two rows.
const ARENA_WORDS_PER_NODE: usize = 2 * ENCODER_WIDTH;

/// Working memory of a localizer for graphs of `N` nodes.
///
/// The stages of [`locate`](crate::Localizer::locate) never hold memory at the same time, so
/// they share one arena of `512 N` bytes (128 KiB at `N = 256`): first the encoder's two
/// `N x 64` activation buffers (dead once the embedding exists) or feature voting's votes,
/// then the pose stage's buffers (the frame's descriptors as PCA codes, one map image's
/// keypoints and descriptors). Besides it only the decoded PCA basis (16 KiB) is kept.
///
/// [`Scratch::new`] is `const` and all zero bytes: a `static` of it lands in `.bss` and is
/// never built on a stack. Keep it in a `static` or on the heap rather than on a small stack.
pub struct Scratch<const N: usize> {
    arena: [[[f32; ENCODER_WIDTH]; N]; 2],
    pub(crate) projector: floor_db::Projector,
}

/// The pose stage's view of the arena.
pub(crate) struct PoseBuffers<'a> {
    /// The frame's descriptors as PCA codes (maps with compressed keypoints).
    pub query_codes: &'a mut [Descriptor],
    /// One map image's descriptors (or codes padded to descriptors).
    pub descriptors: &'a mut [Descriptor],
    /// One map image's keypoints.
    pub keypoints: &'a mut [Keypoint],
    /// The decoded PCA basis.
    pub projector: &'a mut floor_db::Projector,
}

// The pose stage's buffers fit the arena: 2 descriptors and a keypoint per node.
const _: () = assert!(2 * 128 + 24 <= 4 * ARENA_WORDS_PER_NODE);
// So do the votes.
const _: () = assert!(4 * MAX_VOTES_PER_NODE <= 4 * ARENA_WORDS_PER_NODE);

impl<const N: usize> Scratch<N> {
    /// Fresh scratch.
    pub const fn new() -> Self {
        Self {
            arena: [[[0.0; ENCODER_WIDTH]; N]; 2],
            projector: floor_db::Projector::new(),
        }
    }

    /// The encoder's buffers: `product` and `features`, `N` rows each.
    pub(crate) fn encoder(&mut self) -> (&mut [[f32; ENCODER_WIDTH]], &mut [[f32; ENCODER_WIDTH]]) {
        let [product, features] = &mut self.arena;
        (product, features)
    }

    /// Feature voting's buffers: `MAX_VOTES_PER_NODE` votes for each of `N` nodes, and the
    /// PCA basis.
    pub(crate) fn voting(
        &mut self,
    ) -> (&mut [[u32; MAX_VOTES_PER_NODE]], &mut floor_db::Projector) {
        let words = self.arena.as_flattened_mut().as_flattened_mut();
        let used = words.len().min(MAX_VOTES_PER_NODE * N);
        // Exact length and 4-byte alignment: the cast cannot fail; if it did, no votes.
        let votes: &mut [[u32; MAX_VOTES_PER_NODE]] =
            bytemuck::try_cast_slice_mut(&mut words[..used]).unwrap_or_default();
        (votes, &mut self.projector)
    }

    /// The pose stage's buffers, `N` entries each.
    pub(crate) fn pose(&mut self) -> PoseBuffers<'_> {
        // In `f32` words: N descriptors of 32 words, N more, N keypoints of 6 words.
        let words = self.arena.as_flattened_mut().as_flattened_mut();
        let (codes, rest) = words.split_at_mut(words.len().min(32 * N));
        let (descriptors, rest) = rest.split_at_mut(rest.len().min(32 * N));
        let keypoints = rest.get_mut(..6 * N).unwrap_or_default();
        // Exact lengths, and `f32` alignment covers both types: the casts cannot fail; if
        // one did, the stage would see no room and place nothing.
        PoseBuffers {
            query_codes: bytemuck::try_cast_slice_mut(codes).unwrap_or_default(),
            descriptors: bytemuck::try_cast_slice_mut(descriptors).unwrap_or_default(),
            keypoints: bytemuck::try_cast_slice_mut(keypoints).unwrap_or_default(),
            projector: &mut self.projector,
        }
    }
}

impl<const N: usize> Default for Scratch<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// Checks what every localizer checks before it touches a frame.
pub(crate) fn check_frame<const N: usize>(
    map: &Map<'_>,
    graph: &Graph<N>,
    k: usize,
) -> Result<(), LocalizeError> {
    if map.is_empty() {
        return Err(LocalizeError::EmptyMap);
    }
    if k == 0 || k > MAX_NEIGHBOURS {
        return Err(LocalizeError::BadK { k });
    }
    let camera = map.camera();
    let image = graph.image();
    if (image.width, image.height) != (camera.width, camera.height) {
        return Err(LocalizeError::CameraMismatch {
            frame: (image.width, image.height),
            map: (camera.width, camera.height),
        });
    }
    Ok(())
}

/// The map's camera and mount, checked.
pub(crate) fn map_camera(map: &Map<'_>) -> Result<(Camera, Pose2), LocalizeError> {
    let camera = map.camera();
    camera
        .validate()
        .map_err(|e| LocalizeError::Pose(e.into()))?;
    Ok((camera, map.mount()))
}

/// Fits `graph` against each of `images`; the images with a trustworthy fit and their pose
/// candidates, in the order given.
pub(crate) fn candidates<const N: usize, R: RngCore>(
    map: &Map<'_>,
    graph: &Graph<N>,
    images: &[u32],
    prediction: Option<&Prediction>,
    config: &Config,
    scratch: &mut Scratch<N>,
    rng: &mut R,
) -> Result<HVec<(u32, Candidate), MAX_NEIGHBOURS>, LocalizeError> {
    let (camera, _) = map_camera(map)?;
    let PoseBuffers {
        query_codes,
        descriptors,
        keypoints,
        projector,
    } = scratch.pose();
    // A map with compressed keypoints is matched in its PCA code space: codes padded with
    // zeros to descriptors, so descriptor distances are code distances.
    let code_dims = map.keypoint_code_dims();
    let query_descriptors: &[Descriptor] = match (code_dims, map.pca()) {
        (Some(dims), Some(pca)) => {
            projector.load(pca);
            let n = graph.len().min(N);
            for (q, d) in query_codes.iter_mut().zip(graph.descriptors()).take(n) {
                *q = Descriptor::ZERO;
                projector.project(&d.0, &mut q.0[..dims.min(floor_db::MAX_PCA_DIMS)]);
            }
            &query_codes[..n]
        }
        _ => graph.descriptors(),
    };
    let query = Features::new(graph.keypoints(), query_descriptors).map_err(LocalizeError::Pose)?;
    let mut found: HVec<(u32, Candidate), MAX_NEIGHBOURS> = HVec::new();
    for &image in images {
        let index = image as usize;
        let (Some(stored), Some(p)) = (map.keypoints(index), map.pose(index)) else {
            continue;
        };
        let n = stored.len().min(keypoints.len()).min(descriptors.len());
        for (j, (kp, desc)) in keypoints
            .iter_mut()
            .zip(descriptors.iter_mut())
            .take(n)
            .enumerate()
        {
            // Every slot is written: the arena holds another stage's bytes.
            let [x, y] = stored.position(j).unwrap_or([0.0; 2]);
            *kp = Keypoint::at(x, y, 0.0);
            if let Some(d) = stored.descriptor(j) {
                *desc = Descriptor(*d);
            } else {
                *desc = Descriptor::ZERO;
                if let Some(c) = stored.code(j) {
                    let len = c.len().min(desc.0.len());
                    desc.0[..len].copy_from_slice(&c[..len]);
                }
            }
        }
        let neighbour =
            Features::new(&keypoints[..n], &descriptors[..n]).map_err(LocalizeError::Pose)?;
        let pose = Pose2::new(p[0], p[1], p[2]);
        let guide =
            prediction.and_then(|q| guide(&camera, &q.camera_pose, &pose, q.radius_px(&camera)));
        let guide = guide.as_ref();
        let with_kind = |kind: ModelKind| move |c: Candidate| Candidate { model: kind, ..c };
        let fit = match config.estimator {
            EstimatorKind::Auto => {
                let side = f64::from(camera.width.max(camera.height));
                fit_neighbour_auto::<_, N>(
                    &query,
                    &neighbour,
                    &config.matching,
                    guide,
                    &config.auto,
                    &config.ransac,
                    side,
                    rng,
                )
                .and_then(|(fit, kind)| {
                    candidate(&fit, &camera, &pose, &camera).map(with_kind(kind))
                })
            }
            EstimatorKind::Rigid => {
                fit_candidate::<_, _, N>(&RigidEstimator, &query, &neighbour, guide, config, rng)
                    .and_then(|fit| candidate(&fit, &camera, &pose, &camera))
            }
            EstimatorKind::Similarity => {
                let estimator = SimilarityEstimator::new(0.9, 1.1).map_err(LocalizeError::Pose)?;
                fit_candidate::<_, _, N>(&estimator, &query, &neighbour, guide, config, rng)
                    .and_then(|fit| candidate(&fit, &camera, &pose, &camera))
                    .map(with_kind(ModelKind::Similarity))
            }
            EstimatorKind::Homography => fit_candidate::<_, _, N>(
                &HomographyEstimator,
                &query,
                &neighbour,
                guide,
                config,
                rng,
            )
            .and_then(|fit| candidate(&fit, &camera, &pose, &camera))
            .map(with_kind(ModelKind::Homography)),
        };
        match fit {
            // Capacity is MAX_NEIGHBOURS, the most images retrieved.
            Ok(c) => {
                let _ = found.push((image, c));
            }
            Err(e) if e.kind() == ErrorKind::Failed => {}
            Err(e) => return Err(LocalizeError::Pose(e)),
        }
    }
    Ok(found)
}

/// Keeps the `k` candidates with most inliers (stable: ties keep the retrieval order).
pub(crate) fn rerank(found: &mut HVec<(u32, Candidate), MAX_NEIGHBOURS>, k: usize) {
    // Insertion sort by inliers, descending; at most 32 entries.
    for i in 1..found.len() {
        let mut j = i;
        while j > 0 && found[j - 1].1.inliers < found[j].1.inliers {
            found.swap(j - 1, j);
            j -= 1;
        }
    }
    found.truncate(k);
}

/// The `base_link` pose `camera * mount^-1` and its covariance `J C J^T`, with `J` the
/// Jacobian of that composition with respect to the camera pose: the base sits at the camera
/// position plus the rotated lever arm, so a yaw uncertainty moves it sideways.
pub fn base_pose(
    camera: &Pose2,
    covariance: &[[f64; 3]; 3],
    mount: &Pose2,
) -> (Pose2, [[f64; 3]; 3]) {
    let inverse = mount.inverse();
    let base = camera.compose(&inverse);
    let arm = Pose2::new(0.0, 0.0, camera.yaw).transform_point([inverse.x, inverse.y]);
    let j = [[1.0, 0.0, -arm[1]], [0.0, 1.0, arm[0]], [0.0, 0.0, 1.0]];
    let mut jc = [[0.0; 3]; 3];
    for (r, row) in jc.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|m| j[r][m] * covariance[m][k]).sum();
        }
    }
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|m| jc[r][m] * j[k][m]).sum();
        }
    }
    (base, out)
}

/// Fuses the candidates into a fix; `neighbours` is what the fix reports as retrieved.
pub(crate) fn fuse_candidates(
    map: &Map<'_>,
    found: &[(u32, Candidate)],
    neighbours: HVec<u32, MAX_NEIGHBOURS>,
    config: &Config,
) -> Result<Fix, LocalizeError> {
    let (_, mount) = map_camera(map)?;
    let candidates: HVec<Candidate, MAX_NEIGHBOURS> = found.iter().map(|&(_, c)| c).collect();
    match fuse::<MAX_NEIGHBOURS>(&candidates, &config.fusion) {
        Ok(estimate) => {
            let (pose, covariance) = base_pose(&estimate.pose, &estimate.covariance, &mount);
            Ok(Fix {
                status: Status::Ok,
                pose,
                camera_pose: estimate.pose,
                covariance,
                camera_covariance: estimate.covariance,
                inliers: estimate.inliers,
                used: estimate.cluster_size,
                model: dominant_model(found),
                neighbours,
            })
        }
        Err(floor_pose::PoseError::NoCandidates) => {
            Ok(Fix::failed(Status::NoVerifiedCandidate, neighbours))
        }
        Err(e) if e.kind() == ErrorKind::Failed => Ok(Fix::failed(Status::Ambiguous, neighbours)),
        Err(e) => Err(LocalizeError::Pose(e)),
    }
}

/// The model most candidates were fitted with; ties go to the richer model.
fn dominant_model(found: &[(u32, Candidate)]) -> ModelKind {
    let kinds = [
        ModelKind::Homography,
        ModelKind::Similarity,
        ModelKind::Rigid,
    ];
    let count = |k: ModelKind| found.iter().filter(|(_, c)| c.model == k).count();
    let mut best = ModelKind::Rigid;
    let mut most = 0;
    for k in kinds {
        if count(k) > most {
            (best, most) = (k, count(k));
        }
    }
    best
}

fn fit_candidate<E: floor_pose::Estimator, R: RngCore, const N: usize>(
    estimator: &E,
    query: &Features<'_>,
    neighbour: &Features<'_>,
    guide: Option<&Guide>,
    config: &Config,
    rng: &mut R,
) -> Result<floor_pose::Fit<E::Model>, floor_pose::PoseError> {
    fit_neighbour::<E, R, N>(
        estimator,
        query,
        neighbour,
        &config.matching,
        guide,
        &config.ransac,
        rng,
    )
}

/// The guide from the frame's pixels to those of the map image at `image_pose`, when the
/// frame is predicted at `predicted`: both are the map's ideal camera, so the map is a rigid
/// motion of the pixel plane, read off at three pixels. `None` if the camera cannot place them.
fn guide(camera: &Camera, predicted: &Pose2, image_pose: &Pose2, radius_px: f64) -> Option<Guide> {
    let to_image = |uv: [f64; 2]| {
        let w = camera.pixel_to_world(predicted, uv)?;
        camera.world_to_pixel(image_pose, w)
    };
    let o = to_image([0.0, 0.0])?;
    let u = to_image([1.0, 0.0])?;
    let v = to_image([0.0, 1.0])?;
    Some(Guide {
        affine: [
            [u[0] - o[0], v[0] - o[0], o[0]],
            [u[1] - o[1], v[1] - o[1], o[1]],
        ],
        radius_px,
    })
}
