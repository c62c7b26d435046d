//! `floor calibrate`: the lens from chessboard frames and the mount from one frame of the
//! board on the floor (feature `opencv`), written as `dataset.toml`'s `[camera]` block; and
//! the scale checked against a straight drive of known length (any build).

use std::path::{Path, PathBuf};

use clap::Args;
use floor_io::Dataset;
use floor_survey::{Priors, SurveyConfig};

use crate::CliError;
use crate::outputs::{self, Input, Output};

/// Arguments of `floor calibrate`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("calibration").required(true).args(["images", "check_scale"])))]
pub struct CalibrateArgs {
    /// Chessboard frames: a folder (every PNG, JPEG or TIFF in it, in name order) or a glob
    /// pattern (`frames/cal_*.png`; quote it so that the shell leaves it to floor).
    #[arg(long, conflicts_with = "check_scale")]
    pub images: Option<String>,
    /// Inner corners per row and per column, `COLSxROWS` (a board of 10 x 7 squares is 9x6).
    #[arg(long, default_value = "9x6", value_parser = parse_board)]
    pub board: (u32, u32),
    /// Side of a square, millimetres.
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub square_mm: Option<f64>,
    /// Hold k3 at 0 (the 4-term model), for frames that do not reach the image corners.
    #[arg(long)]
    pub fix_k3: bool,
    /// One frame with the board lying flat on the floor, the camera on its mount: gives the
    /// height above the floor and the roll and pitch.
    #[arg(long)]
    pub floor_frame: Option<PathBuf>,
    /// Thickness of the board in the floor frame, millimetres (its top is this far above the
    /// floor).
    #[arg(long, default_value_t = 0.0, value_parser = floor_io::flags::non_negative::<f64>)]
    pub board_thickness_mm: f64,
    /// Update this dataset.toml's camera block in place (size, scale, `[camera.lens]`, the
    /// mount's height, roll and pitch; its x, y, yaw and other keys are kept).
    #[arg(long)]
    pub write: Option<PathBuf>,
    /// Check the scale instead: a dataset folder of a straight drive whose first and last
    /// frames are at two marks `--length` metres apart. Its frames are posed from the images
    /// alone (no ground truth, no odometry).
    #[arg(long, requires = "length")]
    pub check_scale: Option<PathBuf>,
    /// The distance between the marks, metres (with `--check-scale`).
    #[arg(long, value_parser = floor_io::flags::positive::<f64>)]
    pub length: Option<f64>,
    /// Keypoints per frame for the scale check's registration (at most 1024).
    #[arg(long, default_value_t = 1000)]
    pub survey_keypoints: usize,
}

fn parse_board(s: &str) -> Result<(u32, u32), String> {
    let (c, r) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s:?}: expected COLSxROWS inner corners, e.g. 9x6"))?;
    let n = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|n| (3..=200).contains(n))
            .ok_or_else(|| format!("{v:?}: inner corners must be a whole number from 3 to 200"))
    };
    Ok((n(c)?, n(r)?))
}

/// Runs `floor calibrate`.
///
/// # Errors
/// Bad arguments, unreadable frames or datasets, a board not found, a calibration or a
/// survey that fails, an unwritable dataset.toml.
pub fn run(args: &CalibrateArgs) -> Result<(), CliError> {
    if let Some(path) = &args.write {
        if !path.is_file() {
            return Err(format!(
                "--write {}: no such file; --write updates an existing dataset.toml in place",
                path.display()
            )
            .into());
        }
        let mut inputs = Vec::new();
        if let Some(f) = &args.floor_frame {
            inputs.push(Input::File("--floor-frame", f));
        }
        if let Some(d) = &args.check_scale {
            inputs.push(Input::Folder("--check-scale", d));
        }
        let images = args.images.as_deref().map(Path::new);
        if let Some(i) = images.filter(|i| i.is_dir()) {
            inputs.push(Input::Folder("--images", i));
        }
        outputs::check(&inputs, &[Output::File("--write", path)])?;
    }
    match (&args.check_scale, &args.images) {
        (Some(dataset), _) => {
            let length = args.length.ok_or("--check-scale needs --length METRES")?;
            check_scale(dataset, length, args.survey_keypoints).map(|_| ())
        }
        (None, Some(images)) => chessboard(args, images),
        (None, None) => {
            Err("give --images DIR_OR_PATTERN (chessboard frames) or --check-scale DATASET --length METRES".into())
        }
    }
}

#[cfg(not(feature = "opencv"))]
fn chessboard(_: &CalibrateArgs, _: &str) -> Result<(), CliError> {
    Err("chessboard calibration needs OpenCV: build floor with `--features opencv` \
         (cargo build --release -p floor-cli --features opencv); this build supports only --check-scale"
        .into())
}

#[cfg(feature = "opencv")]
fn chessboard(args: &CalibrateArgs, images: &str) -> Result<(), CliError> {
    use floor_io::calib::{self, Board, CalibrateOptions};

    let square_mm = args
        .square_mm
        .ok_or("--images needs --square-mm (the side of a square)")?;
    if !(args.board_thickness_mm.is_finite() && args.board_thickness_mm >= 0.0) {
        return Err("--board-thickness-mm must be a finite number >= 0".into());
    }
    let board = Board::new([args.board.0, args.board.1], square_mm * 1e-3)?;
    let paths = floor_io::list_images(images)?;
    if let Some(path) = &args.write {
        // Refuse a dataset.toml that cannot be read before the work.
        floor_io::dataset::read_meta(path)?;
    }
    let detected = calib::detect_views(&paths, &board)?;
    for (path, reason) in &detected.refused {
        eprintln!("{}: {reason}; frame not used", path.display());
    }
    let size = detected.size.ok_or_else(|| {
        format!(
            "--images {images}: none of the {} files is a readable image",
            paths.len()
        )
    })?;
    if detected.views.len() < calib::MIN_VIEWS {
        return Err(format!(
            "--images {images}: the board is found in {} of {} frames, calibration needs at \
             least {}; check --board (inner corners, COLSxROWS) and that the whole board is in \
             view and sharp",
            detected.views.len(),
            paths.len(),
            calib::MIN_VIEWS
        )
        .into());
    }
    let options = CalibrateOptions {
        fix_k3: args.fix_k3,
    };
    let cal = calib::calibrate(&detected.views, size, &board, &options)?;
    let l = &cal.lens;
    let s = &cal.sigma;
    eprintln!(
        "calibrated from {} of {} frames ({}x{} px): RMS reprojection error {:.3} px",
        detected.views.len(),
        paths.len(),
        size.0,
        size.1,
        cal.rms_px
    );
    eprintln!(
        "  fx {:.2} +- {:.2}, fy {:.2} +- {:.2}, cx {:.2} +- {:.2}, cy {:.2} +- {:.2} px; k1 {:.4} +- {:.4}, k2 {:.4} +- {:.4}, p1 {:.5} +- {:.5}, p2 {:.5} +- {:.5}, k3 {:.4} +- {:.4} (OpenCV's standard deviations)",
        l.fx,
        s.fx,
        l.fy,
        s.fy,
        l.cx,
        s.cx,
        l.cy,
        s.cy,
        l.k1,
        s.k1,
        l.k2,
        s.k2,
        l.p1,
        s.p1,
        l.p2,
        s.p2,
        l.k3,
        s.k3
    );
    let mut worst = cal.per_view_px.clone();
    worst.sort_by(|a, b| b.1.total_cmp(&a.1));
    eprintln!("  worst frames:");
    for (path, e) in worst.iter().take(3) {
        eprintln!("    {:.3} px  {}", e, path.display());
    }
    let floor = match &args.floor_frame {
        Some(path) => {
            let image = floor_io::image::load_grey(path)?;
            if image.dimensions() != size {
                return Err(format!(
                    "{}: {}x{} px, the calibration frames are {}x{}",
                    path.display(),
                    image.width(),
                    image.height(),
                    size.0,
                    size.1
                )
                .into());
            }
            let f = calib::floor_mount(
                path,
                &image,
                &cal.lens,
                &board,
                args.board_thickness_mm * 1e-3,
            )?;
            eprintln!(
                "floor frame {}: height {:.2} mm, roll {:.3} deg, pitch {:.3} deg, RMS {:.3} px",
                path.display(),
                f.mount.height * 1e3,
                f.mount.roll.to_degrees(),
                f.mount.pitch.to_degrees(),
                f.rms_px
            );
            Some(f.mount)
        }
        None => None,
    };
    let text = match &args.write {
        Some(path) => {
            let meta = write_camera(path, size, cal.lens, floor)?;
            eprintln!("{}: camera block updated", path.display());
            floor_io::dataset::meta_to_string(&meta)
        }
        None => {
            let Some(mount) = floor else {
                eprintln!(
                    "no --floor-frame: the scale (meters_per_pixel = height / fx) needs the height; \
                     the [camera.lens] block alone:"
                );
                out!("{}", lens_block(&cal.lens));
                return Ok(());
            };
            let camera = floor_graph::Camera::real(size.0, size.1, cal.lens, mount)
                .map_err(|e| format!("the calibrated camera: {e}"))?;
            let meta = floor_io::DatasetMeta::new(camera);
            floor_io::dataset::meta_to_string(&meta)
        }
    };
    out!("{}", camera_part(&text));
    Ok(())
}

/// The text from `[camera]` on.
#[cfg(feature = "opencv")]
fn camera_part(text: &str) -> &str {
    text.find("[camera]").map_or(text, |i| &text[i..])
}

#[cfg(feature = "opencv")]
fn lens_block(lens: &floor_graph::Lens) -> String {
    format!(
        "[camera.lens]\nfx = {}\nfy = {}\ncx = {}\ncy = {}\nk1 = {}\nk2 = {}\np1 = {}\np2 = {}\nk3 = {}\n",
        lens.fx, lens.fy, lens.cx, lens.cy, lens.k1, lens.k2, lens.p1, lens.p2, lens.k3
    )
}

/// Rewrites `path`'s camera block with the calibration and returns what it says. Without a
/// floor frame the mount's height, roll and pitch are kept (a camera without a lens gets the
/// height that keeps its scale, `fx x meters_per_pixel`, and no tilt).
#[cfg(feature = "opencv")]
fn write_camera(
    path: &Path,
    size: (u32, u32),
    lens: floor_graph::Lens,
    floor: Option<floor_graph::Mount>,
) -> Result<floor_io::DatasetMeta, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let old = floor_io::dataset::parse_meta(path, &text)?;
    let mount = floor.unwrap_or(match old.camera.optics {
        Some((_, m)) => m,
        None => floor_graph::Mount {
            height: lens.fx * old.camera.metres_per_pixel,
            roll: 0.0,
            pitch: 0.0,
        },
    });
    let camera = floor_graph::Camera::real(size.0, size.1, lens, mount)
        .map_err(|e| format!("{}: the calibrated camera: {e}", path.display()))?;
    let meta = floor_io::DatasetMeta {
        camera,
        mount: old.mount,
    };
    // Merge the new camera table into the old document, so keys this crate does not know
    // survive (comments do not: the toml crate drops them).
    let mut doc: toml::Table = text
        .parse()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let new: toml::Table = floor_io::dataset::meta_to_string(&meta)
        .parse()
        .map_err(|e| format!("the new camera block does not parse: {e}"))?;
    let new_camera = new
        .get("camera")
        .and_then(toml::Value::as_table)
        .ok_or("the new camera block has no [camera]")?;
    let camera_table = doc
        .entry("camera")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .ok_or_else(|| format!("{}: `camera` is not a table", path.display()))?;
    for (key, value) in new_camera {
        match (camera_table.get_mut(key), value) {
            (Some(toml::Value::Table(old)), toml::Value::Table(new)) if key == "mount" => {
                for (k, v) in new {
                    old.insert(k.clone(), v.clone());
                }
            }
            _ => {
                camera_table.insert(key.clone(), value.clone());
            }
        }
    }
    let out = toml::to_string(&doc).map_err(|e| format!("{}: {e}", path.display()))?;
    // What is written must read back as this camera.
    let back = floor_io::dataset::parse_meta(path, &out)?;
    if back.camera != meta.camera || back.mount != meta.mount {
        return Err(format!(
            "{}: the updated camera block does not read back",
            path.display()
        )
        .into());
    }
    floor_io::write_bytes_atomic(path, out.as_bytes())?;
    Ok(meta)
}

/// What the scale check measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleCheck {
    /// The drive's length from the images at the dataset's scale, metres.
    pub measured: f64,
    /// `measured / length`.
    pub ratio: f64,
    /// The dataset's `meters_per_pixel`.
    pub metres_per_pixel: f64,
    /// `meters_per_pixel / ratio`: the scale that makes the drive `length` long.
    pub corrected: f64,
}

/// Poses the frames of the straight drive in `dataset` from its images alone (floor-survey,
/// without anchors or odometry), and compares the distance from the first frame to the last
/// at the dataset's scale with `length` metres; prints the result.
///
/// # Errors
/// A bad length, an unreadable dataset, a survey that fails or leaves out the first or the
/// last frame.
pub fn check_scale(dataset: &Path, length: f64, keypoints: usize) -> Result<ScaleCheck, CliError> {
    if !(length.is_finite() && length > 0.0) {
        return Err("--length must be a positive number of metres".into());
    }
    let ds = Dataset::open(dataset)?;
    if ds.len() < 2 {
        return Err(format!("{}: a drive needs at least 2 frames", dataset.display()).into());
    }
    let config = SurveyConfig {
        max_keypoints: keypoints,
        ..SurveyConfig::default()
    };
    // No anchors and no odometry: the scale must come from the camera alone.
    let survey = floor_survey::survey_dataset_with(&ds, Priors::default(), &config, &|| {})?;
    let last = ds.len() - 1;
    let pose = |i: usize| {
        survey.poses[i].ok_or_else(|| {
            format!(
                "{}: the survey could not pose frame {i} ({}), so the drive's ends are unknown",
                dataset.display(),
                ds.frames()[i].image
            )
        })
    };
    let (a, b) = (pose(0)?, pose(last)?);
    let measured = (b.x - a.x).hypot(b.y - a.y);
    if !(measured.is_finite() && measured > 0.0) {
        return Err(format!(
            "{}: the first and last frames are at the same place",
            dataset.display()
        )
        .into());
    }
    let mpp = ds.meta().camera.metres_per_pixel;
    let check = ScaleCheck {
        measured,
        ratio: measured / length,
        metres_per_pixel: mpp,
        corrected: mpp * length / measured,
    };
    let posed = survey.poses.iter().filter(|p| p.is_some()).count();
    outln!(
        "drive {}: {posed} of {} frames posed; first to last {:.5} m at meters_per_pixel = {}, given {:.5} m",
        dataset.display(),
        ds.len(),
        measured,
        mpp,
        length
    );
    outln!(
        "ratio measured / given = {:.5} ({:+.3} %); corrected meters_per_pixel = {:.6e}",
        check.ratio,
        (check.ratio - 1.0) * 100.0,
        check.corrected
    );
    if let Some((lens, mount)) = ds.meta().camera.optics {
        outln!(
            "with the lens (fx {:.2} px): corrected mount height = {:.5} m (was {:.5} m)",
            lens.fx,
            mount.height * length / measured,
            mount.height
        );
    }
    Ok(check)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boards_parse() {
        assert_eq!(parse_board("9x6"), Ok((9, 6)));
        assert!(parse_board("9").is_err());
        assert!(parse_board("2x6").is_err());
    }
}
