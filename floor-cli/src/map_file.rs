//! A map file as a command's input: read, refused with what to do, checked against the
//! query camera and the model.

use std::path::Path;

use floor_db::Map;
use floor_graph::Camera;

use crate::CliError;
use crate::weights::{DEFAULT_MODEL, PAPER_MODEL};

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

/// What to do when the map was not built with the model given: name the built-in model it was
/// built with, if it was, else ask for the right `--model`.
pub(crate) fn model_hint(map_bytes: &[u8]) -> String {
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
