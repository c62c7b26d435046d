//! A sweep table (CSV with a header) as an SVG line plot: one line with markers per value of
//! the series column, axes labelled with units, optionally logarithmic.
//!
//! ```text
//! cargo build --release -p floor-cli --example plot_sweep
//! plot_sweep --table T.csv --x COL --y COL [--series COL] [--x-label TEXT] [--y-label TEXT]
//!     [--title TEXT] [--log-x] [--log-y] --out F.svg
//! ```
//!
//! The x and y cells must be numbers. A row whose x or y cell is empty or not a number (a
//! configuration that failed every frame has no error) is skipped and said on stderr. The
//! axis labels default to the column names with a unit suffix spelled out (`median_mm` ->
//! `median (mm)`). When there are at most 12 distinct x values the x ticks are those values
//! (nodes 16, 32, ... 512; k 3, 5, ... 19). The SVG is written atomically.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use floor_cli::plots::{SweepStyle, column_label, read_sweep, sweep_svg};

/// Plots a sweep table as SVG.
#[derive(Debug, Parser)]
#[command(name = "plot_sweep")]
struct Args {
    /// The CSV table; its first row names the columns.
    #[arg(long)]
    table: PathBuf,
    /// The column of the x axis (numbers).
    #[arg(long)]
    x: String,
    /// The column of the y axis (numbers; rows where it is empty or not a number are skipped).
    #[arg(long)]
    y: String,
    /// The column whose distinct values are the lines (e.g. `config`); one line without it.
    #[arg(long)]
    series: Option<String>,
    /// The x axis' label, with its unit (default: from the column name).
    #[arg(long)]
    x_label: Option<String>,
    /// The y axis' label, with its unit (default: from the column name).
    #[arg(long)]
    y_label: Option<String>,
    /// A title above the plot.
    #[arg(long)]
    title: Option<String>,
    /// Logarithmic x axis.
    #[arg(long)]
    log_x: bool,
    /// Logarithmic y axis.
    #[arg(long)]
    log_y: bool,
    /// The SVG file to write.
    #[arg(long)]
    out: PathBuf,
}

fn run(args: &Args) -> Result<(), floor_cli::CliError> {
    let table = read_sweep(&args.table, &args.x, &args.y, args.series.as_deref())?;
    for why in &table.skipped {
        eprintln!("skipped {why}");
    }
    let style = SweepStyle {
        title: args.title.clone(),
        x_label: args
            .x_label
            .clone()
            .unwrap_or_else(|| column_label(&args.x)),
        y_label: args
            .y_label
            .clone()
            .unwrap_or_else(|| column_label(&args.y)),
        log_x: args.log_x,
        log_y: args.log_y,
    };
    let (svg, notes) =
        sweep_svg(&table, &style).map_err(|e| format!("{}: {e}", args.table.display()))?;
    for note in &notes {
        eprintln!("{note}");
    }
    floor_io::write_bytes_atomic(&args.out, svg.as_bytes()).map_err(|e| format!("--out: {e}"))?;
    let points: usize = table.series.iter().map(|s| s.1.len()).sum();
    eprintln!(
        "{} series, {points} points ({} rows skipped) -> {}",
        table.series.len(),
        table.skipped.len(),
        args.out.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plot_sweep: {e}");
            ExitCode::FAILURE
        }
    }
}
