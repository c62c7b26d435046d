//! What several commands share: the model, the feature front end, the node-count dispatch,
//! map building and localizing a dataset frame by frame with per-stage timings.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use floor_db::{Map, MapBuilder, MapImage, Quantization};
use floor_features::{ImageView, Sift, SiftConfig};
use floor_gcn::{Scratch as GcnScratch, Weights};
use floor_graph::{Camera, Descriptor, Graph, ImageSize, Keypoint};
use floor_io::{Dataset, GrayImage, Pose2};
use floor_loc::{Failure, Frame, FrameLocalizer, Located, Mode, Options};
use floor_localize::{Config, EstimatorKind, FeatureVoting, Fix, Status, Strategy};
use floor_pose::PositionMode;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::CliError;

/// The default model, `models/default.fgcn`, built into the binary.
pub const DEFAULT_MODEL: &[u8] = include_bytes!("../../models/default.fgcn");

/// The paper's model, `models/paper.fgcn` (three GCN layers on pixel-distance edges,
/// attention pooling, softmax output, contrastive loss with the curriculum on map-image
/// pairs), built into the binary for `--paper`.
pub const PAPER_MODEL: &[u8] = include_bytes!("../../models/paper.fgcn");

/// The paper pipeline's DBSCAN radius over the neighbours' own positions, millimetres: one
/// and a half map spacings at the paper's density (21.4 mm), so that the neighbours around
/// the query form one cluster and a stray neighbour another (the paper gives no value).
pub const PAPER_CLUSTER_MM: f64 = 32.0;

/// Node counts the commands are compiled for (`Graph<N>` is sized at compile time).
pub use floor_loc::NODE_COUNTS;

/// Calls `$f::<N>($args)` for the runtime node count `$n`, or returns an error naming the
/// supported counts.
macro_rules! with_nodes {
    ($n:expr, $f:ident ( $($arg:expr),* $(,)? )) => {
        match $n {
            16 => $f::<16>($($arg),*),
            32 => $f::<32>($($arg),*),
            64 => $f::<64>($($arg),*),
            128 => $f::<128>($($arg),*),
            192 => $f::<192>($($arg),*),
            256 => $f::<256>($($arg),*),
            320 => $f::<320>($($arg),*),
            512 => $f::<512>($($arg),*),
            n => Err(format!(
                "--nodes {n}: not supported; use one of {}",
                $crate::common::node_counts()
            )
            .into()),
        }
    };
}
pub(crate) use with_nodes;

/// The supported node counts as a reader writes them: `16, 32, ..., 512`.
pub fn node_counts() -> String {
    let counts: Vec<String> = NODE_COUNTS.iter().map(usize::to_string).collect();
    counts.join(", ")
}

/// A weights file in memory and where it came from.
#[derive(Debug)]
pub struct Model {
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// `models/default.fgcn (built in)` or the path.
    pub name: String,
}

impl Model {
    /// Reads `path`, or the built-in default model; checks it whole.
    ///
    /// # Errors
    /// The file cannot be read, or floor-gcn refuses it (the message names the problem).
    pub fn load(path: Option<&Path>) -> Result<Self, CliError> {
        Self::load_or_builtin(path, false)
    }

    /// Reads `path`, or the built-in model: the paper's with `paper`, else the default.
    ///
    /// # Errors
    /// As [`Model::load`].
    pub fn load_or_builtin(path: Option<&Path>, paper: bool) -> Result<Self, CliError> {
        let (bytes, name) = match path {
            Some(p) => (
                std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()))?,
                p.display().to_string(),
            ),
            None if paper => (
                PAPER_MODEL.to_vec(),
                "models/paper.fgcn (built in)".to_owned(),
            ),
            None => (
                DEFAULT_MODEL.to_vec(),
                "models/default.fgcn (built in)".to_owned(),
            ),
        };
        Weights::parse(&bytes).map_err(|e| {
            format!(
                "{name}: not a usable weights file: {e}; give a .fgcn file written by `floor \
                 train`, or leave --model out for the built-in model"
            )
        })?;
        Ok(Self { bytes, name })
    }

    /// The checked view.
    ///
    /// # Errors
    /// Never after [`Model::load`]; kept fallible so no path can panic.
    pub fn weights(&self) -> Result<Weights<'_>, CliError> {
        Ok(Weights::parse(&self.bytes)?)
    }
}

/// Options of the feature front end.
#[derive(Clone, Copy, Debug, Args)]
pub struct FeatureArgs {
    /// SIFT without the initial 2x upsampling (faster; the camera-rate mode).
    #[arg(long)]
    pub fast: bool,
}

impl FeatureArgs {
    /// The detector, keeping the `nodes` strongest keypoints.
    ///
    /// # Errors
    /// floor-features refuses the configuration.
    pub fn sift(&self, nodes: usize) -> Result<Sift, CliError> {
        let config = if self.fast {
            SiftConfig::fast()
        } else {
            SiftConfig::default()
        };
        Ok(Sift::new(config.with_max_features(nodes))?)
    }
}

/// Keypoints and descriptors of one image.
pub type Features = (Vec<Keypoint>, Vec<Descriptor>);

/// Runs SIFT on a grey image.
///
/// # Errors
/// floor-features refuses the image (too small, too large).
pub fn features(
    sift: &mut Sift,
    image: &GrayImage,
    camera: Option<&Camera>,
) -> Result<Features, CliError> {
    features_at(sift, image, camera, camera.map(|c| c.metres_per_pixel))
}

/// As [`features`], rectified into the ideal camera of scale `metres_per_pixel` (a map's):
/// a query camera whose scale differs from the map's by a few per cent still matches it.
///
/// # Errors
/// As [`features`].
pub fn features_at(
    sift: &mut Sift,
    image: &GrayImage,
    camera: Option<&Camera>,
    metres_per_pixel: Option<f64>,
) -> Result<Features, CliError> {
    let (w, h) = image.dimensions();
    let view = ImageView::packed(image.as_raw().as_slice(), w, h)?;
    let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
    sift.detect_and_compute(view, &mut keypoints, &mut descriptors)?;
    let target = metres_per_pixel.zip(camera);
    match target.filter(|(s, c)| c.optics.is_some() || *s != c.metres_per_pixel) {
        None => Ok((keypoints, descriptors)),
        Some((s, camera)) => Ok(rectify(camera, s, &keypoints, &descriptors)),
    }
}

/// Keypoints moved to where the ideal camera of scale `metres_per_pixel` would see them
/// (floor-loc's `rectify_in_place`), strongest first as before; those that leave the image or
/// that the lens model cannot invert are dropped with their descriptors.
pub fn rectify(
    camera: &Camera,
    metres_per_pixel: f64,
    keypoints: &[Keypoint],
    descriptors: &[Descriptor],
) -> Features {
    let (mut k, mut d) = (keypoints.to_vec(), descriptors.to_vec());
    floor_loc::rectify_in_place(camera, metres_per_pixel, &mut k, &mut d);
    (k, d)
}

/// The graph of the `N` strongest keypoints.
///
/// # Errors
/// Fewer than 3 usable keypoints, or keypoints off the image.
pub fn graph<const N: usize>(
    size: (u32, u32),
    (keypoints, descriptors): &Features,
) -> Result<Box<Graph<N>>, CliError> {
    Ok(Box::new(Graph::from_features(
        ImageSize::new(size.0, size.1),
        keypoints,
        descriptors,
    )?))
}

/// A progress bar on stderr for `len` items (hidden when stderr is not a terminal).
pub fn progress(len: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    if let Ok(style) =
        ProgressStyle::with_template("{msg:>10} {wide_bar} {pos}/{len} {elapsed_precise} eta {eta}")
    {
        bar.set_style(style);
    }
    bar.set_message(what.to_owned());
    bar
}

/// The camera a map of `dataset` stores: the ideal camera of the dataset's size and scale,
/// which its keypoints are rectified into.
pub fn map_camera(dataset: &Dataset) -> Camera {
    let c = dataset.meta().camera;
    Camera::ideal(c.width, c.height, c.metres_per_pixel)
}

/// Keypoint selection of compressed maps on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SelectionArg {
    /// The keypoints that the most overlapping map images detect again (ties by response).
    Repeatable,
    /// The strongest by detector response.
    Strongest,
}

/// Optional map sections.
#[derive(Clone, Copy, Debug, Args)]
pub struct MapOptions {
    /// Add the descriptor index for feature voting (`--retrieval voting`): this many
    /// strongest descriptors per image, PCA-reduced to 16 bytes.
    #[arg(long, default_value_t = 32)]
    pub vote_per_image: usize,
    /// PCA components (bytes) per descriptor index entry.
    #[arg(long, default_value_t = 16)]
    pub vote_dims: usize,
    /// Leave the descriptor index out.
    #[arg(long)]
    pub no_vote_index: bool,
    /// Store keypoint descriptors as PCA codes of this many bytes (and at most
    /// `--keep-keypoints` per image) instead of 128-byte SIFT descriptors.
    #[arg(long)]
    pub compress: Option<usize>,
    /// Keypoints kept per image with `--compress`.
    #[arg(long, default_value_t = 256)]
    pub keep_keypoints: usize,
    /// Which keypoints `--compress` keeps.
    #[arg(long, value_enum, default_value_t = SelectionArg::Repeatable)]
    pub selection: SelectionArg,
    /// With `--selection repeatable`: pixels between a keypoint's predicted position in an
    /// overlapping map image and the keypoint detected there.
    #[arg(long, default_value_t = 1.5, value_parser = floor_io::flags::positive::<f32>)]
    pub repeat_radius: f32,
    /// Spatial cells of this side, metres, for the pose prior (tracking mode).
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub cells: Option<f64>,
    /// Inverted-file index with this many lists (large maps; `--probes` at query time).
    #[arg(long)]
    pub ivf: Option<usize>,
}

impl Default for MapOptions {
    fn default() -> Self {
        Self {
            vote_per_image: 32,
            vote_dims: 16,
            no_vote_index: false,
            compress: None,
            keep_keypoints: 256,
            selection: SelectionArg::Repeatable,
            repeat_radius: 1.5,
            cells: None,
            ivf: None,
        }
    }
}

impl MapOptions {
    fn apply(&self, builder: &mut MapBuilder) -> Result<(), CliError> {
        // The builder's refusal of an option, naming the flags (not "image 0").
        let flags = |flags: String| {
            move |e: floor_db::MapError| -> CliError {
                match e {
                    floor_db::MapError::BadInput { what, .. } => format!("{flags}: {what}"),
                    e => format!("{flags}: {e}"),
                }
                .into()
            }
        };
        if !self.no_vote_index {
            builder
                .vote_index(floor_db::VoteOptions {
                    per_image: self.vote_per_image,
                    dims: self.vote_dims,
                    ..floor_db::VoteOptions::default()
                })
                .map_err(flags(format!(
                    "--vote-per-image {} --vote-dims {}",
                    self.vote_per_image, self.vote_dims
                )))?;
        }
        if let Some(dims) = self.compress {
            builder
                .compress_keypoints(floor_db::CompressOptions {
                    dims,
                    max_keypoints: self.keep_keypoints,
                    selection: match self.selection {
                        SelectionArg::Repeatable => floor_db::Selection::Repeatable {
                            radius: self.repeat_radius,
                        },
                        SelectionArg::Strongest => floor_db::Selection::Strongest,
                    },
                })
                .map_err(flags(format!(
                    "--compress {dims} --keep-keypoints {}",
                    self.keep_keypoints
                )))?;
        }
        if let Some(side) = self.cells {
            builder
                .spatial_cells(side)
                .map_err(flags(format!("--cells {}", floor_io::flags::show(side))))?;
        }
        if let Some(lists) = self.ivf {
            builder
                .inverted_file(lists, 1)
                .map_err(flags(format!("--ivf {lists}")))?;
        }
        Ok(())
    }
}

/// Builds a map file from the given frames of a mapping dataset (`(frame index, camera pose)`,
/// from the ground truth or a survey): features, graphs and embeddings on every core, then
/// the images in the order given.
///
/// # Errors
/// An image cannot be read or has too few keypoints, or the map builder refuses an entry;
/// the message names the image.
pub fn build_map<const N: usize>(
    dataset: &Dataset,
    frames: &[(usize, Pose2)],
    model: &Model,
    feature_args: &FeatureArgs,
    options: &MapOptions,
    show_progress: bool,
) -> Result<Vec<u8>, CliError> {
    build_map_onto::<N>(
        None,
        dataset,
        frames,
        model,
        feature_args,
        options,
        show_progress,
    )
}

/// [`build_map`] onto an existing map: its images first (graphs rebuilt from the keypoints
/// and full descriptors it stores, embeddings recomputed with the same model, poses kept),
/// then the new frames.
///
/// # Errors
/// As [`build_map`]; the old map keeps no full descriptors (`--compress`), has another node
/// count, or was built with another model.
pub fn build_map_onto<const N: usize>(
    old: Option<&Map<'_>>,
    dataset: &Dataset,
    frames: &[(usize, Pose2)],
    model: &Model,
    feature_args: &FeatureArgs,
    options: &MapOptions,
    show_progress: bool,
) -> Result<Vec<u8>, CliError> {
    build_map_corrected::<N>(
        old,
        dataset,
        frames,
        model,
        feature_args,
        options,
        show_progress,
        &|_, features| features,
    )
}

/// A frame's rectified features corrected before its graph is built: the dataset index of
/// the frame and its features, strongest first.
pub type Correction<'a> = &'a (dyn Fn(usize, Features) -> Features + Sync);

/// [`build_map_onto`] with each frame's rectified features passed through `correct` first (a
/// survey's per-frame camera estimate).
///
/// # Errors
/// As [`build_map_onto`].
#[allow(clippy::too_many_arguments)]
pub fn build_map_corrected<const N: usize>(
    old: Option<&Map<'_>>,
    dataset: &Dataset,
    frames: &[(usize, Pose2)],
    model: &Model,
    feature_args: &FeatureArgs,
    options: &MapOptions,
    show_progress: bool,
    correct: Correction<'_>,
) -> Result<Vec<u8>, CliError> {
    let weights = model.weights()?;
    let camera = dataset.meta().camera;
    let dim = weights.config().embedding_len();
    let nodes = u16::try_from(N).map_err(|_| "node count too large")?;
    let mut builder = MapBuilder::new(
        map_camera(dataset),
        weights.identity(),
        nodes,
        dim,
        Quantization::SymmetricI8,
    )?;
    builder.mount(dataset.meta().mount)?;
    options.apply(&mut builder)?;
    let bar = if show_progress {
        progress(frames.len(), "map")
    } else {
        ProgressBar::hidden()
    };
    type Entry<const N: usize> = (Box<Graph<N>>, Vec<f32>, Pose2);
    let entries: Vec<Result<Entry<N>, CliError>> = frames
        .par_iter()
        .map_init(
            || (feature_args.sift(N), Box::new(GcnScratch::<N>::new())),
            |(sift, scratch), &(i, pose)| {
                let name = dataset.root().join(&dataset.frames()[i].image);
                let name = name.display();
                let sift = sift.as_mut().map_err(|e| e.to_string())?;
                let image = dataset.load_image(i)?;
                let feats =
                    features(sift, &image, Some(&camera)).map_err(|e| format!("{name}: {e}"))?;
                let feats = correct(i, feats);
                let g = graph::<N>(image.dimensions(), &feats).map_err(|e| {
                    format!(
                        "{name}: {e}; every map image needs floor texture (leave this frame out \
                         of images.csv, or check its exposure and focus)"
                    )
                })?;
                let e = floor_gcn::embed(&weights, &g, scratch)
                    .map_err(|e| format!("{name}: embedding: {e}"))?;
                bar.inc(1);
                Ok((g, e.as_slice().to_vec(), pose))
            },
        )
        .collect();
    bar.finish_and_clear();
    if let Some(old) = old {
        if usize::from(old.nodes()) != N {
            return Err(format!(
                "--nodes {N}: the map to extend has {} nodes per image; pass --nodes {}",
                old.nodes(),
                old.nodes()
            )
            .into());
        }
        if old.model_identity() != weights.identity() {
            return Err(format!(
                "--extend: the map was built with another model than {}; pass the one it was \
                 built with as --model",
                model.name
            )
            .into());
        }
        let mut scratch = Box::new(GcnScratch::<N>::new());
        for i in 0..old.len() {
            let g = stored_graph::<N>(old, i)?;
            let e = floor_gcn::embed(&weights, &g, &mut scratch)
                .map_err(|e| format!("map image {i}: embedding: {e}"))?;
            let pose = old
                .pose(i)
                .ok_or_else(|| format!("map image {i}: no pose"))?;
            builder
                .add(&MapImage {
                    pose,
                    embedding: e.as_slice(),
                    keypoints: g.keypoints(),
                    descriptors: g.descriptors(),
                })
                .map_err(|e| format!("map image {i}: {e}"))?;
        }
    }
    for (&(i, _), entry) in frames.iter().zip(entries) {
        let (g, embedding, pose) = entry?;
        builder
            .add(&MapImage {
                pose: [pose.x, pose.y, pose.yaw],
                embedding: &embedding,
                keypoints: g.keypoints(),
                descriptors: g.descriptors(),
            })
            .map_err(|e| {
                let path = dataset.root().join(&dataset.frames()[i].image);
                format!("{}: {e}", path.display())
            })?;
    }
    Ok(builder.build()?)
}

/// The graph of map image `i` of `map` rebuilt from the map's stored keypoints (strongest first, as
/// the builder wrote them) and full descriptors.
pub fn stored_graph<const N: usize>(map: &Map<'_>, i: usize) -> Result<Graph<N>, CliError> {
    let kps = map
        .keypoints(i)
        .ok_or_else(|| format!("map image {i}: no keypoints"))?;
    let n = kps.len();
    let mut keypoints = Vec::with_capacity(n);
    let mut descriptors = Vec::with_capacity(n);
    for j in 0..n {
        let (Some([x, y]), Some(d)) = (kps.position(j), kps.descriptor(j)) else {
            return Err(format!(
                "map image {i}: keypoint {j} has no full descriptor (rebuilding a map image's \
                 graph needs a map built without --compress)"
            )
            .into());
        };
        keypoints.push(Keypoint {
            x,
            y,
            size: 1.0,
            angle: 0.0,
            // Stored strongest first: keep that order when the graph picks its N nodes.
            response: (n - j) as f32,
            octave: 0,
        });
        descriptors.push(Descriptor(*d));
    }
    let c = map.camera();
    Ok(
        Graph::from_features(ImageSize::new(c.width, c.height), &keypoints, &descriptors)
            .map_err(|e| format!("map image {i}: {e}"))?,
    )
}

/// Every frame of a map set with its ground-truth camera pose.
///
/// # Errors
/// A frame has no pose.
pub fn ground_truth_frames(dataset: &Dataset) -> Result<Vec<(usize, Pose2)>, CliError> {
    (0..dataset.len())
        .map(|i| {
            dataset.camera_pose(i).map(|p| (i, p)).ok_or_else(|| {
                format!("{}: a map image needs a pose", dataset.frames()[i].image).into()
            })
        })
        .collect()
}

/// Position modes on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PositionArg {
    /// The query centre projected through each neighbour's fitted transform (sub-pixel).
    Projected,
    /// The neighbours' own positions, as the paper does.
    Paper,
}

/// Estimators on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EstimatorArg {
    /// Chosen per neighbour: homography when its inliers pin one down, similarity when not,
    /// rigid when they are few (the default; the choice is in `frames.csv`).
    Auto,
    /// Rotation and translation (3 DoF).
    Rigid,
    /// Rotation, translation and scale within 0.9..1.1 (4 DoF).
    Similarity,
    /// Homography (8 DoF), the paper's choice.
    Homography,
}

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

/// Retrieval strategies on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RetrievalArg {
    /// The embedding's nearest map images (the paper's stage 2).
    Embedding,
    /// Feature voting over the map's descriptor index.
    Voting,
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
    /// Where positions come from.
    #[arg(long, value_enum, default_value_t = PositionArg::Projected)]
    pub position: PositionArg,
    /// Transform fitted per neighbour.
    #[arg(long, value_enum, default_value_t = EstimatorArg::Auto)]
    pub estimator: EstimatorArg,
    /// Retrieval strategy (default: the Localizer's default).
    #[arg(long, value_enum)]
    pub retrieval: Option<RetrievalArg>,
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
            position: PositionArg::Projected,
            estimator: EstimatorArg::Auto,
            retrieval: None,
            probes: None,
            rerank: None,
            voters: None,
            baseline: false,
            paper: false,
            cluster_mm: None,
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
            (Some(RetrievalArg::Voting), _) => Strategy::Voting(FeatureVoting::default()),
            (Some(RetrievalArg::Embedding), _) => Strategy::Embedding {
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
            estimator: match self.estimator {
                EstimatorArg::Auto => EstimatorKind::Auto,
                EstimatorArg::Rigid => EstimatorKind::Rigid,
                EstimatorArg::Similarity => EstimatorKind::Similarity,
                EstimatorArg::Homography => EstimatorKind::Homography,
            },
            ..Config::default()
        };
        config.fusion.mode = match self.position {
            PositionArg::Projected => PositionMode::Projected,
            PositionArg::Paper => PositionMode::Neighbour,
        };
        if let Some(mm) = self.cluster_mm {
            config.fusion.eps_m = mm * 1e-3;
        }
        config
    }
}

impl LocateArgs {
    /// A short name of the configuration, for table rows.
    pub fn describe(&self) -> String {
        if self.baseline {
            return "baseline (paper)".to_owned();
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
        if self.position == PositionArg::Paper {
            s += ", paper positions";
        }
        if self.estimator != EstimatorArg::Auto {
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

/// A map file floor-db refuses, named as `map` (`--map floor.fmap`), with what to do.
pub fn map_file_error(map: &str, e: floor_db::MapError) -> CliError {
    let e = e.to_string();
    format!(
        "{map}: not a usable map file ({}); give a map written by `floor map`, or build it \
         again if it was cut short",
        e.trim_start_matches("map file: ")
    )
    .into()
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

/// What to do when the map was not built with the model given: name the built-in model it was
/// built with, if it was, else ask for the right `--model`.
fn model_hint(map_bytes: &[u8]) -> String {
    let built_with = floor_db::Map::parse(map_bytes).map(|m| m.model_identity());
    match built_with {
        Ok(id) if id == floor_gcn::identity(PAPER_MODEL) => {
            "it was built with the built-in paper model: pass --paper".to_owned()
        }
        Ok(id) if id == floor_gcn::identity(DEFAULT_MODEL) => {
            "it was built with the built-in default model: leave out --model and --paper".to_owned()
        }
        _ => "pass the model it was built with as --model, or build the map again with this \
              one"
        .to_owned(),
    }
}

/// An 8-bit grey image as a frame.
///
/// # Errors
/// Never for an image the `image` crate made; kept fallible so no path can panic.
pub fn grey_frame(image: &GrayImage) -> Result<Frame<'_>, CliError> {
    let (w, h) = image.dimensions();
    Ok(Frame::grey8(image.as_raw(), w, h)?)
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

/// How far a query camera's scale may differ from the map's (relative): within it, keypoints
/// are rectified into the map's scale; beyond it, the frames are refused (a camera that far
/// off is another camera, or a wrong calibration).
pub const QUERY_SCALE_TOLERANCE: f64 = 0.05;

/// Refuses a dataset whose camera is not the map's: another image size, or a scale that
/// differs by more than `tolerance` (relative); floor-loc's check, with the map's words.
///
/// # Errors
/// Size or scale differ.
pub fn check_camera(map: &Map<'_>, camera: Camera, tolerance: f64) -> Result<(), CliError> {
    Ok(floor_loc::check_camera(map, &camera, tolerance)?)
}

/// The map's node count, for query graphs of the same size.
///
/// # Errors
/// The map is refused.
pub fn map_nodes(map_bytes: &[u8]) -> Result<usize, CliError> {
    Ok(usize::from(Map::parse(map_bytes)?.nodes()))
}

/// Reads the map file that `flag` (`--map`, `--extend`, ...) gives.
///
/// # Errors
/// It cannot be read; the message names the flag and the file.
pub fn read_map(flag: &str, path: &Path) -> Result<Vec<u8>, CliError> {
    std::fs::read(path).map_err(|e| {
        let hint = if e.kind() == std::io::ErrorKind::NotFound {
            "; build a map with `floor map`"
        } else {
            ""
        };
        format!("{flag} {}: {e}{hint}", path.display()).into()
    })
}

/// Median of `v` (sorted in place); NaN when empty.
pub fn median(v: &mut [f64]) -> f64 {
    quantile(v, 0.5)
}

/// The `q` quantile of `v` by nearest rank (sorted in place); NaN when empty.
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[i]
}
