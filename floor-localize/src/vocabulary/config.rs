//! The localizer's configuration and its validation against a map.

use floor_db::{Map, MapError, tag};
use floor_pose::{AutoConfig, FusionConfig, MatchConfig, PositionMode, RansacConfig};

use crate::error::LocalizeError;

/// Most map images one frame is matched against.
pub const MAX_NEIGHBOURS: usize = floor_db::MAX_K;

/// Most index entries one frame descriptor votes through ([`FeatureVoting::neighbours`]).
pub const MAX_VOTES_PER_NODE: usize = 8;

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

/// Where the fused position comes from: the name-level view of floor-pose's
/// [`PositionMode`] (`Config::fusion.mode`), convertible both ways.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PositionKind {
    /// The frame centre projected through each neighbour's fit (sub-pixel):
    /// [`PositionMode::Projected`].
    #[default]
    Projected,
    /// The neighbours' own positions, as the paper does: [`PositionMode::Neighbour`].
    Paper,
}

impl From<PositionKind> for PositionMode {
    fn from(kind: PositionKind) -> Self {
        match kind {
            PositionKind::Projected => Self::Projected,
            PositionKind::Paper => Self::Neighbour,
        }
    }
}

impl From<PositionMode> for PositionKind {
    fn from(mode: PositionMode) -> Self {
        match mode {
            PositionMode::Projected => Self::Projected,
            PositionMode::Neighbour => Self::Paper,
        }
    }
}

/// Feature voting's parameters (Micro-GPS style): each frame descriptor, projected by the
/// map's PCA, looks up its `neighbours` nearest entries in the map's descriptor index and
/// votes once for each image they belong to; the `k` images with most votes win (ties to the
/// lower index). The strategy itself is in `retrieval/voting.rs`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeatureVoting {
    /// Index entries each frame descriptor votes through, `1..=MAX_VOTES_PER_NODE`.
    pub neighbours: usize,
    /// kd-tree leaves visited per lookup (best bin first); more is slower and nearer exact.
    pub leaves: usize,
    /// Only the frame's `voters` strongest nodes vote (0: every node). The map's index holds
    /// each image's strongest descriptors, so a frame's weak nodes rarely have their match
    /// in it and mostly add votes for wrong images.
    pub voters: usize,
}

impl Default for FeatureVoting {
    /// 4 neighbours, 4 leaves, the 64 strongest nodes vote.
    fn default() -> Self {
        Self {
            neighbours: 4,
            leaves: 4,
            voters: 64,
        }
    }
}

/// The first retrieval stage of the [`Localizer`](crate::Localizer): which map images a
/// frame is matched against.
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
    /// The paper's baseline ([`BaselineScan`](crate::BaselineScan)): every map image scored
    /// by descriptor distances, exhaustive and slow on purpose (the accuracy yardstick). Needs
    /// no encoder: [`Localizer::baseline`](crate::Localizer::baseline) builds it without
    /// weights.
    Baseline,
}

/// The retrieval strategies by name: [`Strategy::Embedding`] (exact) and
/// [`Strategy::Voting`] with their default parameters (`From<RetrievalKind> for Strategy`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RetrievalKind {
    /// The embedding's nearest map images, `embedding`.
    Embedding,
    /// Feature voting over the map's descriptor index, `voting`.
    Voting,
}

impl From<RetrievalKind> for Strategy {
    fn from(kind: RetrievalKind) -> Self {
        match kind {
            RetrievalKind::Embedding => Self::Embedding { probes: None },
            RetrievalKind::Voting => Self::Voting(FeatureVoting::default()),
        }
    }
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
    /// Fusion, including the position mode (projected, or the paper's neighbour positions;
    /// [`PositionKind`] names them).
    pub fusion: FusionConfig,
}

impl Default for Config {
    /// `k = 3` (the paper's best), [`Strategy::Auto`] with the default [`FeatureVoting`],
    /// re-ranking of 4 candidates (see the README for the choice), the estimator chosen per
    /// neighbour and the defaults of floor-pose.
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

impl Config {
    /// The position mode of the fusion, by name.
    pub fn position(&self) -> PositionKind {
        self.fusion.mode.into()
    }

    /// Checks the configuration against `map`, in this order: the map has images, `k` is in
    /// `1..=MAX_NEIGHBOURS`, the RANSAC parameters are valid, the map has the index the
    /// strategy needs (`vidx` for voting, `ivfl` for probes) and the probe count is in range,
    /// the re-ranking count is in `1..=MAX_NEIGHBOURS`.
    ///
    /// # Errors
    /// [`LocalizeError::EmptyMap`], [`LocalizeError::BadK`] (also for the re-ranking count),
    /// [`LocalizeError::Pose`], [`LocalizeError::Map`] with `MissingSection` or `BadProbes`.
    pub fn validate(&self, map: &Map<'_>) -> Result<(), LocalizeError> {
        if map.is_empty() {
            return Err(LocalizeError::EmptyMap);
        }
        if self.k == 0 || self.k > MAX_NEIGHBOURS {
            return Err(LocalizeError::BadK { k: self.k });
        }
        self.ransac.validate().map_err(LocalizeError::Pose)?;
        match self.strategy {
            Strategy::Voting(_) if map.vote_index().is_none() => {
                return Err(LocalizeError::missing(tag::VIDX));
            }
            Strategy::Embedding { probes: Some(_) } if map.inverted_file().is_none() => {
                return Err(LocalizeError::missing(tag::IVFL));
            }
            Strategy::Embedding {
                probes: Some(probes),
            } if probes == 0 || probes > floor_db::MAX_PROBES => {
                return Err(LocalizeError::Map(MapError::BadProbes { probes }));
            }
            _ => {}
        }
        if let Some(candidates) = self.rerank
            && !(1..=MAX_NEIGHBOURS).contains(&candidates)
        {
            return Err(LocalizeError::BadK { k: candidates });
        }
        Ok(())
    }

    /// How many map images the first retrieval stage proposes: the larger of `rerank` and
    /// `k` if re-ranking is on, else `k`.
    pub(crate) fn retrieved(&self) -> usize {
        self.rerank.map_or(self.k, |c| c.max(self.k))
    }
}
