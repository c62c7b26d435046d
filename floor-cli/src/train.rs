//! `floor train`: Siamese contrastive training (floor-train) on `floor synth` datasets.

use crate::CliError;

pub use floor_train::TrainArgs;

/// Runs `floor train` and prints where the model and the log went, and their recall.
///
/// # Errors
/// Whatever floor-train reports (bad options, unreadable datasets, unwritable outputs).
pub fn run(args: &TrainArgs) -> Result<(), CliError> {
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
