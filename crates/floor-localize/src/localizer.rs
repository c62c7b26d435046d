//! The localizers: the embedding pipeline and the paper's baseline, with one output type.

use floor_db::Map;
use floor_gcn::Weights;
use floor_graph::Graph;
use rand_core::RngCore;

use crate::LocalizeError;
use crate::retrieval::{BaselineScan, EmbeddingKnn, Retrieval};
use crate::stage::{Config, Fix, Scratch, check_frame, locate_from_neighbours};

/// Graph -> embedding -> `k` nearest map images -> matching, robust fits, fusion -> [`Fix`].
#[derive(Clone, Copy, Debug)]
pub struct Localizer<'a> {
    retrieval: EmbeddingKnn<'a>,
    map: Map<'a>,
    config: Config,
}

impl<'a> Localizer<'a> {
    /// A localizer over checked weights and map views.
    ///
    /// # Errors
    /// [`LocalizeError::Map`] with `ModelMismatch` if the map was built with other weights,
    /// [`LocalizeError::DimensionMismatch`], [`LocalizeError::EmptyMap`],
    /// [`LocalizeError::BadK`].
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
        Ok(Self {
            retrieval: EmbeddingKnn { weights },
            map,
            config,
        })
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
    /// frame that cannot be placed is `Ok` with [`Status::Failed`](crate::Status::Failed).
    pub fn locate<const N: usize, R: RngCore>(
        &self,
        graph: &Graph<N>,
        scratch: &mut Scratch<N>,
        rng: &mut R,
    ) -> Result<Fix, LocalizeError> {
        locate_with(
            &self.retrieval,
            &self.map,
            &self.config,
            graph,
            scratch,
            rng,
        )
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
        locate_with(&BaselineScan, &self.map, &self.config, graph, scratch, rng)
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
    scratch: &mut Scratch<N>,
    rng: &mut R,
) -> Result<Fix, LocalizeError> {
    check_frame(map, graph, config.k)?;
    let neighbours = retrieval.retrieve(map, graph, scratch, config.k)?;
    locate_from_neighbours(map, graph, neighbours, config, scratch, rng)
}
