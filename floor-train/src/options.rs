//! The options of a training run: what to train on, the model, the loss and the schedule.
//!
//! [`TrainOptions`] is plain data: a front end (the `floor train` command) fills it from its
//! own arguments and [`TrainOptions::check`] refuses values out of range, naming the option.

use std::ops::Range;
use std::path::{Path, PathBuf};

use floor_features::SiftConfig;
use floor_gcn::{Activation, ModelConfig, Output, Pooling};
use floor_graph::EdgeWeight;
use serde::{Serialize, Serializer};

use crate::TrainError;
use crate::data::Level;
use crate::graph::Augment;

/// Edge-weight function (floor-graph's `EdgeWeight`; `sigma` and `knn_k` are its parameters).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeKind {
    /// Pixel distance (the paper).
    Distance,
    /// `exp(-d^2 / 2 sigma^2)` on coordinates over the image diagonal.
    Gaussian,
    /// Gaussian kept between k nearest neighbours.
    Knn,
}

floor_graph::named_enum!(EdgeKind, "edge weight", [Distance => "distance", Gaussian => "gaussian", Knn => "knn"]);

/// Training loss.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LossKind {
    /// Hadsell, Chopra and LeCun's contrastive loss on pairs (the paper).
    Contrastive,
    /// Triplet ranking loss on squared distances, averaged over the negatives.
    Triplet,
    /// InfoNCE: softmax over `-d^2 / temperature` of the positive and the negatives.
    Infonce,
}

floor_graph::named_enum!(LossKind, "loss", [Contrastive => "contrastive", Triplet => "triplet", Infonce => "infonce"]);

/// SIFT mode of the cached features.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SiftMode {
    /// OpenCV's defaults without upsampling (`SiftConfig::fast`).
    Fast,
    /// OpenCV's defaults (2x upsampling first).
    Upsampled,
}

floor_graph::named_enum!(SiftMode, "SIFT mode", [Fast => "fast", Upsampled => "upsampled"]);

/// A choice in the log as its word.
fn word<T: core::fmt::Display, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(value)
}

/// Options of a training run; [`TrainOptions::new`] gives the defaults.
#[derive(Clone, Debug, Serialize)]
pub struct TrainOptions {
    /// Training floors: folders written by `floor synth` (`map/`, and `query/` for query
    /// anchors and validation).
    pub data: Vec<PathBuf>,
    /// Validation floors (default: the training floors); their query frames in
    /// `--val-queries` decide early stopping.
    pub val_data: Vec<PathBuf>,
    /// Query frames of each training floor used as anchors, `A..B` (`0..0` for none: map
    /// images only, as the paper).
    pub train_queries: Range<usize>,
    /// Query frames of each validation floor used for validation recall, `A..B`.
    pub val_queries: Range<usize>,
    /// Skip map images as anchors (train on query anchors only).
    pub no_map_anchors: bool,
    /// Output weights file (`.fgcn`).
    pub out: PathBuf,
    /// JSON training log (default: the output path with `.json`).
    pub log: Option<PathBuf>,
    /// Feature cache folder (default: `$XDG_CACHE_HOME/floor-train` or `~/.cache/floor-train`).
    pub cache: Option<PathBuf>,
    /// SIFT mode.
    #[serde(serialize_with = "word")]
    pub sift: SiftMode,
    /// Graph nodes `N` (the strongest keypoints).
    pub nodes: usize,
    /// Layer widths after the 128 descriptor inputs, comma-separated; the last is the
    /// embedding size.
    pub widths: Vec<usize>,
    /// Edge weights.
    #[serde(serialize_with = "word")]
    pub edge: EdgeKind,
    /// Gaussian kernel width, image diagonals (gaussian, knn).
    pub sigma: f32,
    /// Neighbours per node (knn).
    pub knn_k: u16,
    /// Pooling.
    #[serde(serialize_with = "word")]
    pub pooling: Pooling,
    /// Output normalisation.
    #[serde(serialize_with = "word")]
    pub output: Output,
    /// Nonlinearity between layers.
    #[serde(serialize_with = "word")]
    pub activation: Activation,
    /// Contrastive margin (embedding distance beyond which negatives cost nothing).
    pub margin: f32,
    /// Loss.
    #[serde(serialize_with = "word")]
    pub loss: LossKind,
    /// Triplet margin on squared distances.
    pub triplet_margin: f32,
    /// InfoNCE temperature (on squared distances).
    pub temperature: f32,
    /// Hard-negative mining: at the start of every hard (or, without curriculum, every)
    /// epoch, embed every map image and anchor with the current model; each anchor then
    /// trains against the `mine` negatives closest to it in embedding space (0: the
    /// curriculum's one random negative).
    pub mine: usize,
    /// With mining: the positive is the one closest to the anchor in embedding space (any
    /// one relevant image among the k retrieved is enough), not the curriculum's.
    pub best_positive: bool,
    /// Adam step size.
    pub lr: f32,
    /// Decoupled weight decay.
    pub weight_decay: f32,
    /// Anchors per mini-batch (each gives one positive and one negative pair).
    pub batch: usize,
    /// Most epochs (one epoch: every anchor once).
    pub epochs: usize,
    /// Epochs of the easy and medium levels; the rest is hard.
    pub curriculum: Vec<usize>,
    /// Train without curriculum: every anchor draws its level at random.
    pub no_curriculum: bool,
    /// Stop after this many epochs of the last level without a better validation recall.
    pub patience: usize,
    /// The `k` of the validation recall that early stopping watches (1, 3, 5 or 15).
    pub stop_k: usize,
    /// A positive covers at least this fraction of the anchor's footprint.
    pub positive_overlap: f32,
    /// A negative covers at most this fraction of the anchor's footprint.
    pub negative_overlap: f32,
    /// Augmentation: probability of dropping each keypoint.
    pub dropout: f32,
    /// Augmentation: probability of rotating a view (keypoints leaving the frame are lost).
    pub rotate: f32,
    /// Augmentation: smallest side fraction of a random crop (1: none).
    pub crop_min: f32,
    /// Keep every bias at zero (no learned offset of the embedding; an offset learned on the
    /// training floors can crowd out the differences between images of another floor kind
    /// once the output is L2-normalised).
    pub freeze_bias: bool,
    /// Stop starting epochs after this many seconds (the best model so far is kept).
    pub time_limit: f64,
    /// Seed of initialisation, shuffling, pair choice and augmentation.
    pub seed: u64,
    /// Worker threads (0: one per core).
    pub threads: usize,
    /// No progress bar.
    pub quiet: bool,
}

impl TrainOptions {
    /// Training on the floors `data`, writing the model to `out`, everything else default.
    pub fn new(data: Vec<PathBuf>, out: PathBuf) -> Self {
        Self {
            data,
            out,
            val_data: Vec::new(),
            train_queries: 0..300,
            val_queries: 300..400,
            no_map_anchors: false,
            log: None,
            cache: None,
            sift: SiftMode::Fast,
            nodes: 256,
            widths: vec![64, 64, 32],
            edge: EdgeKind::Gaussian,
            sigma: 0.1,
            knn_k: 8,
            pooling: Pooling::Mean,
            output: Output::L2,
            activation: Activation::Relu,
            margin: 1.0,
            loss: LossKind::Contrastive,
            triplet_margin: 0.1,
            temperature: 0.1,
            mine: 0,
            best_positive: false,
            lr: 1e-3,
            weight_decay: 1e-4,
            batch: 32,
            epochs: 100,
            curriculum: vec![3, 3],
            no_curriculum: false,
            patience: 10,
            stop_k: 3,
            positive_overlap: 0.5,
            negative_overlap: 0.1,
            dropout: 0.0,
            rotate: 0.0,
            crop_min: 1.0,
            freeze_bias: false,
            time_limit: 840.0,
            seed: 1,
            threads: 0,
            quiet: false,
        }
    }

    /// Refuses options out of range, naming the option (as `floor train` spells it).
    ///
    /// # Errors
    /// [`TrainError::Invalid`] for the first bad option.
    pub fn check(&self) -> Result<(), TrainError> {
        let positive = [
            ("--sigma", self.sigma),
            ("--margin", self.margin),
            ("--triplet-margin", self.triplet_margin),
            ("--temperature", self.temperature),
            ("--lr", self.lr),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(TrainError::invalid(format!(
                    "{name} must be finite and positive, got {v}"
                )));
            }
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return Err(TrainError::invalid(format!(
                "--weight-decay must be finite and at least 0, got {}",
                self.weight_decay
            )));
        }
        let fractions = [
            ("--positive-overlap", self.positive_overlap),
            ("--negative-overlap", self.negative_overlap),
            ("--dropout", self.dropout),
            ("--rotate", self.rotate),
        ];
        for (name, v) in fractions {
            if !(0.0..=1.0).contains(&v) {
                return Err(TrainError::invalid(format!(
                    "{name} must be from 0 to 1, got {v}"
                )));
            }
        }
        if !(self.crop_min > 0.0 && self.crop_min <= 1.0) {
            return Err(TrainError::invalid(format!(
                "--crop-min must be greater than 0 and at most 1, got {}",
                self.crop_min
            )));
        }
        if !(self.time_limit.is_finite() && self.time_limit > 0.0) {
            return Err(TrainError::invalid(format!(
                "--time-limit must be finite and positive, got {}",
                self.time_limit
            )));
        }
        if !crate::eval::RECALL_KS.contains(&self.stop_k) {
            return Err(TrainError::invalid("--stop-k must be 1, 3, 5 or 15"));
        }
        if self.batch == 0 {
            return Err(TrainError::invalid("--batch must be at least 1"));
        }
        if self.data.is_empty() {
            return Err(TrainError::invalid("no training floor (--data)"));
        }
        Ok(())
    }
}

impl TrainOptions {
    /// The model configuration these options describe.
    ///
    /// # Errors
    /// [`TrainError::Format`] for bad widths or edge parameters.
    pub fn model_config(&self) -> Result<ModelConfig, TrainError> {
        let mut widths = vec![floor_graph::DESCRIPTOR_LEN];
        widths.extend(&self.widths);
        let mut c = ModelConfig::with_widths(&widths)?;
        c.edge_weight = match self.edge {
            EdgeKind::Distance => EdgeWeight::Distance,
            EdgeKind::Gaussian => EdgeWeight::Gaussian { sigma: self.sigma },
            EdgeKind::Knn => EdgeWeight::Knn {
                k: self.knn_k,
                sigma: self.sigma,
            },
        };
        c.pooling = self.pooling;
        c.output = self.output;
        c.activation = self.activation;
        c.trained_nodes = u32::try_from(self.nodes).map_err(|_| TrainError::invalid("--nodes"))?;
        c.validate()?;
        Ok(c)
    }

    /// The SIFT configuration of the features.
    pub fn sift_config(&self) -> SiftConfig {
        match self.sift {
            SiftMode::Fast => SiftConfig::fast(),
            SiftMode::Upsampled => SiftConfig::default(),
        }
    }

    /// The feature cache folder.
    pub fn cache_dir(&self) -> PathBuf {
        default_cache_dir(self.cache.as_deref())
    }

    pub(crate) fn augment(&self) -> Augment {
        Augment {
            dropout: self.dropout,
            rotate: self.rotate,
            crop_min: self.crop_min,
        }
    }

    /// The level of epoch `epoch` (from 0).
    pub fn level(&self, epoch: usize) -> Level {
        if self.no_curriculum {
            return Level::Mixed;
        }
        let easy = self.curriculum.first().copied().unwrap_or(0);
        let medium = self.curriculum.get(1).copied().unwrap_or(0);
        if epoch < easy {
            Level::Easy
        } else if epoch < easy + medium {
            Level::Medium
        } else {
            Level::Hard
        }
    }
}

/// `dir`, else `$XDG_CACHE_HOME/floor-train`, else `~/.cache/floor-train`, else a temp folder.
pub fn default_cache_dir(dir: Option<&Path>) -> PathBuf {
    if let Some(d) = dir {
        return d.to_path_buf();
    }
    if let Some(x) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(x).join("floor-train");
    }
    if let Some(h) = std::env::var_os("HOME") {
        return PathBuf::from(h).join(".cache").join("floor-train");
    }
    std::env::temp_dir().join("floor-train")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_options_are_refused_by_name() {
        let ok = TrainOptions::new(vec![PathBuf::from("floor")], PathBuf::from("m.fgcn"));
        ok.check().unwrap();
        let cases: [(&str, TrainOptions); 5] = [
            (
                "--margin",
                TrainOptions {
                    margin: -1.0,
                    ..ok.clone()
                },
            ),
            (
                "--lr",
                TrainOptions {
                    lr: f32::NAN,
                    ..ok.clone()
                },
            ),
            (
                "--dropout",
                TrainOptions {
                    dropout: 1.5,
                    ..ok.clone()
                },
            ),
            (
                "--crop-min",
                TrainOptions {
                    crop_min: 0.0,
                    ..ok.clone()
                },
            ),
            (
                "--data",
                TrainOptions {
                    data: Vec::new(),
                    ..ok.clone()
                },
            ),
        ];
        for (flag, options) in cases {
            let e = options.check().unwrap_err().to_string();
            assert!(e.contains(flag), "{flag}: {e}");
        }
    }

    #[test]
    fn choices_parse_from_their_words() {
        assert_eq!("knn".parse::<EdgeKind>().unwrap(), EdgeKind::Knn);
        assert_eq!("infonce".parse::<LossKind>().unwrap(), LossKind::Infonce);
        assert_eq!(SiftMode::Upsampled.to_string(), "upsampled");
        assert!("l1".parse::<LossKind>().is_err());
    }
}
