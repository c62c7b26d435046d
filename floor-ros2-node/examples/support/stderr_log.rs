//! A minimal `log` backend for the examples: `LEVEL message` on stderr, the level from
//! `RUST_LOG` (`error`, `warn`, `info`, `debug`, `trace`; default `info`), RustDDS's own
//! messages from `debug` on.

struct StderrLog;

impl log::Log for StderrLog {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &log::Record<'_>) {
        // RustDDS logs expected conditions of loopback-only mode as warnings and errors
        // (see the README): its messages only from `RUST_LOG=debug` on.
        let rustdds = record.target().starts_with("rustdds");
        if self.enabled(record.metadata()) && (!rustdds || log::max_level() >= log::Level::Debug) {
            eprintln!(
                "{:5} {}: {}",
                record.level(),
                record.target(),
                record.args()
            );
        }
    }

    fn flush(&self) {}
}

/// Installs the logger.
pub fn init() {
    let level = std::env::var("RUST_LOG")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(log::LevelFilter::Info);
    if log::set_logger(&StderrLog).is_ok() {
        log::set_max_level(level);
    }
}
