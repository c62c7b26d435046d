//! `floor embed IMAGE`: the graph's nodes, their descriptors and the embedding, as JSON.

use std::path::PathBuf;

use clap::Args;
use floor_gcn::Scratch;
use serde_json::json;

use crate::CliError;
use crate::frontend::{FeatureArgs, features, graph};
use crate::weights::{MAX_NODES, Model, check_nodes};

/// Arguments of `floor embed`.
#[derive(Debug, Args)]
pub struct EmbedArgs {
    /// The image.
    pub image: PathBuf,
    /// Weights file (default: the built-in `models/default.fgcn`).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Graph nodes.
    #[arg(long, default_value_t = 256)]
    pub nodes: usize,
    /// Feature options.
    #[command(flatten)]
    pub features: FeatureArgs,
}

/// Runs `floor embed`.
///
/// # Errors
/// The image or model cannot be read, the image has too few keypoints, or `--nodes` is not
/// supported.
pub fn run(args: &EmbedArgs) -> Result<(), CliError> {
    let nodes = check_nodes(args.nodes)?;
    let model = Model::load(args.model.as_deref())?;
    let weights = model.weights()?;
    let image = floor_io::image::load_grey(&args.image)?;
    let mut sift = args.features.sift(nodes)?;
    let name = args.image.display().to_string();
    let feats = features(&mut sift, &image, None).map_err(|e| format!("{name}: {e}"))?;
    let g = graph(nodes, image.dimensions(), &feats).map_err(|e| format!("{name}: {e}"))?;
    let mut scratch = Box::new(Scratch::<MAX_NODES>::new());
    let e = floor_gcn::embed(&weights, g.view(), &mut scratch)?;
    let nodes: Vec<_> = g
        .keypoints()
        .iter()
        .zip(g.descriptors())
        .zip(g.source_indices())
        .map(|((k, d), &src)| {
            json!({
                "source_index": src, "x": k.x, "y": k.y, "size": k.size, "angle": k.angle,
                "response": k.response, "descriptor": d.0.to_vec(),
            })
        })
        .collect();
    let out = json!({
        "image": name,
        "model": model.name,
        "model_identity": format!("{:016x}", weights.identity()),
        "nodes": nodes,
        "embedding": e.as_slice(),
    });
    outln!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
