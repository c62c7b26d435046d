//! The pose stage shared by every retrieval strategy: match the frame against each retrieved
//! map image, fit a transform robustly, re-rank, fuse the candidates into a [`Fix`].

use core::mem::size_of;

use floor_db::{Map, Projector};
use floor_graph::{Descriptor, GraphView, Keypoint};
use floor_pose::{
    Camera, Candidate, ErrorKind, FeaturesRef, Guide, HomographyEstimator, ModelKind, Pose2,
    RigidEstimator, SimilarityEstimator, candidate, fit_neighbour, fit_neighbour_auto, fuse,
};
use heapless::Vec as HVec;
use rand_core::RngCore;

use crate::arena::Arena;
use crate::error::LocalizeError;
use crate::vocabulary::config::{Config, EstimatorKind, MAX_NEIGHBOURS};
use crate::vocabulary::fix::{Fix, Status, base_pose};
use crate::vocabulary::prior::Prediction;

/// The largest graph capacity the pose stage takes: the capacity floor-pose's matching and
/// fits are compiled for (their stack buffers and outputs, sized by a compile-time
/// capacity; one instantiation serves every graph up to it). floor-loc's and floor-train's
/// node counts go up to it.
pub const MAX_NODES: usize = 512;

/// The pose stage's working memory, carved from the scratch arena: one entry per graph node
/// in each slice.
pub(crate) struct PoseBuffers<'s> {
    /// The frame's descriptors as PCA codes (maps with compressed keypoints).
    query_codes: &'s mut [Descriptor],
    /// One map image's descriptors (or codes padded to descriptors).
    descriptors: &'s mut [Descriptor],
    /// One map image's keypoints.
    keypoints: &'s mut [Keypoint],
    /// The decoded PCA basis.
    projector: &'s mut Projector,
}

impl<'s> PoseBuffers<'s> {
    /// Bytes of the arena per graph node: two descriptors and a keypoint.
    pub(crate) const BYTES_PER_NODE: usize = 2 * size_of::<Descriptor>() + size_of::<Keypoint>();

    /// The buffers, carved from `arena`, with the scratch's PCA basis.
    pub(crate) fn carve(arena: &mut Arena<'s>, projector: &'s mut Projector) -> Self {
        Self {
            query_codes: arena.per_node(),
            descriptors: arena.per_node(),
            keypoints: arena.per_node(),
            projector,
        }
    }

    /// Entries of each buffer.
    #[cfg(test)]
    pub(crate) fn rows(&self) -> [usize; 3] {
        [
            self.query_codes.len(),
            self.descriptors.len(),
            self.keypoints.len(),
        ]
    }
}

/// The map's camera and mount, checked.
fn map_camera(map: &Map<'_>) -> Result<(Camera, Pose2), LocalizeError> {
    let camera = map.camera();
    camera
        .validate()
        .map_err(|e| LocalizeError::Pose(e.into()))?;
    Ok((camera, map.mount()))
}

/// Fits `graph` against each of `images`; the images with a trustworthy fit and their pose
/// candidates, in the order given.
pub(crate) fn candidates<R: RngCore>(
    map: &Map<'_>,
    graph: GraphView<'_>,
    images: &[u32],
    prediction: Option<&Prediction>,
    config: &Config,
    buffers: PoseBuffers<'_>,
    rng: &mut R,
) -> Result<HVec<(u32, Candidate), MAX_NEIGHBOURS>, LocalizeError> {
    let (camera, _) = map_camera(map)?;
    let PoseBuffers {
        query_codes,
        descriptors,
        keypoints,
        projector,
    } = buffers;
    // A map with compressed keypoints is matched in its PCA code space: codes padded with
    // zeros to descriptors, so descriptor distances are code distances.
    let code_dims = map.keypoint_code_dims();
    let query_descriptors: &[Descriptor] = match (code_dims, map.pca()) {
        (Some(dims), Some(pca)) => {
            projector.load(pca);
            let n = graph.len().min(query_codes.len());
            for (q, d) in query_codes.iter_mut().zip(graph.descriptors()).take(n) {
                *q = Descriptor::ZERO;
                projector.project(&d.0, &mut q.0[..dims.min(floor_db::MAX_PCA_DIMS)]);
            }
            &query_codes[..n]
        }
        _ => graph.descriptors(),
    };
    let query =
        FeaturesRef::new(graph.keypoints(), query_descriptors).map_err(LocalizeError::Pose)?;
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
            FeaturesRef::new(&keypoints[..n], &descriptors[..n]).map_err(LocalizeError::Pose)?;
        let pose = Pose2::new(p[0], p[1], p[2]);
        let guide =
            prediction.and_then(|q| guide(&camera, &q.camera_pose, &pose, q.radius_px(&camera)));
        let fit = fit_against(
            &query,
            &neighbour,
            &pose,
            guide.as_ref(),
            config,
            &camera,
            rng,
        );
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

/// Matches `query` against `neighbour` (the keypoints of a map image at `pose`, or the
/// landmarks seen from a hypothesis at `pose`, in that camera's pixels; at most
/// [`MAX_NODES`] on each side), fits the configured model robustly and turns the fit into a
/// pose candidate.
pub(crate) fn fit_against<R: RngCore>(
    query: &FeaturesRef<'_>,
    neighbour: &FeaturesRef<'_>,
    pose: &Pose2,
    guide: Option<&Guide>,
    config: &Config,
    camera: &Camera,
    rng: &mut R,
) -> Result<Candidate, floor_pose::PoseError> {
    let with_kind = |kind: ModelKind| move |c: Candidate| Candidate { model: kind, ..c };
    match config.estimator {
        EstimatorKind::Auto => {
            let side = f64::from(camera.width.max(camera.height));
            fit_neighbour_auto::<_, MAX_NODES>(
                query,
                neighbour,
                &config.matching,
                guide,
                &config.auto,
                &config.ransac,
                side,
                rng,
            )
            .and_then(|(fit, kind)| candidate(&fit, camera, pose, camera).map(with_kind(kind)))
        }
        EstimatorKind::Rigid => {
            fit_candidate(&RigidEstimator, query, neighbour, guide, config, rng)
                .and_then(|fit| candidate(&fit, camera, pose, camera))
        }
        EstimatorKind::Similarity => {
            let estimator = SimilarityEstimator::new(0.9, 1.1)?;
            fit_candidate(&estimator, query, neighbour, guide, config, rng)
                .and_then(|fit| candidate(&fit, camera, pose, camera))
                .map(with_kind(ModelKind::Similarity))
        }
        EstimatorKind::Homography => {
            fit_candidate(&HomographyEstimator, query, neighbour, guide, config, rng)
                .and_then(|fit| candidate(&fit, camera, pose, camera))
                .map(with_kind(ModelKind::Homography))
        }
    }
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

fn fit_candidate<E: floor_pose::Estimator, R: RngCore>(
    estimator: &E,
    query: &FeaturesRef<'_>,
    neighbour: &FeaturesRef<'_>,
    guide: Option<&Guide>,
    config: &Config,
    rng: &mut R,
) -> Result<floor_pose::Fit<E::Model>, floor_pose::PoseError> {
    fit_neighbour::<E, R, MAX_NODES>(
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
