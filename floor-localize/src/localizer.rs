//! The [`Localizer`]: a frame's graph through the configured retrieval strategy and the pose
//! stage to a [`Fix`].

use floor_db::Map;
use floor_gcn::Weights;
use floor_graph::GraphView;
use heapless::Vec as HVec;
use rand_core::RngCore;

use crate::error::LocalizeError;
use crate::pose::MAX_NODES;
use crate::pose::{candidates, fuse_candidates, rerank};
use crate::retrieval::Retrieval;
use crate::retrieval::baseline::BaselineScan;
use crate::retrieval::embedding::EmbeddingKnn;
use crate::retrieval::nearest::Nearest;
use crate::scratch::ScratchView;
use crate::vocabulary::config::{Config, FeatureVoting, MAX_NEIGHBOURS, Strategy};
use crate::vocabulary::fix::Fix;
use crate::vocabulary::prior::{Prediction, Prior};

/// Graph -> retrieval ([`Config::strategy`]: embedding kNN, feature voting or the paper's
/// descriptor scan, optionally re-ranked by geometric verification, optionally restricted by
/// a pose prior) -> matching, robust fits, fusion -> [`Fix`].
#[derive(Clone, Copy, Debug)]
pub struct Localizer<'a> {
    retrieval: Retriever<'a>,
    map: Map<'a>,
    config: Config,
}

/// The strategy [`Config::strategy`] resolves to on the localizer's map.
#[derive(Clone, Copy, Debug)]
enum Retriever<'a> {
    Embedding(EmbeddingKnn<'a>),
    Voting(FeatureVoting),
    Baseline(BaselineScan),
}

impl<'a> Localizer<'a> {
    /// A localizer over checked weights and map views.
    ///
    /// # Errors
    /// [`LocalizeError::Map`] with `ModelMismatch` if the map was built with other weights,
    /// [`LocalizeError::DimensionMismatch`], then whatever [`Config::validate`] refuses.
    pub fn new(weights: Weights<'a>, map: Map<'a>, config: Config) -> Result<Self, LocalizeError> {
        let identity = weights.identity();
        if map.model_identity() != identity {
            return Err(LocalizeError::Map(floor_db::MapError::ModelMismatch {
                map: map.model_identity(),
                weights: identity,
            }));
        }
        let model = weights.config().embedding_len();
        if model != map.dim() {
            return Err(LocalizeError::DimensionMismatch {
                model,
                map: map.dim(),
            });
        }
        config.validate(&map)?;
        let embedding = |probes| Retriever::Embedding(EmbeddingKnn { weights, probes });
        let retrieval = match config.strategy {
            Strategy::Embedding { probes } => embedding(probes),
            Strategy::Voting(voting) => Retriever::Voting(voting),
            Strategy::Auto(voting) if map.vote_index().is_some() => Retriever::Voting(voting),
            Strategy::Auto(_) => embedding(None),
            Strategy::Baseline => Retriever::Baseline(BaselineScan),
        };
        Ok(Self {
            retrieval,
            map,
            config,
        })
    }

    /// A localizer with the paper's baseline retrieval ([`Strategy::Baseline`], whatever
    /// `config.strategy` says), which needs no weights; the rest of `config` as given.
    ///
    /// # Errors
    /// Whatever [`Config::validate`] refuses.
    pub fn baseline(map: Map<'a>, config: Config) -> Result<Self, LocalizeError> {
        let config = Config {
            strategy: Strategy::Baseline,
            ..config
        };
        config.validate(&map)?;
        Ok(Self {
            retrieval: Retriever::Baseline(BaselineScan),
            map,
            config,
        })
    }

    /// The first retrieval stage alone: the map images the strategy proposes (the larger of
    /// `rerank` and `k` if re-ranking is on, else `k`), best first, before any fit.
    ///
    /// # Errors
    /// As [`locate`](Self::locate).
    pub fn retrieve(
        &self,
        graph: GraphView<'_>,
        scratch: &mut ScratchView,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let count = self.config.retrieved();
        check_frame(&self.map, graph, count)?;
        let map = &self.map;
        let nodes = graph.capacity();
        match &self.retrieval {
            Retriever::Embedding(e) => {
                e.retrieve(map, graph, scratch.encoder(nodes)?, count, prior)
            }
            Retriever::Voting(v) => v.retrieve(map, graph, scratch.voting(nodes)?, count, prior),
            Retriever::Baseline(b) => b.retrieve(map, graph, (), count, prior),
        }
    }

    /// Localizes one frame: `graph` (a [`Graph`](floor_graph::Graph)'s view) in `scratch`
    /// (a `&mut Scratch<N>` coerces to it), whose arena must hold the graph's capacity.
    ///
    /// # Errors
    /// Bad input only ([`LocalizeError::CameraMismatch`], [`LocalizeError::TooManyNodes`] for
    /// a graph whose capacity is above the scratch's or [`MAX_NODES`], encoder or pose-stage
    /// refusals); a frame that cannot be placed is `Ok` with a failed
    /// [`Status`](crate::Status) saying why.
    pub fn locate<R: RngCore>(
        &self,
        graph: GraphView<'_>,
        scratch: &mut ScratchView,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        self.locate_prior(graph, None, scratch, rng)
    }

    /// Localizes one frame with a pose prior (tracking mode): only map images within
    /// `prior.radius` of `(prior.x, prior.y)` are considered.
    ///
    /// # Errors
    /// As [`locate`](Self::locate).
    pub fn locate_near<R: RngCore>(
        &self,
        graph: GraphView<'_>,
        prior: &Prior,
        scratch: &mut ScratchView,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        self.locate_prior(graph, Some(prior), scratch, rng)
    }

    /// Localizes one frame of a tracked sequence: the `k` map images nearest the prior's
    /// position ([`Nearest`]: no embedding, no search) go straight to matching, fits and
    /// fusion, whatever the strategy. With a `prediction` of the camera pose the matching is
    /// guided: each keypoint meets only the map keypoints near where the prediction puts it,
    /// a small fraction of the exhaustive work. The caller predicts (the previous fix, a
    /// motion model) and falls back to [`locate`](Self::locate) when this fails or disagrees
    /// with the prediction.
    ///
    /// # Errors
    /// As [`locate`](Self::locate).
    pub fn track<R: RngCore>(
        &self,
        graph: GraphView<'_>,
        prior: &Prior,
        prediction: Option<&Prediction>,
        scratch: &mut ScratchView,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        check_frame(&self.map, graph, self.config.k)?;
        let retrieved = Nearest::nearest(&self.map, prior, self.config.k);
        let found = candidates(
            &self.map,
            graph,
            &retrieved,
            prediction,
            &self.config,
            scratch.pose(graph.capacity())?,
            rng,
        )?;
        fuse_candidates(&self.map, &found, retrieved, &self.config)
    }

    /// The parameters.
    pub const fn config(&self) -> &Config {
        &self.config
    }

    /// The map.
    pub const fn map(&self) -> &Map<'a> {
        &self.map
    }

    fn locate_prior<R: RngCore>(
        &self,
        graph: GraphView<'_>,
        prior: Option<&Prior>,
        scratch: &mut ScratchView,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        let retrieved = self.retrieve(graph, scratch, prior)?;
        let mut found = candidates(
            &self.map,
            graph,
            &retrieved,
            None,
            &self.config,
            scratch.pose(graph.capacity())?,
            rng,
        )?;
        let neighbours = if self.config.rerank.is_some() {
            rerank(&mut found, self.config.k);
            found.iter().map(|&(image, _)| image).collect()
        } else {
            retrieved
        };
        fuse_candidates(&self.map, &found, neighbours, &self.config)
    }
}

/// The paper's baseline as its own type: a [`Localizer`] with [`Strategy::Baseline`] and no
/// re-ranking (the `k` best of the descriptor scan go to the pose stage), built without
/// weights. Same [`Fix`] as every other strategy.
#[derive(Clone, Copy, Debug)]
pub struct BaselineLocalizer<'a>(Localizer<'a>);

impl<'a> BaselineLocalizer<'a> {
    /// A baseline localizer over a checked map view; `config.strategy` and `config.rerank`
    /// are not used.
    ///
    /// # Errors
    /// [`LocalizeError::EmptyMap`], [`LocalizeError::BadK`], [`LocalizeError::Pose`] for bad
    /// RANSAC parameters.
    pub fn new(map: Map<'a>, config: Config) -> Result<Self, LocalizeError> {
        let config = Config {
            rerank: None,
            ..config
        };
        Localizer::baseline(map, config).map(Self)
    }

    /// Localizes one frame, as [`Localizer::locate`].
    ///
    /// # Errors
    /// As [`Localizer::locate`].
    pub fn locate<R: RngCore>(
        &self,
        graph: GraphView<'_>,
        scratch: &mut ScratchView,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        self.0.locate(graph, scratch, rng)
    }

    /// As [`locate`](Self::locate), among the map images within `prior.radius` of the prior.
    ///
    /// # Errors
    /// As [`Localizer::locate`].
    pub fn locate_near<R: RngCore>(
        &self,
        graph: GraphView<'_>,
        prior: &Prior,
        scratch: &mut ScratchView,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        self.0.locate_near(graph, prior, scratch, rng)
    }

    /// The [`Localizer`] it is.
    pub const fn localizer(&self) -> &Localizer<'a> {
        &self.0
    }
}

/// Checks a frame before any stage touches it: the map has images, `k` is in range, the
/// graph's capacity is at most [`MAX_NODES`], the frame has the map camera's size.
fn check_frame(map: &Map<'_>, graph: GraphView<'_>, k: usize) -> Result<(), LocalizeError> {
    if graph.capacity() > MAX_NODES {
        return Err(LocalizeError::TooManyNodes {
            capacity: graph.capacity(),
            max: MAX_NODES,
        });
    }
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
