//! `floor train` before the CLI has it: `cargo run --release -p floor-train --example train -- --help`.
#![allow(missing_docs)]

use clap::Parser;

#[derive(Parser)]
#[command(
    about = "Train the graph encoder (Siamese, contrastive, curriculum) on floor synth datasets"
)]
struct Cli {
    #[command(flatten)]
    args: floor_train::TrainArgs,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cli = Cli::parse();
    let s = floor_train::run(&cli.args)?;
    println!(
        "wrote {} ({} epochs, best epoch {}, {} anchors; features: {} computed, load {:.1} s, train {:.1} s)",
        s.out.display(),
        s.epochs,
        s.best_epoch,
        s.anchors,
        s.computed_features,
        s.load_seconds,
        s.train_seconds
    );
    println!(
        "validation recall@1/3/5/15: untrained {:.3}/{:.3}/{:.3}/{:.3}, trained {:.3}/{:.3}/{:.3}/{:.3} ({} queries)",
        s.untrained.at[0],
        s.untrained.at[1],
        s.untrained.at[2],
        s.untrained.at[3],
        s.best.at[0],
        s.best.at[1],
        s.best.at[2],
        s.best.at[3],
        s.best.queries
    );
    println!("log: {}", s.log.display());
    Ok(())
}
