//! Localizing a dataset's frames against a map: the localizer's options on the command line,
//! one result per frame with per-stage timings.

use std::path::PathBuf;

use crate::choice::choice;
use clap::Args;
use floor_io::{Dataset, Pose2};
use floor_loc::{Failure, FrameLocalizer, Located, Mode, Options};
use floor_localize::{
    Config, EstimatorKind, FeatureVoting, Fix, PositionKind, RetrievalKind, Status, Strategy,
};
use floor_pose::PositionMode;
use indicatif::ProgressBar;

use crate::CliError;
use crate::frontend::{FeatureArgs, grey_frame};
use crate::map_file::{QUERY_SCALE_TOLERANCE, map_file_error, model_hint};
use crate::progress::progress;
use crate::weights::{Model, node_counts};

/// The paper pipeline's DBSCAN radius over the neighbours' own positions, millimetres: one
/// and a half map spacings at the paper's density (21.4 mm), so that the neighbours around
/// the query form one cluster and a stray neighbour another (the paper gives no value).
pub const PAPER_CLUSTER_MM: f64 = 32.0;

/// `--k`: 1 to floor-localize's `MAX_NEIGHBOURS`.
///
/// # Errors
/// Not a whole number in that range.
pub fn parse_k(s: &str) -> Result<usize, String> {
    let max = floor_localize::MAX_NEIGHBOURS;
    match s.trim().parse::<usize>() {
        Ok(k) if (1..=max).contains(&k) => Ok(k),
        _ => Err(format!("must be a whole number from 1 to {max}")),
    }
}

/// Localizer options shared by `locate`, `eval` and `demo`.
#[derive(Clone, Debug, Args)]
pub struct LocateArgs {
    /// Weights file (default: the built-in `models/default.fgcn`). Must be the one the map
    /// was built with.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Graph nodes per query frame (the map's own count by default).
    #[arg(long)]
    pub nodes: Option<usize>,
    /// Neighbours retrieved and matched (1 to floor-localize's `MAX_NEIGHBOURS`).
    #[arg(long, default_value_t = 3, value_parser = parse_k)]
    pub k: usize,
    /// Where positions come from: `projected` (the query centre projected through each
    /// neighbour's fitted transform, sub-pixel) or `paper` (the neighbours' own positions,
    /// clustered, as the paper does).
    #[arg(long, default_value = "projected", value_parser = choice::<PositionKind>())]
    pub position: PositionKind,
    /// Transform fitted per neighbour: `auto` (homography when its inliers pin one down,
    /// similarity when not, rigid when they are few; the choice is in `frames.csv`), `rigid`
    /// (3 DoF), `similarity` (4 DoF, scale within 0.9..1.1) or `homography` (8 DoF, the
    /// paper's choice).
    #[arg(long, default_value = "auto", value_parser = choice::<EstimatorKind>())]
    pub estimator: EstimatorKind,
    /// Retrieval strategy: `embedding` (the embedding's nearest map images, the paper's stage
    /// 2) or `voting` (feature voting over the map's descriptor index); default: the
    /// Localizer's default.
    #[arg(long, value_parser = choice::<RetrievalKind>())]
    pub retrieval: Option<RetrievalKind>,
    /// Inverted-file lists probed by the embedding search (maps built with `--ivf`).
    #[arg(long)]
    pub probes: Option<usize>,
    /// Feature voting: only the frame's this many strongest nodes vote (0: all; default: the
    /// Localizer's default).
    #[arg(long)]
    pub voters: Option<usize>,
    /// Re-rank this many retrieved candidates by RANSAC inliers down to k (0: no
    /// re-ranking; default: the Localizer's default).
    #[arg(long)]
    pub rerank: Option<usize>,
    /// The paper's baseline (descriptor distances to every map image) instead of the
    /// embedding search.
    #[arg(long, conflicts_with = "paper")]
    pub baseline: bool,
    /// The paper's pipeline: its model (the built-in `models/paper.fgcn` unless `--model`),
    /// the embedding's k nearest map images, a homography per neighbour, the median of their
    /// rotations, and the mean of the largest DBSCAN cluster of the neighbours' own positions
    /// (radius `--cluster-mm`). The map must be built with the same model (`floor map
    /// --paper`).
    #[arg(long, conflicts_with_all = ["retrieval", "rerank", "voters", "estimator", "position"])]
    pub paper: bool,
    /// DBSCAN radius over the candidate positions, millimetres (default: 5 for ours, 32 with
    /// `--paper`).
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub cluster_mm: Option<f64>,
    /// Localize against the map's landmarks (a map built with `floor map --landmarks`): the
    /// frame's keypoints matched to landmarks in floor coordinates and the pose fitted to
    /// them in one step, instead of retrieving map images.
    #[arg(long, conflicts_with_all = ["baseline", "paper", "retrieval", "rerank", "probes"])]
    pub landmarks: bool,
    /// RANSAC seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Feature options.
    #[command(flatten)]
    pub features: FeatureArgs,
}

impl LocateArgs {
    /// The defaults of `floor locate`, with these features.
    pub fn defaults(features: FeatureArgs) -> Self {
        Self {
            model: None,
            nodes: None,
            k: 3,
            position: PositionKind::Projected,
            estimator: EstimatorKind::Auto,
            retrieval: None,
            probes: None,
            rerank: None,
            voters: None,
            baseline: false,
            paper: false,
            cluster_mm: None,
            landmarks: false,
            seed: 1,
            features,
        }
    }

    /// The weights these options name: `--model`, else the built-in model of the pipeline.
    ///
    /// # Errors
    /// As [`Model::load`].
    pub fn load_model(&self) -> Result<Model, CliError> {
        Model::load_or_builtin(self.model.as_deref(), self.paper)
    }

    /// The Localizer configuration these options select.
    pub fn config(&self) -> Config {
        let defaults = Config::default();
        if self.paper {
            let mut config = Config {
                k: self.k,
                strategy: Strategy::Embedding {
                    probes: self.probes,
                },
                rerank: None,
                estimator: EstimatorKind::Homography,
                ..defaults
            };
            config.fusion.mode = PositionMode::Neighbour;
            config.fusion.eps_m = self.cluster_mm.unwrap_or(PAPER_CLUSTER_MM) * 1e-3;
            return config;
        }
        let strategy = match (self.retrieval, defaults.strategy) {
            (Some(RetrievalKind::Voting), _) => Strategy::Voting(FeatureVoting::default()),
            (Some(RetrievalKind::Embedding), _) => Strategy::Embedding {
                probes: self.probes,
            },
            (None, Strategy::Embedding { .. }) => Strategy::Embedding {
                probes: self.probes,
            },
            (None, other) => other,
        };
        let strategy = match (strategy, self.voters) {
            (Strategy::Voting(v), Some(voters)) => Strategy::Voting(FeatureVoting { voters, ..v }),
            (Strategy::Auto(v), Some(voters)) => Strategy::Auto(FeatureVoting { voters, ..v }),
            (s, _) => s,
        };
        let mut config = Config {
            k: self.k,
            strategy,
            rerank: match self.rerank {
                Some(0) => None,
                Some(r) => Some(r),
                None => defaults.rerank,
            },
            estimator: self.estimator,
            ..Config::default()
        };
        config.fusion.mode = self.position.into();
        if let Some(mm) = self.cluster_mm {
            config.fusion.eps_m = mm * 1e-3;
        }
        config
    }
}

impl LocateArgs {
    /// [`describe`](Self::describe) for a run against `map_bytes`: a map of landmarks only is
    /// localized through its landmarks whatever the flags.
    pub fn describe_for(&self, map_bytes: &[u8]) -> String {
        let landmark_map = floor_db::Map::parse(map_bytes)
            .is_ok_and(|m| m.landmarks().is_some() && m.keypoint_count() == 0);
        if landmark_map && !self.landmarks {
            "landmarks (a landmark map)".to_owned()
        } else {
            self.describe()
        }
    }

    /// A short name of the configuration, for table rows.
    pub fn describe(&self) -> String {
        if self.baseline {
            return "baseline (paper)".to_owned();
        }
        if self.landmarks {
            return "landmarks".to_owned();
        }
        let c = self.config();
        if self.paper {
            return format!(
                "paper's pipeline (embedding kNN, homography, neighbour positions clustered within {} mm)",
                c.fusion.eps_m * 1e3
            );
        }
        let mut s = match c.strategy {
            Strategy::Embedding { probes: None } => "embedding kNN".to_owned(),
            Strategy::Embedding { probes: Some(p) } => format!("embedding IVF, {p} probes"),
            Strategy::Voting(_) => "feature voting".to_owned(),
            _ => "feature voting (embedding kNN if the map has no index)".to_owned(),
        };
        if let Some(r) = c.rerank {
            s += &format!(", re-ranked top {r}");
        }
        if self.position == PositionKind::Paper {
            s += ", paper positions";
        }
        if self.estimator != EstimatorKind::Auto {
            s += &format!(", {:?}", self.estimator).to_lowercase();
        }
        if let Some(mm) = self.cluster_mm {
            s += &format!(", clustered within {mm} mm");
        }
        s
    }
}

/// One localized frame.
#[derive(Clone, Debug)]
pub struct FrameResult {
    /// Seconds.
    pub timestamp: f64,
    /// Image path as the dataset names it.
    pub image: String,
    /// The fix; `None` when the frame could not even be turned into a graph.
    pub fix: Option<Fix>,
    /// Why the frame has no pose, if it has none.
    pub failure: Option<Failure>,
    /// How the answer was found (`floor run` tracks; every other command searches globally).
    pub mode: Mode,
    /// Ground truth `base_link`, if the dataset has it.
    pub truth: Option<Pose2>,
    /// Seconds spent in SIFT.
    pub features_s: f64,
    /// Seconds building the graph.
    pub graph_s: f64,
    /// Seconds computing the embedding alone (measured separately; 0 for the baseline).
    pub embed_s: f64,
    /// Seconds from graph to pose (embedding, search, matching, fits, fusion).
    pub locate_s: f64,
}

impl FrameResult {
    /// The result of `located` for the frame `rec`.
    pub fn new(rec: &floor_io::FrameRecord, located: Located, mode: Mode) -> Self {
        let t = located.timings;
        Self {
            timestamp: rec.timestamp,
            image: rec.image.clone(),
            fix: located.fix,
            failure: located.failure,
            mode,
            truth: rec.pose,
            features_s: t.features_s,
            graph_s: t.graph_s,
            embed_s: t.embed_s,
            locate_s: t.locate_s,
        }
    }

    /// A frame that could not be read: failed, with `bad input: ` and `why` (which names the
    /// file) as its reason.
    pub fn bad_input(rec: &floor_io::FrameRecord, why: &dyn std::fmt::Display) -> Self {
        Self {
            timestamp: rec.timestamp,
            image: rec.image.clone(),
            fix: None,
            failure: Some(Failure::BadInput(why.to_string())),
            mode: Mode::Lost,
            truth: rec.pose,
            features_s: 0.0,
            graph_s: 0.0,
            embed_s: 0.0,
            locate_s: 0.0,
        }
    }

    /// Whether the frame could not be read at all.
    pub fn bad_input_failure(&self) -> bool {
        matches!(self.failure, Some(Failure::BadInput(_)))
    }

    /// Whether the fix is usable.
    pub fn ok(&self) -> bool {
        self.fix.as_ref().is_some_and(|f| f.status == Status::Ok)
    }

    /// Graph -> pose plus features and graph, seconds.
    pub fn total_s(&self) -> f64 {
        self.features_s + self.graph_s + self.locate_s
    }
}

impl LocateArgs {
    /// floor-loc's options for these arguments (the embedding timed separately, for the
    /// evaluation's table).
    pub fn options(&self) -> Options {
        Options {
            config: self.config(),
            fast: self.features.fast,
            nodes: self.nodes,
            baseline: self.baseline,
            seed: self.seed,
            time_embedding: true,
            scale_tolerance: QUERY_SCALE_TOLERANCE,
            landmarks: self.landmarks.then(floor_localize::LandmarkConfig::default),
        }
    }
}

/// The frame localizer for `dataset`'s camera and mount against `map_bytes`, the map file
/// that `map` names (`--map floor.fmap`) in messages.
///
/// # Errors
/// The map or model is refused, they do not belong together, or the camera differs
/// ([`localizer_error`]).
pub fn frame_localizer<'a>(
    map_bytes: &'a [u8],
    map: &str,
    model: &'a Model,
    dataset: &Dataset,
    options: Options,
) -> Result<FrameLocalizer<'a>, CliError> {
    let meta = dataset.meta();
    FrameLocalizer::new(map_bytes, &model.bytes, meta.camera, meta.mount, options)
        .map_err(|e| localizer_error(e, map, map_bytes, model))
}

/// floor-loc's refusal in the command line's words: a flag out of range names the flag; a
/// refused map, a model that is not the map's (`map_bytes`), or another camera names `map`
/// (e.g. `--map floor.fmap`) and says what to do.
pub fn localizer_error(
    e: floor_loc::Error,
    map: &str,
    map_bytes: &[u8],
    model: &Model,
) -> CliError {
    use floor_db::MapError as M;
    use floor_localize::LocalizeError as L;
    let text = match e {
        floor_loc::Error::Localize(L::BadK { k }) => format!(
            "--k {k}: out of range; use 1 to {}",
            floor_localize::MAX_NEIGHBOURS
        ),
        floor_loc::Error::Nodes(n) => format!(
            "--nodes {n}: not supported; use one of {} (or leave --nodes out: the map's own \
             count)",
            node_counts()
        ),
        floor_loc::Error::Localize(
            e @ (L::Map(M::ModelMismatch { .. }) | L::DimensionMismatch { .. }),
        ) => format!(
            "{map}: built with another model than {} ({e}); {}",
            model.name,
            model_hint(map_bytes)
        ),
        floor_loc::Error::Map(e) | floor_loc::Error::Localize(L::Map(e)) => {
            return map_file_error(map, e);
        }
        floor_loc::Error::Weights(e) | floor_loc::Error::Localize(L::Weights(e)) => {
            format!("{}: not a usable weights file: {e}", model.name)
        }
        floor_loc::Error::Camera(what) => format!(
            "{map}: {what}; localize frames of the camera the map was built from, or build a \
             map from this camera's frames"
        ),
        e => format!("{map}: {e}"),
    };
    text.into()
}

/// Localizes every frame of `dataset` against `map_bytes`, one core, in order, each frame on
/// its own (a kidnapped-robot solution).
///
/// # Errors
/// The map or model is refused, they do not belong together, or the camera differs. Frames
/// that cannot be read or placed are results with a failure, not errors.
pub fn localize_dataset(
    map_bytes: &[u8],
    model: &Model,
    dataset: &Dataset,
    args: &LocateArgs,
    show_progress: bool,
) -> Result<Vec<FrameResult>, CliError> {
    let mut localizer = frame_localizer(map_bytes, "the map", model, dataset, args.options())?;
    localize_frames(&mut localizer, dataset, show_progress, &mut |_| Ok(()))
}

/// Localizes every frame of `dataset` with `localizer`, in order, handing each result to
/// `on_frame` as soon as it is known. A frame that cannot be read (a missing, unreadable,
/// truncated or foreign file, another size than the camera's) is a failed result whose
/// reason is `bad input: ` and the file's error, and the run goes on. After Ctrl-C (under
/// [`crate::interrupt::cooperate`]) it stops and returns the frames done.
///
/// # Errors
/// What `on_frame` returns.
pub fn localize_frames(
    localizer: &mut FrameLocalizer<'_>,
    dataset: &Dataset,
    show_progress: bool,
    on_frame: &mut dyn FnMut(&FrameResult) -> Result<(), CliError>,
) -> Result<Vec<FrameResult>, CliError> {
    let bar = if show_progress {
        progress(dataset.len(), "locate")
    } else {
        ProgressBar::hidden()
    };
    let mut out = Vec::with_capacity(dataset.len());
    for (i, rec) in dataset.frames().iter().enumerate() {
        if crate::interrupt::interrupted() {
            break;
        }
        let result = match dataset.load_image(i) {
            Ok(image) => {
                let located = localizer.locate(&grey_frame(&image)?);
                let mode = if located.ok_fix().is_some() {
                    Mode::Global
                } else {
                    Mode::Lost
                };
                if let Some(failure) = &located.failure {
                    log::debug!("{}: {failure}", rec.image);
                }
                FrameResult::new(rec, located, mode)
            }
            Err(e) => {
                bar.suspend(|| log::warn!("{e}; a failed frame, the run goes on"));
                FrameResult::bad_input(rec, &e)
            }
        };
        on_frame(&result)?;
        out.push(result);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}
