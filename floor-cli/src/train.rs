//! `floor train`: Siamese contrastive training (floor-train) on `floor synth` datasets.

use std::ops::Range;
use std::path::PathBuf;

use clap::Args;
use floor_gcn::{Activation, Output, Pooling};
use floor_train::{EdgeKind, LossKind, SiftMode, TrainOptions};

use crate::CliError;
use crate::choice::choice;
use crate::outputs::{self, Input, Output as OutputPath};

/// Arguments of `floor train`: floor-train's [`TrainOptions`], one flag each.
#[derive(Clone, Debug, Args)]
pub struct TrainArgs {
    /// Training floors: folders written by `floor synth` (`map/`, and `query/` for query
    /// anchors and validation).
    #[arg(long = "data", required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Validation floors (default: the training floors); their query frames in
    /// `--val-queries` decide early stopping.
    #[arg(long = "val-data", num_args = 1..)]
    pub val_data: Vec<PathBuf>,
    /// Query frames of each training floor used as anchors, `A..B` (`0..0` for none: map
    /// images only, as the paper).
    #[arg(long, default_value = "0..300", value_parser = parse_range)]
    pub train_queries: Range<usize>,
    /// Query frames of each validation floor used for validation recall, `A..B`.
    #[arg(long, default_value = "300..400", value_parser = parse_range)]
    pub val_queries: Range<usize>,
    /// Skip map images as anchors (train on query anchors only).
    #[arg(long)]
    pub no_map_anchors: bool,
    /// Output weights file (`.fgcn`).
    #[arg(long)]
    pub out: PathBuf,
    /// JSON training log (default: the output path with `.json`).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Feature cache folder (default: `$XDG_CACHE_HOME/floor-train` or `~/.cache/floor-train`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// SIFT mode of the features: `fast` (OpenCV's defaults without upsampling) or `upsampled`
    /// (OpenCV's defaults, 2x upsampling first).
    #[arg(long, default_value = "fast", value_parser = choice::<SiftMode>())]
    pub sift: SiftMode,
    /// Graph nodes `N` (the strongest keypoints).
    #[arg(long, default_value_t = 256)]
    pub nodes: usize,
    /// Layer widths after the 128 descriptor inputs, comma-separated; the last is the
    /// embedding size.
    #[arg(long, value_delimiter = ',', default_value = "64,64,32")]
    pub widths: Vec<usize>,
    /// Edge weights: `distance` (pixel distance, the paper), `gaussian` (`exp(-d^2 / 2
    /// sigma^2)` on coordinates over the image diagonal) or `knn` (gaussian kept between k
    /// nearest neighbours).
    #[arg(long, default_value = "gaussian", value_parser = choice::<EdgeKind>())]
    pub edge: EdgeKind,
    /// Gaussian kernel width, image diagonals (gaussian, knn).
    #[arg(long, default_value_t = 0.1, value_parser = floor_io::flags::positive::<f32>)]
    pub sigma: f32,
    /// Neighbours per node (knn).
    #[arg(long, default_value_t = 8)]
    pub knn_k: u16,
    /// Pooling: `attention` (SimGNN attention, the paper) or `mean` (mean of node features).
    #[arg(long, default_value = "mean", value_parser = choice::<Pooling>())]
    pub pooling: Pooling,
    /// Output normalisation: `softmax` (the paper), `l2` (unit Euclidean norm) or `identity`.
    #[arg(long, default_value = "l2", value_parser = choice::<Output>())]
    pub output: Output,
    /// Nonlinearity between layers: `relu` (the paper) or `identity`.
    #[arg(long, default_value = "relu", value_parser = choice::<Activation>())]
    pub activation: Activation,
    /// Contrastive margin (embedding distance beyond which negatives cost nothing).
    #[arg(long, default_value_t = 1.0, value_parser = floor_io::flags::positive::<f32>)]
    pub margin: f32,
    /// Loss: `contrastive` (Hadsell, Chopra and LeCun's, on pairs; the paper), `triplet`
    /// (ranking loss on squared distances, averaged over the negatives) or `infonce` (softmax
    /// over `-d^2 / temperature` of the positive and the negatives).
    #[arg(long, default_value = "contrastive", value_parser = choice::<LossKind>())]
    pub loss: LossKind,
    /// Triplet margin on squared distances.
    #[arg(long, default_value_t = 0.1, value_parser = floor_io::flags::positive::<f32>)]
    pub triplet_margin: f32,
    /// InfoNCE temperature (on squared distances).
    #[arg(long, default_value_t = 0.1, value_parser = floor_io::flags::positive::<f32>)]
    pub temperature: f32,
    /// Hard-negative mining: at the start of every hard (or, without curriculum, every)
    /// epoch, embed every map image and anchor with the current model; each anchor then
    /// trains against the `mine` negatives closest to it in embedding space (0: the
    /// curriculum's one random negative).
    #[arg(long, default_value_t = 0)]
    pub mine: usize,
    /// With mining: the positive is the one closest to the anchor in embedding space (any
    /// one relevant image among the k retrieved is enough), not the curriculum's.
    #[arg(long)]
    pub best_positive: bool,
    /// Adam step size.
    #[arg(long, default_value_t = 1e-3, value_parser = floor_io::flags::positive::<f32>)]
    pub lr: f32,
    /// Decoupled weight decay.
    #[arg(long, default_value_t = 1e-4, value_parser = floor_io::flags::non_negative::<f32>)]
    pub weight_decay: f32,
    /// Anchors per mini-batch (each gives one positive and one negative pair).
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Most epochs (one epoch: every anchor once).
    #[arg(long, default_value_t = 100)]
    pub epochs: usize,
    /// Epochs of the easy and medium levels; the rest is hard.
    #[arg(long, value_delimiter = ',', default_value = "3,3")]
    pub curriculum: Vec<usize>,
    /// Train without curriculum: every anchor draws its level at random.
    #[arg(long)]
    pub no_curriculum: bool,
    /// Stop after this many epochs of the last level without a better validation recall.
    #[arg(long, default_value_t = 10)]
    pub patience: usize,
    /// The `k` of the validation recall that early stopping watches (1, 3, 5 or 15).
    #[arg(long, default_value_t = 3)]
    pub stop_k: usize,
    /// A positive covers at least this fraction of the anchor's footprint.
    #[arg(long, default_value_t = 0.5, value_parser = floor_io::flags::fraction::<f32>)]
    pub positive_overlap: f32,
    /// A negative covers at most this fraction of the anchor's footprint.
    #[arg(long, default_value_t = 0.1, value_parser = floor_io::flags::fraction::<f32>)]
    pub negative_overlap: f32,
    /// Augmentation: probability of dropping each keypoint.
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::fraction::<f32>)]
    pub dropout: f32,
    /// Augmentation: probability of rotating a view (keypoints leaving the frame are lost).
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::fraction::<f32>)]
    pub rotate: f32,
    /// Augmentation: smallest side fraction of a random crop (1: none).
    #[arg(long, default_value_t = 1.0, value_parser = parse_crop)]
    pub crop_min: f32,
    /// Keep every bias at zero (no learned offset of the embedding; an offset learned on the
    /// training floors can crowd out the differences between images of another floor kind
    /// once the output is L2-normalised).
    #[arg(long)]
    pub freeze_bias: bool,
    /// Stop starting epochs after this many seconds (the best model so far is kept).
    #[arg(long, default_value_t = 840.0, value_parser = floor_io::flags::positive::<f64>)]
    pub time_limit: f64,
    /// Seed of initialisation, shuffling, pair choice and augmentation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl TrainArgs {
    /// The library's options these flags spell.
    pub fn options(&self) -> TrainOptions {
        TrainOptions {
            data: self.data.clone(),
            val_data: self.val_data.clone(),
            train_queries: self.train_queries.clone(),
            val_queries: self.val_queries.clone(),
            no_map_anchors: self.no_map_anchors,
            out: self.out.clone(),
            log: self.log.clone(),
            cache: self.cache.clone(),
            sift: self.sift,
            nodes: self.nodes,
            widths: self.widths.clone(),
            edge: self.edge,
            sigma: self.sigma,
            knn_k: self.knn_k,
            pooling: self.pooling,
            output: self.output,
            activation: self.activation,
            margin: self.margin,
            loss: self.loss,
            triplet_margin: self.triplet_margin,
            temperature: self.temperature,
            mine: self.mine,
            best_positive: self.best_positive,
            lr: self.lr,
            weight_decay: self.weight_decay,
            batch: self.batch,
            epochs: self.epochs,
            curriculum: self.curriculum.clone(),
            no_curriculum: self.no_curriculum,
            patience: self.patience,
            stop_k: self.stop_k,
            positive_overlap: self.positive_overlap,
            negative_overlap: self.negative_overlap,
            dropout: self.dropout,
            rotate: self.rotate,
            crop_min: self.crop_min,
            freeze_bias: self.freeze_bias,
            time_limit: self.time_limit,
            seed: self.seed,
            threads: self.threads,
            quiet: self.quiet,
        }
    }
}

/// `--crop-min`: a side fraction in `(0, 1]`.
fn parse_crop(s: &str) -> Result<f32, String> {
    let v = floor_io::flags::fraction::<f32>(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err("must be greater than 0 and at most 1".into())
    }
}

/// `A..B` frame ranges.
fn parse_range(s: &str) -> Result<Range<usize>, String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("expected A..B, got {s:?}"))?;
    let a: usize = a.trim().parse().map_err(|e| format!("{s:?}: {e}"))?;
    let b: usize = b.trim().parse().map_err(|e| format!("{s:?}: {e}"))?;
    if b < a {
        return Err(format!("{s:?}: end before start"));
    }
    Ok(a..b)
}

/// Runs `floor train` and prints where the model and the log went, and their recall.
///
/// # Errors
/// Whatever floor-train reports (bad options, unreadable datasets, unwritable outputs).
pub fn run(args: &TrainArgs) -> Result<(), CliError> {
    let mut inputs: Vec<Input<'_>> = args
        .data
        .iter()
        .map(|d| Input::Folder("--data", d))
        .chain(args.val_data.iter().map(|d| Input::Folder("--val-data", d)))
        .collect();
    let map_sets: Vec<std::path::PathBuf> = args
        .data
        .iter()
        .chain(&args.val_data)
        .flat_map(|d| [d.join("map"), d.join("query")])
        .collect();
    inputs.extend(map_sets.iter().map(|d| Input::Folder("--data", d)));
    let mut outs = vec![OutputPath::File("--out", &args.out)];
    if let Some(log) = &args.log {
        outs.push(OutputPath::File("--log", log));
    }
    if let Some(cache) = &args.cache {
        outs.push(OutputPath::Folder("--cache", cache));
    }
    outputs::check(&inputs, &outs)?;
    let s = floor_train::run(&args.options())?;
    let r = |v: &floor_train::eval::Recall| {
        format!(
            "{:.3}/{:.3}/{:.3}/{:.3}",
            v.at[0], v.at[1], v.at[2], v.at[3]
        )
    };
    eprintln!(
        "{}: {} epochs, best epoch {}; validation recall@1/3/5/15 {} (untrained {}); log {}",
        s.out.display(),
        s.epochs,
        s.best_epoch,
        r(&s.best),
        r(&s.untrained),
        s.log.display()
    );
    Ok(())
}
