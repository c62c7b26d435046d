//! The localizers: the embedding pipeline and the paper's baseline, with one output type.

use floor_db::Map;
use floor_gcn::Weights;
use floor_graph::Graph;
use rand_core::RngCore;

use crate::LocalizeError;
use crate::retrieval::{BaselineScan, EmbeddingKnn, Nearest, Prior, Retrieval, missing};
use crate::stage::{
    Config, Fix, MAX_NEIGHBOURS, Prediction, Scratch, Strategy, candidates, check_frame,
    fuse_candidates, rerank,
};
use floor_db::tag;
use heapless::Vec as HVec;

/// Graph -> retrieval ([`Config::strategy`]: embedding kNN or feature voting, optionally
/// re-ranked by geometric verification, optionally restricted by a pose prior) -> matching,
/// robust fits, fusion -> [`Fix`].
#[derive(Clone, Copy, Debug)]
pub struct Localizer<'a> {
    weights: Weights<'a>,
    map: Map<'a>,
    config: Config,
}

impl<'a> Localizer<'a> {
    /// A localizer over checked weights and map views.
    ///
    /// # Errors
    /// [`LocalizeError::Map`] with `ModelMismatch` if the map was built with other weights,
    /// [`LocalizeError::DimensionMismatch`], [`LocalizeError::EmptyMap`],
    /// [`LocalizeError::BadK`] (also for a re-ranking count of 0 or above
    /// [`MAX_NEIGHBOURS`]), [`LocalizeError::Map`] with `MissingSection` if the strategy needs
    /// an index the map lacks (`vidx` for voting, `ivfl` for probes), `BadProbes` for a probe
    /// count out of range.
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
        check_config(&map, &config)?;
        match config.strategy {
            Strategy::Voting(_) if map.vote_index().is_none() => return Err(missing(tag::VIDX)),
            Strategy::Embedding { probes: Some(_) } if map.inverted_file().is_none() => {
                return Err(missing(tag::IVFL));
            }
            Strategy::Embedding {
                probes: Some(probes),
            } if probes == 0 || probes > floor_db::MAX_PROBES => {
                return Err(LocalizeError::Map(floor_db::MapError::BadProbes { probes }));
            }
            _ => {}
        }
        if let Some(candidates) = config.rerank
            && !(1..=MAX_NEIGHBOURS).contains(&candidates)
        {
            return Err(LocalizeError::BadK { k: candidates });
        }
        Ok(Self {
            weights,
            map,
            config,
        })
    }

    /// The first retrieval stage alone: the map images the strategy proposes (the larger of
    /// `rerank` and `k` if re-ranking is on, else `k`), best first, before any fit.
    ///
    /// # Errors
    /// As [`locate`](Self::locate).
    pub fn retrieve<const N: usize>(
        &self,
        graph: &Graph<N>,
        scratch: &mut Scratch<N>,
        prior: Option<&Prior>,
    ) -> Result<HVec<u32, MAX_NEIGHBOURS>, LocalizeError> {
        let count = self
            .config
            .rerank
            .map_or(self.config.k, |c| c.max(self.config.k));
        check_frame(&self.map, graph, count)?;
        match self.config.strategy {
            Strategy::Embedding { probes } => EmbeddingKnn {
                weights: self.weights,
                probes,
            }
            .retrieve(&self.map, graph, scratch, count, prior),
            Strategy::Voting(voting) => voting.retrieve(&self.map, graph, scratch, count, prior),
            Strategy::Auto(voting) if self.map.vote_index().is_some() => {
                voting.retrieve(&self.map, graph, scratch, count, prior)
            }
            Strategy::Auto(_) => EmbeddingKnn {
                weights: self.weights,
                probes: None,
            }
            .retrieve(&self.map, graph, scratch, count, prior),
        }
    }

    /// Localizes one frame with a pose prior (tracking mode): only map images within
    /// `prior.radius` of `(prior.x, prior.y)` are considered.
    ///
    /// # Errors
    /// As [`locate`](Self::locate).
    pub fn locate_near<const N: usize, R: RngCore>(
        &self,
        graph: &Graph<N>,
        prior: &Prior,
        scratch: &mut Scratch<N>,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        self.locate_prior(graph, Some(prior), scratch, rng)
    }

    /// Localizes one frame of a tracked sequence: the `k` map images nearest the prior's
    /// position ([`Nearest`]: no embedding, no search) go straight to matching, fits and
    /// fusion. With a `prediction` of the camera pose the matching is guided: each keypoint
    /// meets only the map keypoints near where the prediction puts it, a small fraction of
    /// the exhaustive work. The caller predicts (the previous fix, a motion model) and falls
    /// back to [`locate`](Self::locate) when this fails or disagrees with the prediction.
    ///
    /// # Errors
    /// As [`locate`](Self::locate).
    pub fn track<const N: usize, R: RngCore>(
        &self,
        graph: &Graph<N>,
        prior: &Prior,
        prediction: Option<&Prediction>,
        scratch: &mut Scratch<N>,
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
            scratch,
            rng,
        )?;
        fuse_candidates(&self.map, &found, retrieved, &self.config)
    }

    fn locate_prior<const N: usize, R: RngCore>(
        &self,
        graph: &Graph<N>,
        prior: Option<&Prior>,
        scratch: &mut Scratch<N>,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        let retrieved = self.retrieve(graph, scratch, prior)?;
        let mut found = candidates(
            &self.map,
            graph,
            &retrieved,
            None,
            &self.config,
            scratch,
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

    /// The parameters.
    pub const fn config(&self) -> &Config {
        &self.config
    }

    /// The map.
    pub const fn map(&self) -> &Map<'a> {
        &self.map
    }

    /// Localizes one frame.
    ///
    /// # Errors
    /// Bad input only ([`LocalizeError::CameraMismatch`], encoder or pose-stage refusals); a
    /// frame that cannot be placed is `Ok` with a failed [`Status`](crate::Status) saying why.
    pub fn locate<const N: usize, R: RngCore>(
        &self,
        graph: &Graph<N>,
        scratch: &mut Scratch<N>,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        self.locate_prior(graph, None, scratch, rng)
    }
}

/// The paper's baseline: every map image scored by descriptor distances, the `k` best on to
/// the same pose stage as [`Localizer`].
#[derive(Clone, Copy, Debug)]
pub struct BaselineLocalizer<'a> {
    map: Map<'a>,
    config: Config,
}

impl<'a> BaselineLocalizer<'a> {
    /// A baseline localizer over a checked map view.
    ///
    /// # Errors
    /// [`LocalizeError::EmptyMap`], [`LocalizeError::BadK`].
    pub fn new(map: Map<'a>, config: Config) -> Result<Self, LocalizeError> {
        check_config(&map, &config)?;
        Ok(Self { map, config })
    }

    /// Localizes one frame, as [`Localizer::locate`].
    ///
    /// # Errors
    /// As [`Localizer::locate`].
    pub fn locate<const N: usize, R: RngCore>(
        &self,
        graph: &Graph<N>,
        scratch: &mut Scratch<N>,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        locate_with(
            &BaselineScan,
            &self.map,
            &self.config,
            graph,
            None,
            scratch,
            rng,
        )
    }

    /// As [`locate`](Self::locate), among the map images within `prior.radius` of the prior.
    ///
    /// # Errors
    /// As [`Localizer::locate`].
    pub fn locate_near<const N: usize, R: RngCore>(
        &self,
        graph: &Graph<N>,
        prior: &Prior,
        scratch: &mut Scratch<N>,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        locate_with(
            &BaselineScan,
            &self.map,
            &self.config,
            graph,
            Some(prior),
            scratch,
            rng,
        )
    }
}

fn check_config(map: &Map<'_>, config: &Config) -> Result<(), LocalizeError> {
    if map.is_empty() {
        return Err(LocalizeError::EmptyMap);
    }
    if config.k == 0 || config.k > crate::MAX_NEIGHBOURS {
        return Err(LocalizeError::BadK { k: config.k });
    }
    config.ransac.validate().map_err(LocalizeError::Pose)?;
    Ok(())
}

/// Any retrieval strategy followed by the shared pose stage.
fn locate_with<S: Retrieval, const N: usize, R: RngCore>(
    retrieval: &S,
    map: &Map<'_>,
    config: &Config,
    graph: &Graph<N>,
    prior: Option<&Prior>,
    scratch: &mut Scratch<N>,
    rng: &mut R,
) -> Result<Fix, LocalizeError> {
    check_frame(map, graph, config.k)?;
    let neighbours = retrieval.retrieve(map, graph, scratch, config.k, prior)?;
    let found = candidates(map, graph, &neighbours, None, config, scratch, rng)?;
    fuse_candidates(map, &found, neighbours, config)
}
