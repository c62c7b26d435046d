//! Ctrl-C in the middle of a command: exit code 130, no hidden temporary file left.
#![cfg(unix)]

mod common;

use std::path::Path;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use common::TempDir;

/// Every hidden (dot) file or folder under `dir`.
fn hidden_under(dir: &Path) -> Vec<String> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return found;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            found.push(e.path().display().to_string());
        }
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            found.extend(hidden_under(&e.path()));
        }
    }
    found
}

/// Waits until `ready()` or the child ends; false if it ended first.
fn wait_until(child: &mut Child, ready: impl Fn() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(120) {
        if ready() {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

fn interrupt(child: &mut Child) -> ExitStatus {
    let pid = child.id().to_string();
    let sent = Command::new("kill").args(["-INT", &pid]).status().unwrap();
    assert!(sent.success(), "kill -INT {pid}");
    child.wait().unwrap()
}

fn count_files(dir: &Path) -> usize {
    std::fs::read_dir(dir).map_or(0, |d| d.count())
}

#[test]
fn ctrl_c_during_synth_exits_130_and_leaves_no_temporary() {
    let dir = TempDir::new("interrupt-synth");
    let out = dir.path("site");
    let mut child = Command::new(env!("CARGO_BIN_EXE_floor"))
        .args([
            "synth",
            "--half",
            "--area",
            "0.3",
            "--queries",
            "0",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let images = out.join("map/images");
    assert!(
        wait_until(&mut child, || count_files(&images) >= 3),
        "synth ended before it was interrupted"
    );
    let status = interrupt(&mut child);
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert_eq!(status.code(), Some(130), "stderr: {stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert_eq!(hidden_under(&dir.0), Vec::<String>::new());
}
