//! `floor model show [M] [--json]`: a weights file's options, sizes and tensors.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use serde_json::json;

use crate::CliError;
use crate::weights::Model;

/// Arguments of `floor model`.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// What to do.
    #[command(subcommand)]
    pub action: ModelAction,
}

/// `floor model` subcommands.
#[derive(Debug, Subcommand)]
pub enum ModelAction {
    /// Print the options, sizes and (with --json) every tensor's name and shape.
    Show {
        /// Weights file (default: the built-in `models/default.fgcn`).
        model: Option<PathBuf>,
        /// JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `floor model`.
///
/// # Errors
/// The file cannot be read or is refused.
pub fn run(args: &ModelArgs) -> Result<(), CliError> {
    let ModelAction::Show { model, json } = &args.action;
    let model = Model::load(model.as_deref())?;
    let w = model.weights()?;
    let c = w.config();
    let widths = c.widths();
    let mut tensors = Vec::new();
    for l in 0..widths.len().saturating_sub(1) {
        let (i, o) = (widths[l], widths[l + 1]);
        tensors.push((format!("layer{l}.weight"), vec![i, o]));
        tensors.push((format!("layer{l}.bias"), vec![o]));
    }
    if let Some(a) = c.attention_range() {
        tensors.push(("attention".to_owned(), vec![a.len() as u32]));
    }
    let params: usize = tensors
        .iter()
        .map(|(_, s)| s.iter().map(|&d| d as usize).product::<usize>())
        .sum();
    if *json {
        let list: Vec<_> = tensors
            .iter()
            .map(|(n, s)| json!({ "name": n, "shape": s }))
            .collect();
        let out = json!({
            "file": model.name,
            "bytes": model.bytes.len(),
            "identity": format!("{:016x}", w.identity()),
            "widths": widths,
            "embedding_len": c.embedding_len(),
            "activation": format!("{:?}", c.activation),
            "pooling": format!("{:?}", c.pooling),
            "output": format!("{:?}", c.output),
            "edge_weight": format!("{:?}", c.edge_weight),
            "trained_nodes": c.trained_nodes,
            "input_scale": c.input_scale,
            "parameters": params,
            "tensors": list,
        });
        outln!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        outln!(
            "file           {} ({} bytes)",
            model.name,
            model.bytes.len()
        );
        outln!("identity       {:016x}", w.identity());
        outln!(
            "layer widths   {widths:?} (embedding {})",
            c.embedding_len()
        );
        outln!("activation     {:?}", c.activation);
        outln!("pooling        {:?}", c.pooling);
        outln!("output         {:?}", c.output);
        outln!("edge weight    {:?}", c.edge_weight);
        outln!("trained nodes  {}", c.trained_nodes);
        outln!("input scale    {}", c.input_scale);
        outln!("parameters     {params}");
    }
    Ok(())
}
