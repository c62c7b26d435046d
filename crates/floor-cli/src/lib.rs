#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod import;
pub mod synth;

use clap::{Parser, Subcommand};

/// The error every command returns: anything printable.
pub type CliError = Box<dyn std::error::Error + Send + Sync>;

/// Floor-camera localization: synthetic data, maps, localization, evaluation.
#[derive(Debug, Parser)]
#[command(name = "floor", version, about)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands, one module each.
#[derive(Debug, Subcommand)]
#[non_exhaustive]
pub enum Command {
    /// Render a synthetic map set and query set (dataset folders) with exact ground truth.
    Synth(synth::SynthArgs),
    /// Import another dataset's poses (Micro-GPS / HD Ground database.txt) as a dataset folder.
    Import(import::ImportArgs),
}

/// Runs a parsed command line.
///
/// # Errors
/// Whatever the command reports; `main` prints it.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Synth(args) => synth::run(&args),
        Command::Import(args) => import::run(&args),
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
