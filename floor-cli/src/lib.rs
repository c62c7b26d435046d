#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

/// `println!` to stdout that returns a failed write as the function's error instead of
/// panicking: `floor eval ... | head` closes the pipe, and the command stops quietly
/// (`is_closed_pipe`).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)?
    }};
}

/// `print!` as `outln!` does it (used by the OpenCV calibration only).
#[cfg_attr(not(feature = "opencv"), allow(unused_macros))]
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*)?
    }};
}

pub mod align;
#[cfg(feature = "opencv")]
pub mod baseline;
pub mod bench;
pub mod calibrate;
pub mod choice;
pub mod demo;
pub mod embed;
pub mod eval;
pub mod features;
pub mod frontend;
pub mod import;
pub mod index;
pub mod interrupt;
pub mod localizing;
pub mod locate;
pub mod map;
pub mod map_file;
pub mod mapping;
pub mod model;
pub mod node;
pub mod outputs;
pub mod plots;
pub mod progress;
pub mod run;
pub mod stats;
pub mod synth;
pub mod train;
pub mod weights;

use clap::{Parser, Subcommand};

/// Whether `error` is a write to a closed pipe (stdout read by `head`, which stopped reading):
/// the output was cut short by its reader, not by a fault, and the command ends quietly.
pub fn is_closed_pipe(error: &CliError) -> bool {
    error
        .downcast_ref::<std::io::Error>()
        .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
}

/// The error every command returns: anything printable.
pub type CliError = Box<dyn std::error::Error + Send + Sync>;

/// Floor-camera localization: synthetic data, maps, localization, evaluation.
#[derive(Debug, Parser)]
#[command(name = "floor", version, about)]
pub struct Cli {
    /// More diagnostics on stderr (`-v` info, `-vv` debug: why each frame failed, why a file
    /// was refused); `RUST_LOG` overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands, one module each.
#[derive(Debug, Subcommand)]
#[non_exhaustive]
pub enum Command {
    /// The whole job on a small synthetic floor: synthesise, map, localize, print the table.
    Demo(demo::DemoArgs),
    /// Render a synthetic map set and query set (dataset folders) with exact ground truth.
    Synth(synth::SynthArgs),
    /// Import another dataset's poses (Micro-GPS / HD Ground database.txt) as a dataset folder.
    Import(import::ImportArgs),
    /// Train a GCN encoder (Siamese contrastive, curriculum) on mapping datasets.
    Train(train::TrainArgs),
    /// Build a map file from a mapping dataset.
    Map(map::MapArgs),
    /// Localize a dataset's frames against a map; writes estimate.tum and frames.csv.
    Locate(locate::LocateCmd),
    /// Localize a stream (dataset, images, video, camera) as it comes, tracking by default.
    Run(run::RunArgs),
    /// The ROS 2 node: sensor_msgs/Image in, /floor/pose and map -> odom out (loopback only
    /// unless --all-interfaces).
    Node(node::NodeArgs),
    /// Localize a query set with ground truth and report accuracy, recall and latency.
    Eval(eval::EvalArgs),
    /// SIFT keypoints and descriptors of one image, as JSON.
    Features(features::FeaturesArgs),
    /// The graph and embedding of one image, as JSON.
    Embed(embed::EmbedArgs),
    /// Inspect a weights file.
    Model(model::ModelArgs),
    /// Per-stage speed, ours and the baseline, on a map and a query set.
    Bench(bench::BenchArgs),
    /// Estimated poses against their truth after one rigid alignment (judging a survey).
    Align(align::AlignArgs),
    /// The lens from chessboard frames and the mount from a floor frame (chessboard needs
    /// `--features opencv`), or the scale checked on a straight drive of known length.
    Calibrate(calibrate::CalibrateArgs),
    /// Our default pipeline beside an OpenCV similarity pipeline on the same frames.
    #[cfg(feature = "opencv")]
    Baseline(baseline::BaselineArgs),
}

/// How a command that ran ended (an error is the `Err` of [`run`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Done: exit code 0.
    Done,
    /// Done, but some frames could not be read (`bad input` rows in `frames.csv`): exit
    /// code [`Outcome::SOME_FRAMES_UNREADABLE`].
    SomeFramesUnreadable,
}

impl Outcome {
    /// The exit code of [`Outcome::SomeFramesUnreadable`] (1 is an error, 2 a usage error,
    /// 130 Ctrl-C).
    pub const SOME_FRAMES_UNREADABLE: u8 = 3;

    /// [`Outcome::SomeFramesUnreadable`] if any frame could not be read.
    pub fn of(results: &[localizing::FrameResult]) -> Self {
        if results
            .iter()
            .any(localizing::FrameResult::bad_input_failure)
        {
            Self::SomeFramesUnreadable
        } else {
            Self::Done
        }
    }

    /// The process exit code.
    pub fn exit_code(self) -> u8 {
        match self {
            Self::Done => 0,
            Self::SomeFramesUnreadable => Self::SOME_FRAMES_UNREADABLE,
        }
    }
}

/// Runs a parsed command line.
///
/// # Errors
/// Whatever the command reports; `main` prints it.
pub fn run(cli: Cli) -> Result<Outcome, CliError> {
    let done = |r: Result<(), CliError>| r.map(|()| Outcome::Done);
    match cli.command {
        Command::Synth(args) => done(synth::run(&args)),
        Command::Import(args) => done(import::run(&args)),
        Command::Demo(args) => done(demo::run(&args)),
        Command::Train(args) => done(train::run(&args)),
        Command::Map(args) => done(map::run(&args)),
        Command::Locate(args) => locate::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Node(args) => done(node::run(&args)),
        Command::Eval(args) => eval::run(&args),
        Command::Features(args) => done(features::run(&args)),
        Command::Embed(args) => done(embed::run(&args)),
        Command::Model(args) => done(model::run(&args)),
        Command::Bench(args) => bench::run(&args),
        Command::Align(args) => done(align::run(&args)),
        Command::Calibrate(args) => done(calibrate::run(&args)),
        #[cfg(feature = "opencv")]
        Command::Baseline(args) => done(baseline::run(&args)),
    }
}

/// Total size in bytes of the files under `dir` (recursively).
///
/// # Errors
/// The first I/O error while listing.
pub fn disk_usage(dir: &std::path::Path) -> std::io::Result<u64> {
    let mut total = 0;
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let meta = entry.metadata()?;
        total += if meta.is_dir() {
            disk_usage(&entry.path())?
        } else {
            meta.len()
        };
    }
    Ok(total)
}
