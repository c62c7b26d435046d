//! `floor run`: a stream of frames (a dataset, a folder of images, a video or a camera)
//! localized as they come, with tracking by default; the run files are written as it goes.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use clap::Args;
use floor_io::{DatasetMeta, FrameSource};
use floor_loc::{FrameLocalizer, Mode, Tracker, TrackingConfig};

use floor_io::flags::show;

use crate::frontend::grey_frame;
use crate::localizing::{FrameResult, LocateArgs, localizer_error};
use crate::locate::{RUN_FILES, RunFiles};
use crate::map_file::{map_file_error, read_map};
use crate::outputs::{self, Input, Output};
use crate::stats::{median, quantile};
use crate::{CliError, Outcome};

/// Where the frames come from: exactly one.
#[derive(Debug, Args)]
#[group(required = true, multiple = false)]
pub struct SourceArgs {
    /// A dataset folder (its `dataset.toml` gives the camera and the mount).
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Images at `--rate` frames per second, in name order: a folder (its PNG, JPEG and TIFF
    /// files) or a glob pattern (`'cam/frame_*.png'`, quoted so that the shell leaves it).
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// A video file (OpenCV's VideoCapture; build with `--features opencv`).
    #[arg(long)]
    pub video: Option<PathBuf>,
    /// A camera device, `/dev/videoN` or its index (OpenCV's VideoCapture; `--features opencv`).
    #[arg(long)]
    pub device: Option<String>,
}

/// Arguments of `floor run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The map file.
    #[arg(long)]
    pub map: PathBuf,
    /// Output folder: `frames.csv` and `estimate.tum`, one line per frame as it is localized.
    #[arg(long)]
    pub out: PathBuf,
    /// The frames.
    #[command(flatten)]
    pub source: SourceArgs,
    /// A `dataset.toml` describing the camera (size, scale, lens, mount) of `--images`,
    /// `--video` or `--device` frames; default: the map's camera at the robot's origin.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Frame rate of `--images`, Hz.
    #[arg(long, default_value_t = 30.0, value_parser = floor_io::flags::positive::<f64>)]
    pub rate: f64,
    /// Every frame a kidnapped-robot solution: no tracking.
    #[arg(long)]
    pub no_tracking: bool,
    /// Tracking: map images within this distance of the predicted camera position are
    /// verified, mm.
    #[arg(long, default_value_t = 60.0, value_parser = floor_io::flags::positive::<f64>)]
    pub track_radius_mm: f64,
    /// Tracking: a tracked fix farther than this from the prediction sends the frame to a
    /// global search, mm.
    #[arg(long, default_value_t = 5.0, value_parser = floor_io::flags::positive::<f64>)]
    pub gate_mm: f64,
    /// Tracking: guided matching, once the velocity is known, allows for a prediction this
    /// far off (and 2 degrees), mm; 0 matches every keypoint against every map keypoint.
    #[arg(long, default_value_t = 2.0, value_parser = floor_io::flags::non_negative::<f64>)]
    pub guide_mm: f64,
    /// Frames arrive at their timestamps (a camera's pace); frames that arrive while one is
    /// being localized are dropped, counted and reported, instead of falling behind.
    #[arg(long)]
    pub realtime: bool,
    /// One JSON object per frame on stdout.
    #[arg(long)]
    pub json: bool,
    /// Also write the poses as a rosbag2 (MCAP) folder.
    #[arg(long)]
    pub mcap: Option<PathBuf>,
    /// With `--mcap`: also every frame, as localized (8-bit grey), on `/floor/image`
    /// (`sensor_msgs/Image`, mono8, frame `floor_camera`); about 0.5 MB per 808x608 frame.
    #[arg(long, requires = "mcap")]
    pub mcap_images: bool,
    /// Localizer options.
    #[command(flatten)]
    pub locate: LocateArgs,
}

/// A frame that could not be read: its timestamp and name (as far as the source knows
/// them) and why.
struct Unreadable {
    timestamp: f64,
    name: String,
    why: String,
}

/// A frame handed from the source to the localizer.
struct Arrived {
    frame: Result<floor_io::Frame, Unreadable>,
    at: Instant,
}

/// The latest frame not yet taken, what the source dropped, and whether it is done.
#[derive(Default)]
struct Slot {
    frame: Option<Arrived>,
    dropped: usize,
    done: bool,
    error: Option<String>,
    /// Set by the localizing thread after Ctrl-C: the source stops reading.
    stop: bool,
}

/// What a run measured.
#[derive(Clone, Debug, Default)]
pub struct RunSummary {
    /// Frames localized (not counting those dropped).
    pub frames: usize,
    /// Frames with a pose.
    pub placed: usize,
    /// Frames per mode: tracked, relocalized, global, lost.
    pub modes: [usize; 4],
    /// Frames dropped in `--realtime` mode.
    pub dropped: usize,
    /// Frames that could not be read (failed rows with `bad input`).
    pub unreadable: usize,
    /// End-to-end latency, frame arrival to pose written, ms: median and p99.
    pub latency_ms: (f64, f64),
    /// Image -> pose on the localizing thread, ms: median and p99.
    pub image_to_pose_ms: (f64, f64),
    /// What image -> pose costs beyond SIFT (graph, retrieval, verification, fusion), ms:
    /// median and p99.
    pub beyond_sift_ms: (f64, f64),
}

/// The source, and the dataset's description when it is a dataset. `camera` is the frames'
/// camera when known before the source (`--camera`, or the map's): a folder's frames must
/// have its size.
fn open_source(
    args: &RunArgs,
    camera: floor_io::Camera,
) -> Result<(Box<dyn FrameSource + Send>, Option<DatasetMeta>), CliError> {
    let s = &args.source;
    if let Some(dir) = &s.dataset {
        let source = floor_io::DatasetSource::open(dir)?;
        let meta = *source.dataset().meta();
        return Ok((Box::new(source), Some(meta)));
    }
    if let Some(dir) = &s.images {
        let source = floor_io::FolderSource::open(dir, args.rate)?;
        return Ok((
            Box::new(source.with_size(camera.width, camera.height)),
            None,
        ));
    }
    #[cfg(feature = "opencv")]
    {
        if let Some(path) = &s.video {
            return Ok((Box::new(floor_io::cv::VideoSource::open_file(path)?), None));
        }
        if let Some(device) = &s.device {
            return Ok((Box::new(floor_io::cv::VideoSource::open(device)?), None));
        }
    }
    Err(
        "--video and --device read through OpenCV: build floor with `--features opencv` \
         (cargo build --release -p floor-cli --features opencv); this build reads --dataset and \
         --images"
            .into(),
    )
}

/// Runs `floor run`.
///
/// # Errors
/// The map, model, camera or source is refused, or an output cannot be written.
pub fn run(args: &RunArgs) -> Result<Outcome, CliError> {
    let summary = run_stream(args)?;
    let [tracked, relocalized, global, lost] = summary.modes;
    // No frame read: no latency ("n/a", not NaN).
    let ms = |x: f64| {
        if x.is_finite() {
            format!("{x:.3} ms")
        } else {
            "n/a".to_owned()
        }
    };
    eprintln!(
        "{}: {} of {} frames placed ({tracked} tracked, {relocalized} relocalized, {global} \
         global, {lost} lost), {} dropped; image -> pose median {}, p99 {} (beyond SIFT median \
         {}, p99 {}); frame to pose written median {}, p99 {}",
        args.out.display(),
        summary.placed,
        summary.frames,
        summary.dropped,
        ms(summary.image_to_pose_ms.0),
        ms(summary.image_to_pose_ms.1),
        ms(summary.beyond_sift_ms.0),
        ms(summary.beyond_sift_ms.1),
        ms(summary.latency_ms.0),
        ms(summary.latency_ms.1)
    );
    if summary.unreadable > 0 {
        eprintln!(
            "warning: {} frames could not be read; frames.csv names each file and why",
            summary.unreadable
        );
        return Ok(Outcome::SomeFramesUnreadable);
    }
    Ok(Outcome::Done)
}

/// Localizes the stream and writes the run; returns what it measured.
///
/// # Errors
/// As [`run`].
pub fn run_stream(args: &RunArgs) -> Result<RunSummary, CliError> {
    let mut inputs = vec![Input::File("--map", &args.map)];
    for (flag, path) in [("--model", &args.locate.model), ("--camera", &args.camera)] {
        if let Some(p) = path {
            inputs.push(Input::File(flag, p));
        }
    }
    if let Some(d) = &args.source.dataset {
        inputs.push(Input::Folder("--dataset", d));
    }
    if let Some(d) = args.source.images.as_ref().filter(|d| d.is_dir()) {
        inputs.push(Input::Folder("--images", d));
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
    let map = read_map("--map", &args.map)?;
    let model = args.locate.load_model()?;
    let given = match &args.camera {
        Some(path) => Some(floor_io::dataset::read_meta(path)?),
        None => None,
    };
    let map_name = format!("--map {}", args.map.display());
    let map_camera = floor_db::Map::parse(&map)
        .map_err(|e| map_file_error(&map_name, e))?
        .camera();
    let (mut source, dataset_meta) = open_source(args, given.map_or(map_camera, |m| m.camera))?;
    let meta = match (given, dataset_meta) {
        (Some(meta), _) | (None, Some(meta)) => meta,
        (None, None) => DatasetMeta::new(map_camera),
    };
    let options = floor_loc::Options {
        time_embedding: false,
        ..args.locate.options()
    };
    let mut localizer = FrameLocalizer::new(&map, &model.bytes, meta.camera, meta.mount, options)
        .map_err(|e| localizer_error(e, &map_name, &map, &model))?;
    for (flag, value) in [
        ("--track-radius-mm", args.track_radius_mm),
        ("--gate-mm", args.gate_mm),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(format!("{flag} {}: must be a finite number > 0", show(value)).into());
        }
    }
    if !(args.guide_mm.is_finite() && args.guide_mm >= 0.0) {
        return Err(format!(
            "--guide-mm {}: must be a finite number >= 0",
            show(args.guide_mm)
        )
        .into());
    }
    let tracking = TrackingConfig {
        radius_m: args.track_radius_mm * 1e-3,
        gate_m: args.gate_mm * 1e-3,
        guide_m: (args.guide_mm > 0.0).then_some(args.guide_mm * 1e-3),
        ..TrackingConfig::default()
    };
    let mut tracker = Tracker::new(tracking);
    let mut out = RunWriter::create(&args.out, args.mcap.as_deref())?;
    // Ctrl-C ends the stream: the frames so far are the run, put in place as one.
    let _stop_by_myself = crate::interrupt::cooperate();

    let slot = Arc::new((Mutex::new(Slot::default()), Condvar::new()));
    let producer = {
        let slot = Arc::clone(&slot);
        let realtime = args.realtime;
        std::thread::spawn(move || produce(&mut *source, &slot, realtime))
    };
    let mut summary = RunSummary::default();
    let (mut latency, mut compute, mut beyond) = (Vec::new(), Vec::new(), Vec::new());
    loop {
        if crate::interrupt::interrupted() {
            break;
        }
        let arrived = {
            let (lock, ready) = &*slot;
            let mut s = lock.lock().map_err(|_| "frame source thread panicked")?;
            loop {
                if let Some(a) = s.frame.take() {
                    ready.notify_all();
                    break Some(a);
                }
                if s.done {
                    summary.dropped = s.dropped;
                    if let Some(e) = s.error.take() {
                        return Err(e.into());
                    }
                    break None;
                }
                s = ready.wait(s).map_err(|_| "frame source thread panicked")?;
            }
        };
        let Some(Arrived { frame, at }) = arrived else {
            break;
        };
        let frame = match frame {
            Ok(f) => f,
            Err(bad) => {
                let rec = floor_io::FrameRecord {
                    timestamp: bad.timestamp,
                    image: bad.name,
                    pose: None,
                    line: 0,
                };
                out.push(&FrameResult::bad_input(&rec, &bad.why), args.json)?;
                summary.frames += 1;
                summary.unreadable += 1;
                summary.modes[3] += 1;
                continue;
            }
        };
        if args.mcap_images {
            out.image(frame.timestamp, &frame.image)?;
        }
        let image = grey_frame(&frame.image)?;
        let tracked = if args.no_tracking {
            let located = localizer.locate(&image);
            let mode = if located.ok_fix().is_some() {
                Mode::Global
            } else {
                Mode::Lost
            };
            floor_loc::Tracked {
                located,
                mode,
                prediction: None,
            }
        } else {
            tracker.step(&mut localizer, frame.timestamp, &image)
        };
        let t = tracked.located.timings;
        compute.push(1e3 * t.total_s());
        beyond.push(1e3 * (t.graph_s + t.locate_s));
        let rec = floor_io::FrameRecord {
            timestamp: frame.timestamp,
            image: frame.name.clone(),
            pose: frame.camera_pose.map(|c| meta.base_pose(&c)),
            line: 0,
        };
        let result = FrameResult::new(&rec, tracked.located, tracked.mode);
        out.push(&result, args.json)?;
        latency.push(1e3 * at.elapsed().as_secs_f64());
        summary.frames += 1;
        summary.placed += usize::from(result.ok());
        summary.modes[match tracked.mode {
            Mode::Tracked => 0,
            Mode::Relocalized => 1,
            Mode::Global => 2,
            Mode::Lost => 3,
        }] += 1;
    }
    if crate::interrupt::interrupted() {
        // The source thread may be waiting for a slot: let it see the end.
        let (lock, ready) = &*slot;
        if let Ok(mut s) = lock.lock() {
            s.stop = true;
        }
        ready.notify_all();
    }
    producer
        .join()
        .map_err(|_| "frame source thread panicked")?;
    out.finish()?;
    summary.latency_ms = (median(&mut latency.clone()), quantile(&mut latency, 0.99));
    summary.image_to_pose_ms = (median(&mut compute.clone()), quantile(&mut compute, 0.99));
    summary.beyond_sift_ms = (median(&mut beyond.clone()), quantile(&mut beyond, 0.99));
    if summary.dropped > 0 {
        log::warn!("{} frames dropped to keep up", summary.dropped);
    }
    Ok(summary)
}

/// Reads the source into the slot. In real time, frame `i` becomes available at its
/// timestamp's offset from the first and overwrites a frame not yet taken (a drop); otherwise
/// the reader waits until the slot is free.
fn produce(source: &mut dyn FrameSource, slot: &(Mutex<Slot>, Condvar), realtime: bool) {
    let (lock, ready) = slot;
    let start = Instant::now();
    let mut first: Option<f64> = None;
    let finish = |error: Option<String>| {
        if let Ok(mut s) = lock.lock() {
            s.done = true;
            s.error = error;
        }
        ready.notify_all();
    };
    while let Some(next) = source.next_frame() {
        let frame = next.map_err(|e| {
            log::warn!("{e}; a failed frame, the run goes on");
            let (timestamp, name) = source
                .last_frame()
                .unwrap_or_else(|| (f64::NAN, "(unnamed frame)".to_owned()));
            Unreadable {
                timestamp,
                name,
                why: e.to_string(),
            }
        });
        let timestamp = match &frame {
            Ok(f) => f.timestamp,
            Err(bad) => bad.timestamp,
        };
        if realtime && timestamp.is_finite() {
            let t0 = *first.get_or_insert(timestamp);
            let due = Duration::from_secs_f64((timestamp - t0).max(0.0));
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let Ok(mut s) = lock.lock() else {
            return;
        };
        if !realtime {
            while s.frame.is_some() && !s.stop {
                s = match ready.wait(s) {
                    Ok(s) => s,
                    Err(_) => return,
                };
            }
        }
        if s.stop {
            drop(s);
            break;
        }
        if s.frame.is_some() {
            s.dropped += 1;
        }
        s.frame = Some(Arrived {
            frame,
            at: Instant::now(),
        });
        drop(s);
        ready.notify_all();
    }
    finish(None);
}

/// The run files ([`RunFiles`]: written frame by frame, flushed, put in place of the run
/// folder whole at the end) and the optional bag.
struct RunWriter {
    files: RunFiles,
    bag: Option<floor_ros2::BagWriter>,
}

impl RunWriter {
    fn create(dir: &Path, mcap: Option<&Path>) -> Result<Self, CliError> {
        let files = RunFiles::create(dir)?;
        let bag = mcap
            .map(|p| {
                floor_ros2::BagWriter::create(p).map_err(|e| format!("--mcap {}: {e}", p.display()))
            })
            .transpose()?;
        Ok(Self { files, bag })
    }

    /// Writes a frame into the bag, if there is one.
    fn image(&mut self, timestamp: f64, image: &floor_io::GrayImage) -> Result<(), CliError> {
        if let Some(bag) = &mut self.bag {
            let stamp_ns = (timestamp * 1e9).round() as i64;
            bag.write_grey(stamp_ns, "floor_camera", image)
                .map_err(|e| format!("--mcap: {e}"))?;
        }
        Ok(())
    }

    fn push(&mut self, r: &FrameResult, json: bool) -> Result<(), CliError> {
        self.files.push(r)?;
        let placed = r.fix.as_ref().filter(|f| f.status.is_ok());
        if let Some(f) = placed
            && let Some(bag) = &mut self.bag
        {
            let stamp_ns = (r.timestamp * 1e9).round() as i64;
            bag.write_pose(stamp_ns, &f.pose, &f.covariance)
                .map_err(|e| format!("--mcap: {e}"))?;
        }
        if json {
            let value = match placed {
                Some(f) => serde_json::json!({
                    "timestamp": r.timestamp,
                    "image": r.image,
                    "status": "ok",
                    "x": f.pose.x,
                    "y": f.pose.y,
                    "yaw": f.pose.yaw,
                    "covariance": f.covariance,
                    "mode": r.mode.as_str(),
                    "latency_ms": 1e3 * r.total_s(),
                }),
                None => serde_json::json!({
                    "timestamp": r.timestamp,
                    "image": r.image,
                    "status": "failed",
                    "reason": r.failure.as_ref().map(ToString::to_string),
                    "mode": r.mode.as_str(),
                    "latency_ms": 1e3 * r.total_s(),
                }),
            };
            let mut stdout = std::io::stdout().lock();
            writeln!(stdout, "{value}")?;
            stdout.flush()?;
        }
        Ok(())
    }

    fn finish(self) -> Result<(), CliError> {
        self.files.commit()?;
        if let Some(bag) = self.bag {
            bag.finish().map_err(|e| format!("--mcap: {e}"))?;
        }
        Ok(())
    }
}
