//! `floor train`: Siamese contrastive training (floor-train) on `floor synth` datasets.

use crate::CliError;
use crate::outputs::{self, Input, Output};

pub use floor_train::TrainArgs;

/// Runs `floor train` and prints where the model and the log went, and their recall.
///
/// # Errors
/// Whatever floor-train reports (bad options, unreadable datasets, unwritable outputs).
pub fn run(args: &TrainArgs) -> Result<(), CliError> {
    let mut inputs: Vec<Input<'_>> = args
        .data
        .iter()
        .map(|d| Input::Folder("--data", d))
        .chain(args.val_data.iter().map(|d| Input::Folder("--val-data", d)))
        .collect();
    let map_sets: Vec<std::path::PathBuf> = args
        .data
        .iter()
        .chain(&args.val_data)
        .flat_map(|d| [d.join("map"), d.join("query")])
        .collect();
    inputs.extend(map_sets.iter().map(|d| Input::Folder("--data", d)));
    let mut outs = vec![Output::File("--out", &args.out)];
    if let Some(log) = &args.log {
        outs.push(Output::File("--log", log));
    }
    if let Some(cache) = &args.cache {
        outs.push(Output::Folder("--cache", cache));
    }
    outputs::check(&inputs, &outs)?;
    let s = floor_train::run(args)?;
    let r = |v: &floor_train::eval::Recall| {
        format!(
            "{:.3}/{:.3}/{:.3}/{:.3}",
            v.at[0], v.at[1], v.at[2], v.at[3]
        )
    };
    eprintln!(
        "{}: {} epochs, best epoch {}; validation recall@1/3/5/15 {} (untrained {}); log {}",
        s.out.display(),
        s.epochs,
        s.best_epoch,
        r(&s.best),
        r(&s.untrained),
        s.log.display()
    );
    Ok(())
}
