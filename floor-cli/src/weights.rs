//! The encoder's weights: the built-in models, a weights file read from disk, and the node
//! counts the commands accept.

use std::path::Path;

use floor_gcn::Weights;

use crate::CliError;

/// The default model, `models/default.fgcn`, built into the binary.
pub const DEFAULT_MODEL: &[u8] = include_bytes!("../../models/default.fgcn");

/// The paper's model, `models/paper.fgcn` (three GCN layers on pixel-distance edges,
/// attention pooling, softmax output, contrastive loss with the curriculum on map-image
/// pairs), built into the binary for `--paper`.
pub const PAPER_MODEL: &[u8] = include_bytes!("../../models/paper.fgcn");

/// Node counts the commands accept (those floor-loc localizes with).
pub use floor_loc::NODE_COUNTS;

/// The capacity of the commands' graph and encoder storage: every node count is built in a
/// `Graph<MAX_NODES>` with that count as its capacity, through one compiled path.
pub use floor_localize::MAX_NODES;

/// `nodes` if it is one of [`NODE_COUNTS`].
///
/// # Errors
/// Any other count, naming the supported ones.
pub fn check_nodes(nodes: usize) -> Result<usize, CliError> {
    if NODE_COUNTS.contains(&nodes) {
        Ok(nodes)
    } else {
        Err(format!(
            "--nodes {nodes}: not supported; use one of {}",
            node_counts()
        )
        .into())
    }
}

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
