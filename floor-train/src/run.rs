//! The training run: the loop, early stopping, the weights file and the log.

use std::ops::Range;
use std::path::PathBuf;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::Serialize;

use crate::TrainError;
use crate::adam::AdamW;
use crate::data::{Anchor, Floor, FrameRef, Level, PairRules, anchors, sample_pair};
use crate::eval::{Embedder, Recall, floor_recall};
use crate::features::FeatureCache;
use crate::graph::{DenseGraph, augment, dense_graph};
use crate::loss::{contrastive, infonce, triplet};
use crate::model::Model;
use crate::options::{LossKind, TrainOptions};

/// One epoch in the log.
#[derive(Clone, Debug, Serialize)]
pub struct EpochLog {
    /// Epoch, from 1.
    pub epoch: usize,
    /// Curriculum level.
    pub level: Level,
    /// Mean loss per anchor (positive plus negative pair).
    pub loss: f64,
    /// Mean loss of the positive pairs.
    pub positive_loss: f64,
    /// Mean loss of the negative pairs.
    pub negative_loss: f64,
    /// Validation recall (all validation floors pooled).
    pub val: Recall,
    /// Seconds since the start of training (after feature loading).
    pub seconds: f64,
}

/// The outcome of [`run`].
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Where the weights went.
    pub out: PathBuf,
    /// Where the log went.
    pub log: PathBuf,
    /// Epochs run.
    pub epochs: usize,
    /// Epoch of the written model (from 1; 0 = the untrained model was best).
    pub best_epoch: usize,
    /// Its validation recall.
    pub best: Recall,
    /// Validation recall of the untrained model.
    pub untrained: Recall,
    /// Training anchors.
    pub anchors: usize,
    /// Images whose features had to be computed (not in the cache).
    pub computed_features: usize,
    /// Seconds for loading data and features.
    pub load_seconds: f64,
    /// Seconds of training (after loading).
    pub train_seconds: f64,
}

#[derive(Serialize)]
struct Log<'a> {
    args: &'a TrainOptions,
    model: String,
    summary: &'a Summary,
    loadavg_start: String,
    loadavg_end: String,
    epochs: &'a [EpochLog],
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

fn open_floors(
    paths: &[PathBuf],
    cache: &FeatureCache,
    bar: &ProgressBar,
) -> Result<(Vec<Floor>, usize), TrainError> {
    let mut floors = Vec::new();
    let mut fresh = 0;
    for p in paths {
        bar.set_message(format!("features of {}", p.display()));
        let (f, n) = Floor::open(p, cache)?;
        fresh += n;
        floors.push(f);
    }
    Ok((floors, fresh))
}

fn frame(floors: &[Floor], r: FrameRef) -> &crate::data::Frame {
    let f = &floors[r.floor];
    if r.query {
        &f.queries[r.index]
    } else {
        &f.map[r.index]
    }
}

/// Loss and gradient of one anchor (a positive and one or more negatives).
struct Item {
    positive: f32,
    negative: f32,
    grad: Vec<f32>,
}

/// An anchor's mined pair: the positive (if chosen by embedding) and the hardest negatives.
#[derive(Clone, Debug, Default)]
struct Mined {
    positive: Option<u32>,
    negatives: Vec<u32>,
}

fn anchor_step(
    model: &Model,
    floors: &[Floor],
    anchor: &Anchor,
    level: Level,
    mined: Option<&Mined>,
    args: &TrainOptions,
    seed: u64,
) -> Result<Item, TrainError> {
    let mut rng = Pcg64::seed_from_u64(seed);
    let (p, n) = sample_pair(anchor, level, &mut rng);
    let (p, negs) = match mined {
        Some(m) if !m.negatives.is_empty() => (m.positive.unwrap_or(p), m.negatives.clone()),
        _ => (p, vec![n]),
    };
    let floor = &floors[anchor.frame.floor];
    let size = floor.image_size();
    let aug = args.augment();
    let c = model.config;
    let build = |f: &crate::data::Frame, rng: &mut Pcg64| -> Result<DenseGraph, TrainError> {
        if aug.is_none() {
            dense_graph(&f.features, size, args.nodes, c.edge_weight, c.input_scale)
        } else {
            let a = augment(&f.features, size, &aug, rng);
            // A view that lost almost every keypoint is not a graph: use the image as it is.
            let a = if a.keypoints.len() < floor_graph::MIN_NODES {
                &f.features
            } else {
                &a
            };
            dense_graph(a, size, args.nodes, c.edge_weight, c.input_scale)
        }
    };
    let ga = build(frame(floors, anchor.frame), &mut rng)?;
    let gp = build(&floor.map[p as usize], &mut rng)?;
    let gn = negs
        .iter()
        .map(|&n| build(&floor.map[n as usize], &mut rng))
        .collect::<Result<Vec<_>, _>>()?;
    let (fa, fp) = (model.forward(&ga), model.forward(&gp));
    let fn_: Vec<_> = gn.iter().map(|g| model.forward(g)).collect();
    let d = fa.embedding.len();
    let (mut g_a, mut g_p) = (vec![0.0; d], vec![0.0; d]);
    let mut g_n = vec![vec![0.0; d]; negs.len()];
    let (positive, negative) = match args.loss {
        LossKind::Contrastive => {
            let positive = contrastive(
                &fa.embedding,
                &fp.embedding,
                true,
                args.margin,
                1.0,
                &mut g_a,
                &mut g_p,
            );
            let scale = 1.0 / negs.len() as f32;
            let mut negative = 0.0;
            for (f, g) in fn_.iter().zip(g_n.iter_mut()) {
                negative += scale
                    * contrastive(
                        &fa.embedding,
                        &f.embedding,
                        false,
                        args.margin,
                        scale,
                        &mut g_a,
                        g,
                    );
            }
            (positive, negative)
        }
        LossKind::Triplet | LossKind::Infonce => {
            let ns: Vec<&[f32]> = fn_.iter().map(|f| f.embedding.as_slice()).collect();
            let loss = if args.loss == LossKind::Triplet {
                triplet(
                    &fa.embedding,
                    &fp.embedding,
                    &ns,
                    args.triplet_margin,
                    &mut g_a,
                    &mut g_p,
                    &mut g_n,
                )
            } else {
                infonce(
                    &fa.embedding,
                    &fp.embedding,
                    &ns,
                    args.temperature,
                    &mut g_a,
                    &mut g_p,
                    &mut g_n,
                )
            };
            (0.0, loss)
        }
    };
    let mut grad = vec![0.0; model.tensors.len()];
    model.backward(&ga, &fa, &g_a, &mut grad);
    if g_p.iter().any(|&v| v != 0.0) {
        model.backward(&gp, &fp, &g_p, &mut grad);
    }
    for ((g, f), gv) in gn.iter().zip(&fn_).zip(&g_n) {
        if gv.iter().any(|&v| v != 0.0) {
            model.backward(g, f, gv, &mut grad);
        }
    }
    Ok(Item {
        positive,
        negative,
        grad,
    })
}

/// Embeds every map image and every anchor with `model` and returns each anchor's hardest
/// negatives (closest in embedding space) and, if `best_positive`, its closest positive.
fn mine(
    model: &Model,
    floors: &[Floor],
    anchor_list: &[Anchor],
    args: &TrainOptions,
) -> Result<Vec<Mined>, TrainError> {
    let maps = floors
        .iter()
        .map(|f| {
            let frames: Vec<&crate::data::Frame> = f.map.iter().collect();
            crate::eval::embed_frames(Embedder::Model(model), f, &frames, args.nodes)
        })
        .collect::<Result<Vec<_>, _>>()?;
    anchor_list
        .par_iter()
        .map(|a| {
            let floor = &floors[a.frame.floor];
            let e = if a.frame.query {
                let f = &floor.queries[a.frame.index];
                let c = model.config;
                let g = dense_graph(
                    &f.features,
                    floor.image_size(),
                    args.nodes,
                    c.edge_weight,
                    c.input_scale,
                )?;
                model.forward(&g).embedding
            } else {
                maps[a.frame.floor][a.frame.index].clone()
            };
            let map = &maps[a.frame.floor];
            let d = |j: u32| dist2(&e, &map[j as usize]);
            let mut negs: Vec<(f32, u32)> =
                a.candidates.negatives.iter().map(|&j| (d(j), j)).collect();
            negs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            let positive = args.best_positive.then(|| {
                a.candidates
                    .positives
                    .iter()
                    .map(|&j| (d(j), j))
                    .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)))
                    .map(|x| x.1)
            });
            Ok(Mined {
                positive: positive.flatten(),
                negatives: negs.iter().take(args.mine).map(|x| x.1).collect(),
            })
        })
        .collect()
}

fn dist2(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Validation recall of `embedder` over `floors` (queries `range`), pooled.
///
/// # Errors
/// Graph or encoder errors.
pub fn validate(
    embedder: Embedder<'_>,
    floors: &[Floor],
    range: &Range<usize>,
    nodes: usize,
) -> Result<Recall, TrainError> {
    let parts = floors
        .iter()
        .map(|f| floor_recall(embedder, f, range, nodes))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Recall::pooled(&parts))
}

fn better(a: &Recall, b: &Recall, k: usize) -> bool {
    let (x, y) = (a.at_k(k), b.at_k(k));
    x > y + 1e-12 || ((x - y).abs() <= 1e-12 && a.mrr > b.mrr + 1e-12)
}

/// Trains a model as `args` says, writes the best one (by validation recall@`stop_k`) and the
/// log, and returns the summary.
///
/// # Errors
/// Bad options, unreadable datasets, SIFT or graph errors, unwritable outputs.
pub fn run(args: &TrainOptions) -> Result<Summary, TrainError> {
    if args.threads > 0 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(args.threads)
            .build()
            .map_err(|e| TrainError::invalid(format!("thread pool: {e}")))?;
        return pool.install(|| run_inner(args));
    }
    run_inner(args)
}

fn run_inner(args: &TrainOptions) -> Result<Summary, TrainError> {
    args.check()?;
    let config = args.model_config()?;
    let loadavg_start = loadavg();
    let started = Instant::now();
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    let cache = FeatureCache::new(args.cache_dir(), args.sift_config());
    let (floors, mut fresh) = open_floors(&args.data, &cache, &bar)?;
    let val_paths = if args.val_data.is_empty() {
        &args.data
    } else {
        &args.val_data
    };
    let val_floors = if val_paths == &args.data {
        floors.clone()
    } else {
        let (v, n) = open_floors(val_paths, &cache, &bar)?;
        fresh += n;
        v
    };
    let rules = PairRules {
        positive_overlap: f64::from(args.positive_overlap),
        negative_overlap: f64::from(args.negative_overlap),
    };
    let mut anchor_list = anchors(&floors, &args.train_queries, &rules);
    if args.no_map_anchors {
        anchor_list.retain(|a| a.frame.query);
    }
    if anchor_list.is_empty() {
        return Err(TrainError::invalid(
            "no training anchors: no frame has both a positive and a negative; give floors with \
             more map images (a larger --area in floor synth) or query frames in --train-queries",
        ));
    }
    let load_seconds = started.elapsed().as_secs_f64();
    let train_start = Instant::now();

    let mut rng = Pcg64::seed_from_u64(args.seed);
    let mut model = Model::init(config, &mut rng)?;
    let untrained = validate(
        Embedder::Model(&model),
        &val_floors,
        &args.val_queries,
        args.nodes,
    )?;
    let mut best = (0usize, untrained.clone(), model.clone());
    let mut adam = AdamW::new(model.tensors.len(), args.lr, args.weight_decay);
    let mut epochs: Vec<EpochLog> = Vec::new();
    let mut since_best = 0usize;
    let last_level_start = if args.no_curriculum {
        0
    } else {
        args.curriculum.iter().take(2).sum()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} epoch {pos}/{len} {elapsed} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.set_length(args.epochs as u64);
    let mut order: Vec<usize> = (0..anchor_list.len()).collect();
    for epoch in 0..args.epochs {
        let epoch_start = Instant::now();
        let level = args.level(epoch);
        for i in (1..order.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            order.swap(i, j);
        }
        let (mut sum_p, mut sum_n) = (0.0f64, 0.0f64);
        let mining = args.mine > 0 && matches!(level, Level::Hard | Level::Mixed);
        let mined = if mining {
            Some(mine(&model, &floors, &anchor_list, args)?)
        } else {
            None
        };
        for chunk in order.chunks(args.batch) {
            let seeds: Vec<(usize, u64)> = chunk.iter().map(|&a| (a, rng.next_u64())).collect();
            let items: Vec<Result<Item, TrainError>> = seeds
                .par_iter()
                .map(|&(a, s)| {
                    let m = mined.as_ref().map(|m| &m[a]);
                    anchor_step(&model, &floors, &anchor_list[a], level, m, args, s)
                })
                .collect();
            let mut grad = vec![0.0f32; model.tensors.len()];
            let inv = 1.0 / chunk.len() as f32;
            for item in items {
                let item = item?;
                sum_p += f64::from(item.positive);
                sum_n += f64::from(item.negative);
                for (g, v) in grad.iter_mut().zip(&item.grad) {
                    *g += v * inv;
                }
            }
            if args.freeze_bias {
                for l in 0..model.config.layers() {
                    if let Some(r) = model.config.bias_range(l) {
                        grad[r].fill(0.0);
                    }
                }
            }
            adam.step(&mut model.tensors, &grad);
        }
        let count = order.len() as f64;
        let val = validate(
            Embedder::Model(&model),
            &val_floors,
            &args.val_queries,
            args.nodes,
        )?;
        let record = EpochLog {
            epoch: epoch + 1,
            level,
            loss: (sum_p + sum_n) / count,
            positive_loss: sum_p / count,
            negative_loss: sum_n / count,
            val: val.clone(),
            seconds: train_start.elapsed().as_secs_f64(),
        };
        bar.set_position(epoch as u64 + 1);
        bar.set_message(format!(
            "{level:?} loss {:.4} val r@1 {:.3} r@3 {:.3} r@5 {:.3} r@15 {:.3}",
            record.loss, val.at[0], val.at[1], val.at[2], val.at[3]
        ));
        if args.quiet {
            eprintln!(
                "epoch {} {:?} loss {:.4} (+{:.4} -{:.4}) val r@1 {:.3} r@3 {:.3} r@5 {:.3} r@15 {:.3} mrr {:.3} {:.0} s",
                record.epoch,
                level,
                record.loss,
                record.positive_loss,
                record.negative_loss,
                val.at[0],
                val.at[1],
                val.at[2],
                val.at[3],
                val.mrr,
                record.seconds
            );
        }
        epochs.push(record);
        if better(&val, &best.1, args.stop_k) {
            best = (epoch + 1, val, model.clone());
            since_best = 0;
        } else if epoch >= last_level_start {
            since_best += 1;
        }
        if epoch >= last_level_start && since_best >= args.patience {
            break;
        }
        let spent = train_start.elapsed().as_secs_f64();
        if spent + epoch_start.elapsed().as_secs_f64() > args.time_limit {
            break;
        }
    }
    bar.finish_and_clear();

    let bytes = best.2.to_fgcn()?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| TrainError::file(dir, e))?;
    }
    floor_io::write_bytes_atomic(&args.out, &bytes)?;
    let log_path = args
        .log
        .clone()
        .unwrap_or_else(|| args.out.with_extension("json"));
    let summary = Summary {
        out: args.out.clone(),
        log: log_path.clone(),
        epochs: epochs.len(),
        best_epoch: best.0,
        best: best.1,
        untrained,
        anchors: anchor_list.len(),
        computed_features: fresh,
        load_seconds,
        train_seconds: train_start.elapsed().as_secs_f64(),
    };
    let log = Log {
        args,
        model: format!("{:?}", best.2.config),
        summary: &summary,
        loadavg_start,
        loadavg_end: loadavg(),
        epochs: &epochs,
    };
    let text =
        serde_json::to_string_pretty(&log).map_err(|e| TrainError::invalid(format!("log: {e}")))?;
    floor_io::write_bytes_atomic(&log_path, text.as_bytes())?;
    Ok(summary)
}
