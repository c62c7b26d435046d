//! `floor locate`: localize every frame of a dataset against a map; writes `estimate.tum`
//! and `frames.csv` (docs/formats.md, "Run files").

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;
use floor_io::{Dataset, Pose2};
use floor_loc::Failure;

use crate::frontend::{FeatureArgs, grey_frame};
use crate::localizing::{FrameResult, LocateArgs, frame_localizer, localize_frames};
use crate::map_file::read_map;
use crate::outputs::{self, Input, Output};
use crate::stats::median;
use crate::weights::Model;
use crate::{CliError, Outcome};

/// Arguments of `floor locate`.
#[derive(Debug, Args)]
pub struct LocateCmd {
    /// The map file.
    #[arg(long)]
    pub map: PathBuf,
    /// The frames: a dataset folder (ground truth optional).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Output folder for `estimate.tum` and `frames.csv`.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the fixes as a rosbag2 (MCAP) folder: `/floor/pose`, CDR-encoded
    /// `geometry_msgs/PoseWithCovarianceStamped` in `map`, stamped with the frame timestamps.
    #[arg(long)]
    pub mcap: Option<PathBuf>,
    /// Localizer options.
    #[command(flatten)]
    pub locate: LocateArgs,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Localizes `dataset` against the map file at `map_path` (`--map`) with the options in
/// `args`; each result goes to `on_frame` as soon as it is known. Stops early after Ctrl-C
/// (see [`crate::interrupt`]); the results so far are returned.
///
/// # Errors
/// The map or model is refused, or they do not belong together, or the camera differs (the
/// message names the map); what `on_frame` returns. An unreadable frame is a failed result,
/// not an error.
pub fn localize(
    map_path: &Path,
    dataset: &Dataset,
    args: &LocateArgs,
    progress: bool,
    on_frame: &mut dyn FnMut(&FrameResult) -> Result<(), CliError>,
) -> Result<(Vec<u8>, Vec<FrameResult>), CliError> {
    localize_as("--map", map_path, dataset, args, progress, on_frame)
}

/// [`localize`] with the map given by `map_flag` (`--fast-map`), which messages name.
///
/// # Errors
/// As [`localize`].
pub fn localize_as(
    map_flag: &str,
    map_path: &Path,
    dataset: &Dataset,
    args: &LocateArgs,
    progress: bool,
    on_frame: &mut dyn FnMut(&FrameResult) -> Result<(), CliError>,
) -> Result<(Vec<u8>, Vec<FrameResult>), CliError> {
    let map = read_map(map_flag, map_path)?;
    let model = args.load_model()?;
    let name = format!("{map_flag} {}", map_path.display());
    let mut localizer = frame_localizer(&map, &name, &model, dataset, args.options())?;
    let results = localize_frames(&mut localizer, dataset, progress, on_frame)?;
    Ok((map, results))
}

/// Frames tried in the other SIFT mode when no frame localized at all.
const MODE_PROBE_FRAMES: usize = 3;

/// Refuses a run in which no frame localized because the map was built in the other SIFT
/// mode (`floor map --fast` for `locate --fast`): the map file does not record the mode, so
/// when every readable frame failed for want of a verified candidate, a few frames are
/// tried in the other mode; if any of them localizes, the modes are told apart and the run
/// is refused with what to do.
///
/// # Errors
/// The modes differ, as above.
pub fn check_sift_mode(
    map: &[u8],
    model: &Model,
    dataset: &Dataset,
    args: &LocateArgs,
    results: &[FrameResult],
) -> Result<(), CliError> {
    let no_candidate = |r: &FrameResult| matches!(r.failure, Some(Failure::NoVerifiedCandidate));
    let readable: Vec<usize> = results
        .iter()
        .enumerate()
        .filter(|(_, r)| !matches!(r.failure, Some(Failure::BadInput(_))))
        .map(|(i, _)| i)
        .collect();
    if readable.is_empty()
        || results.iter().any(FrameResult::ok)
        || !readable.iter().all(|&i| no_candidate(&results[i]))
        || crate::interrupt::interrupted()
    {
        return Ok(());
    }
    let other = LocateArgs {
        features: FeatureArgs {
            fast: !args.features.fast,
        },
        ..args.clone()
    };
    let mut localizer = frame_localizer(map, "the map", model, dataset, other.options())?;
    let mut placed = 0;
    let tried = readable.len().min(MODE_PROBE_FRAMES);
    for &i in readable.iter().take(tried) {
        let Ok(image) = dataset.load_image(i) else {
            continue;
        };
        placed += usize::from(localizer.locate(&grey_frame(&image)?).ok_fix().is_some());
    }
    if placed == 0 {
        return Ok(());
    }
    let (used, map_mode, rebuild) = if args.features.fast {
        ("with --fast", "without --fast", "`floor map --fast`")
    } else {
        (
            "without --fast",
            "with --fast",
            "`floor map` without --fast",
        )
    };
    Err(format!(
        "no frame localized {used}, but {placed} of {tried} tried localize {map_mode}: the map \
         was most likely built {map_mode}; localize {map_mode}, or rebuild the map with \
         {rebuild} (map and query frames must use the same SIFT mode)"
    )
    .into())
}

/// The columns of `frames.csv` (docs/formats.md, "Run files"): up to the variances of the
/// `base_link` pose (`reason` is the failure in words, empty for `ok`), then the transform the pose stage fitted
/// and how the answer was found (`global`, `tracked`, `relocalized`, `lost`).
pub const FRAMES_HEADER: [&str; 15] = [
    "timestamp",
    "image",
    "status",
    "x",
    "y",
    "yaw",
    "inliers",
    "neighbours",
    "latency_ms",
    "reason",
    "var_x",
    "var_y",
    "var_yaw",
    "estimator",
    "mode",
];

/// The fields of one row of `frames.csv`, in [`FRAMES_HEADER`] order (written with the
/// `csv` crate, which quotes a field holding a comma, a quote or a line break).
pub fn frame_row(r: &FrameResult) -> [String; 15] {
    let latency = format!("{:.3}", 1e3 * r.total_s());
    let mode = r.mode.as_str().to_owned();
    let (inliers, ids) = r.fix.as_ref().map_or((0, String::new()), |f| {
        let ids: Vec<String> = f.neighbours.iter().map(u32::to_string).collect();
        (f.inliers, ids.join(" "))
    });
    let (t, image, inliers) = (
        r.timestamp.to_string(),
        r.image.clone(),
        inliers.to_string(),
    );
    match (&r.fix, r.ok()) {
        (Some(f), true) => {
            let c = &f.covariance;
            [
                t,
                image,
                "ok".into(),
                f.pose.x.to_string(),
                f.pose.y.to_string(),
                f.pose.yaw.to_string(),
                inliers,
                ids,
                latency,
                String::new(),
                format!("{:e}", c[0][0]),
                format!("{:e}", c[1][1]),
                format!("{:e}", c[2][2]),
                f.model.name().to_owned(),
                mode,
            ]
        }
        _ => {
            let reason = r
                .failure
                .as_ref()
                .map_or_else(|| "failed".to_owned(), ToString::to_string);
            let e = String::new;
            [
                t,
                image,
                "failed".into(),
                e(),
                e(),
                e(),
                inliers,
                ids,
                latency,
                reason,
                e(),
                e(),
                e(),
                e(),
                mode,
            ]
        }
    }
}

/// A run's `frames.csv` and `estimate.tum`, written frame by frame into a hidden folder
/// beside the run folder and flushed after every frame; [`commit`](Self::commit) puts the
/// folder in place of the run folder whole (an earlier run there stays as it was until
/// then), [`commit_partial`](Self::commit_partial) beside it as `RUN.partial` (an
/// interrupted run). Dropped without either, the hidden folder is removed.
#[derive(Debug)]
pub struct RunFiles {
    staged: floor_io::StagedDir,
    frames: csv::Writer<std::fs::File>,
    tum: std::io::BufWriter<std::fs::File>,
}

/// The names a run folder holds (an existing folder with anything else is refused).
pub const RUN_FILES: &[&str] = &["frames.csv", "estimate.tum"];

impl RunFiles {
    /// Starts a run whose files go to `dir` when committed.
    ///
    /// # Errors
    /// The hidden folder or its files cannot be created.
    pub fn create(dir: &Path) -> Result<Self, CliError> {
        let staged = floor_io::StagedDir::create(dir)?;
        let open = |name: &str| -> Result<std::fs::File, CliError> {
            let path = staged.path().join(name);
            Ok(std::fs::File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?)
        };
        let mut frames = csv::Writer::from_writer(open("frames.csv")?);
        frames.write_record(FRAMES_HEADER)?;
        frames.flush()?;
        let tum = std::io::BufWriter::new(open("estimate.tum")?);
        Ok(Self {
            staged,
            frames,
            tum,
        })
    }

    /// Where the files are being written until the commit.
    pub fn staging(&self) -> &Path {
        self.staged.path()
    }

    /// Appends a frame's row (and its pose line, if placed) and flushes both files.
    ///
    /// # Errors
    /// A file cannot be written.
    pub fn push(&mut self, r: &FrameResult) -> Result<(), CliError> {
        let dir = self.staged.path().to_owned();
        let io = |e: std::io::Error| format!("{}: {e}", dir.display());
        self.frames
            .write_record(frame_row(r))
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        self.frames.flush().map_err(io)?;
        if let Some(f) = r.fix.as_ref().filter(|_| r.ok()) {
            let p: Pose2 = f.pose;
            let (s, c) = (0.5 * p.yaw).sin_cos();
            writeln!(self.tum, "{} {} {} 0 0 0 {s} {c}", r.timestamp, p.x, p.y).map_err(io)?;
            self.tum.flush().map_err(io)?;
        }
        Ok(())
    }

    fn sync(&mut self) -> Result<(), CliError> {
        let dir = self.staged.path().to_owned();
        let io = |e: std::io::Error| format!("{}: {e}", dir.display());
        self.frames.flush().map_err(io)?;
        self.frames.get_ref().sync_all().map_err(io)?;
        self.tum.flush().map_err(io)?;
        self.tum.get_ref().sync_all().map_err(io)?;
        Ok(())
    }

    /// Puts the run in place: the run folder now holds exactly this run's two files.
    ///
    /// # Errors
    /// A file cannot be synced or the folder cannot be moved; the run folder is then as it
    /// was.
    pub fn commit(mut self) -> Result<PathBuf, CliError> {
        self.sync()?;
        let target = self.staged.target().to_owned();
        self.staged.commit()?;
        Ok(target)
    }

    /// Puts the frames done so far in `RUN.partial` beside the run folder (replacing an
    /// earlier one); the run folder stays as it was.
    ///
    /// # Errors
    /// As [`commit`](Self::commit).
    pub fn commit_partial(mut self) -> Result<PathBuf, CliError> {
        self.sync()?;
        let target = partial_path(self.staged.target());
        let partial = floor_io::StagedDir::create(&target)?;
        for name in RUN_FILES {
            let (from, to) = (self.staged.path().join(name), partial.path().join(name));
            std::fs::rename(&from, &to).map_err(|e| format!("{}: {e}", to.display()))?;
        }
        partial.commit()?;
        Ok(target)
    }
}

/// `RUN.partial`: where an interrupted run's frames go.
pub fn partial_path(run: &Path) -> PathBuf {
    let mut name = run.file_name().unwrap_or_default().to_owned();
    name.push(".partial");
    run.with_file_name(name)
}

/// Writes `RUN/estimate.tum` (successful fixes, `base_link`) and `RUN/frames.csv` (every
/// frame), both replaced together.
///
/// # Errors
/// The folder or a file cannot be written.
pub fn write_run(dir: &Path, results: &[FrameResult]) -> Result<(), CliError> {
    let mut files = RunFiles::create(dir)?;
    for r in results {
        files.push(r)?;
    }
    files.commit()?;
    Ok(())
}

/// Writes the placed frames' fixes as a rosbag2 (MCAP) folder at `path`, in one go: the
/// folder appears complete or not at all (floor-ros2's `BagWriter`).
///
/// # Errors
/// The bag cannot be written, or `path` exists.
pub fn write_bag(path: &Path, results: &[FrameResult]) -> Result<(), CliError> {
    let err = |e: floor_ros2::BagError| format!("--mcap {}: {e}", path.display());
    let mut bag = floor_ros2::BagWriter::create(path).map_err(err)?;
    for r in results {
        if let Some(f) = r.fix.as_ref().filter(|f| f.status.is_ok()) {
            let stamp_ns = (r.timestamp * 1e9).round() as i64;
            bag.write_pose(stamp_ns, &f.pose, &f.covariance)
                .map_err(err)?;
        }
    }
    bag.finish().map_err(err)?;
    Ok(())
}

/// Runs `floor locate`: every output checked first, the run files written as the frames are
/// localized and put in place at the end (after Ctrl-C: `RUN.partial`).
///
/// # Errors
/// As [`localize`] and [`RunFiles`].
pub fn run(args: &LocateCmd) -> Result<Outcome, CliError> {
    let mut inputs = vec![
        Input::File("--map", &args.map),
        Input::Folder("--dataset", &args.dataset),
    ];
    if let Some(m) = &args.locate.model {
        inputs.push(Input::File("--model", m));
    }
    let mut outs = vec![Output::Replaced("--out", &args.out, RUN_FILES)];
    if let Some(path) = &args.mcap {
        outs.push(Output::Folder("--mcap", path));
    }
    outputs::check(&inputs, &outs)?;
    if let Some(path) = args.mcap.as_ref().filter(|p| p.exists()) {
        return Err(format!(
            "--mcap {}: already exists; choose a new folder",
            path.display()
        )
        .into());
    }
    let dataset = Dataset::open(&args.dataset)?;
    let mut files = RunFiles::create(&args.out)?;
    let _stop_by_myself = crate::interrupt::cooperate();
    let (map, results) = localize(&args.map, &dataset, &args.locate, !args.quiet, &mut |r| {
        files.push(r)
    })?;
    let ok = results.iter().filter(|r| r.ok()).count();
    if crate::interrupt::interrupted() {
        let partial = files.commit_partial()?;
        eprintln!(
            "floor: interrupted after {} of {} frames ({ok} localized); they are in {}, {} is \
             as it was",
            results.len(),
            dataset.len(),
            partial.display(),
            args.out.display()
        );
        return Ok(Outcome::Done);
    }
    let model = args.locate.load_model()?;
    if let Err(e) = check_sift_mode(&map, &model, &dataset, &args.locate, &results) {
        // The run is kept: its rows say what happened to each frame.
        files.commit()?;
        return Err(format!("{e} ({} written)", args.out.display()).into());
    }
    files.commit()?;
    if let Some(path) = &args.mcap {
        write_bag(path, &results)?;
    }
    let mut latency: Vec<f64> = results.iter().map(|r| 1e3 * r.locate_s).collect();
    eprintln!(
        "{}: {ok} of {} frames localized, graph -> pose median {:.3} ms",
        args.out.display(),
        results.len(),
        median(&mut latency)
    );
    Ok(Outcome::of(&results))
}
