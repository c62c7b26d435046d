//! The `floor` command.

#![forbid(unsafe_code)]

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = floor_cli::Cli::parse();
    // RustDDS warns about every peer it cannot reach yet; its errors still show.
    let level = match cli.verbose {
        0 => "warn,rustdds=error",
        1 => "info,rustdds=error",
        _ => "debug,rustdds=warn",
    };
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(level)).init();
    if let Err(e) = floor_cli::interrupt::install() {
        log::warn!(
            "no Ctrl-C handler ({e}): an interrupted write may leave a hidden temporary file"
        );
    }
    let result = floor_cli::run(cli);
    floor_cli::interrupt::exit_if_interrupted();
    match result {
        Ok(outcome) => ExitCode::from(outcome.exit_code()),
        // `floor eval | head`: the reader has what it wanted.
        Err(e) if floor_cli::is_closed_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            let mut shown = e.to_string();
            eprintln!("floor: {shown}");
            let mut source = std::error::Error::source(&*e);
            while let Some(s) = source {
                // Our errors already show their cause; print only what is new.
                let text = s.to_string();
                if !shown.contains(&text) {
                    eprintln!("  caused by: {text}");
                    shown.push_str(&text);
                }
                source = s.source();
            }
            ExitCode::FAILURE
        }
    }
}
