//! Ctrl-C (SIGINT; also SIGTERM and SIGHUP): never a hidden temporary file, never a
//! half-written output.
//!
//! [`install`] (called once by `main`) sets a handler that runs on its own thread. What it
//! does on a signal depends on whether a long loop has said it will stop by itself:
//!
//! - **By default** the handler removes every temporary file and folder still in flight
//!   ([`floor_io::atomic::abandon_unfinished`]: outputs not yet renamed into place, so each
//!   stays as it was), says so on stderr and exits with [`EXIT_CODE`] (130). A commit under
//!   way finishes first, so an output is the old one or the complete new one.
//! - **While a [`Cooperation`] guard is alive** ([`cooperate`]) the first signal only sets
//!   the flag: the loop polls [`interrupted`] (or [`check`]) between items, stops, writes
//!   what it has and returns. A second signal exits as by default.
//!
//! ```no_run
//! # fn work(_: usize) {}
//! let _stop_by_myself = floor_cli::interrupt::cooperate();
//! for frame in 0..1000 {
//!     if floor_cli::interrupt::interrupted() {
//!         break; // write the files for the frames done so far, then return
//!     }
//!     work(frame);
//! }
//! ```
//!
//! `main` calls [`exit_if_interrupted`] when the command returns: with the flag set it
//! exits with [`EXIT_CODE`] whatever the command returned (an error then is most likely the
//! removed temporary), after the same clean-up as the handler, so that the process never
//! ends while the handler is still removing temporaries.

use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The exit code of an interrupted command (128 + SIGINT, as shells report it).
pub const EXIT_CODE: u8 = 130;

static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static SIGNALS: AtomicUsize = AtomicUsize::new(0);
static COOPERATING: AtomicUsize = AtomicUsize::new(0);

/// Installs the process-wide handler. Call once, before any work.
///
/// # Errors
/// The handler could not be set (one is already installed, or the system refused); the
/// process then keeps the default behaviour (killed at once by Ctrl-C).
pub fn install() -> Result<(), ctrlc::Error> {
    ctrlc::set_handler(on_signal)
}

fn on_signal() {
    INTERRUPTED.store(true, Ordering::SeqCst);
    let count = SIGNALS.fetch_add(1, Ordering::SeqCst) + 1;
    if count == 1 && COOPERATING.load(Ordering::SeqCst) > 0 {
        eprintln!("floor: interrupted; finishing the current item (Ctrl-C again to stop now)");
        return;
    }
    let abandoned = floor_io::atomic::abandon_unfinished();
    match abandoned.removed().len() {
        0 => eprintln!("floor: interrupted"),
        n => eprintln!(
            "floor: interrupted; removed {n} unfinished output{} (earlier outputs are kept as they were)",
            if n == 1 { "" } else { "s" }
        ),
    }
    // Exiting with the registry still locked: no other thread can put an output in place.
    std::process::exit(i32::from(EXIT_CODE));
}

/// If a signal has been received: removes what is unfinished (or waits for the handler to
/// do so and exit) and exits with [`EXIT_CODE`]. Returns otherwise.
pub fn exit_if_interrupted() {
    if interrupted() {
        // Blocks while the handler holds the registry; it exits the process itself.
        let _abandoned = floor_io::atomic::abandon_unfinished();
        std::process::exit(i32::from(EXIT_CODE));
    }
}

/// Whether Ctrl-C (or SIGTERM, SIGHUP) has been received.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// The error of an interrupted command, for `?` in a loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Interrupted;

impl fmt::Display for Interrupted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("interrupted (Ctrl-C)")
    }
}

impl std::error::Error for Interrupted {}

/// `Err(Interrupted)` once a signal has been received.
///
/// # Errors
/// [`Interrupted`] after Ctrl-C.
pub fn check() -> Result<(), Interrupted> {
    if interrupted() {
        Err(Interrupted)
    } else {
        Ok(())
    }
}

/// While alive, the first Ctrl-C only sets the flag (see the module docs).
#[derive(Debug)]
#[must_use = "Ctrl-C exits at once again when the guard is dropped"]
pub struct Cooperation(());

/// Says that the caller polls [`interrupted`] and stops by itself, until the guard drops.
pub fn cooperate() -> Cooperation {
    COOPERATING.fetch_add(1, Ordering::SeqCst);
    Cooperation(())
}

impl Drop for Cooperation {
    fn drop(&mut self) {
        COOPERATING.fetch_sub(1, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_follows_the_flag() {
        // The handler is not installed in unit tests: only the flag is exercised.
        assert_eq!(check(), Ok(()));
        INTERRUPTED.store(true, Ordering::SeqCst);
        assert_eq!(check(), Err(Interrupted));
        assert_eq!(Interrupted.to_string(), "interrupted (Ctrl-C)");
        INTERRUPTED.store(false, Ordering::SeqCst);
    }

    #[test]
    fn guards_nest() {
        let before = COOPERATING.load(Ordering::SeqCst);
        let a = cooperate();
        let b = cooperate();
        assert_eq!(COOPERATING.load(Ordering::SeqCst), before + 2);
        drop(a);
        drop(b);
        assert_eq!(COOPERATING.load(Ordering::SeqCst), before);
    }
}
