//! Ctrl-C in the middle of a command: exit code 130, no hidden temporary file left.
#![cfg(unix)]

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, ExitStatus};
use std::time::Duration;

use common::{TempDir, wait_until};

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

fn interrupt(child: &mut Child) -> ExitStatus {
    let pid = child.id().to_string();
    let sent = Command::new("kill").args(["-INT", &pid]).status().unwrap();
    assert!(sent.success(), "kill -INT {pid}");
    child.wait().unwrap()
}

fn count_files(dir: &Path) -> usize {
    std::fs::read_dir(dir).map_or(0, |d| d.count())
}

/// Every file under `dir` with its bytes, by relative path.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_dir() {
                walk(root, &e.path(), out);
            } else {
                let rel = e.path().strip_prefix(root).unwrap().display().to_string();
                out.insert(rel, std::fs::read(e.path()).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// The images written so far into the hidden folder that will become `out/map`.
fn staged_map_images(out: &Path) -> usize {
    std::fs::read_dir(out).map_or(0, |d| {
        d.flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(".map."))
            .map(|e| count_files(&e.path().join("images")))
            .sum()
    })
}

#[test]
fn ctrl_c_during_synth_over_an_earlier_output_keeps_it_whole() {
    let dir = TempDir::new("interrupt-synth");
    let out = dir.path("site");
    let out_arg = out.to_string_lossy().into_owned();
    common::ok(&[
        "synth",
        "--half",
        "--area",
        "0.02",
        "--queries",
        "3",
        "--quiet",
        "--out",
        &out_arg,
    ]);
    let before = snapshot(&out);
    assert!(before.contains_key("map/images.csv") && before.contains_key("query/images.csv"));

    let mut child = Command::new(env!("CARGO_BIN_EXE_floor"))
        .args([
            "synth",
            "--half",
            "--area",
            "0.3",
            "--queries",
            "20",
            "--seed",
            "7",
        ])
        .args(["--quiet", "--out", &out_arg])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        wait_until(&mut child, Duration::from_secs(120), || {
            staged_map_images(&out) >= 3
        }),
        "synth ended before it was interrupted"
    );
    let status = interrupt(&mut child);
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert_eq!(status.code(), Some(130), "stderr: {stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(
        snapshot(&out) == before,
        "the earlier map and query sets are byte-identical"
    );
    assert_eq!(hidden_under(&dir.0), Vec::<String>::new());
}
