//! What the `floor` command's integration tests share: running the binary, a temporary
//! folder that removes itself, the tiny synthetic floor most tests start from (and its fast
//! map), copying a dataset folder, waiting on a child process.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

use clap::Parser;

/// Runs the `floor` binary built for these tests.
pub fn floor(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_floor"))
        .args(args)
        .output()
        .expect("the floor binary runs")
}

/// Runs `floor`, asserts it succeeded, returns its stdout.
pub fn ok(args: &[&str]) -> String {
    let out = floor(args);
    assert!(
        out.status.success(),
        "floor {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs `floor`, asserts it failed, returns its stderr.
pub fn fails(args: &[&str]) -> String {
    let out = floor(args);
    assert!(!out.status.success(), "floor {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fresh folder under the system's temporary folder, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("floor-cli-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }

    pub fn path(&self, s: &str) -> PathBuf {
        self.0.join(s)
    }

    pub fn join(&self, s: &str) -> String {
        self.path(s).to_string_lossy().into_owned()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// `floor synth --out DIR/floor --half --area AREA FLAGS --quiet`: a synthetic floor (`map/`
/// and `query/`) in the folder `floor` of `dir`, whose path is returned.
pub fn synth_floor(dir: &TempDir, area: &str, flags: &[&str]) -> String {
    let root = dir.join("floor");
    let mut args = vec!["synth", "--out", &root, "--half", "--area", area];
    args.extend_from_slice(flags);
    args.push("--quiet");
    ok(&args);
    root
}

/// `floor map --dataset ROOT/map --out OUT FLAGS --quiet`: the map of the floor at `root`
/// (its `map/` set).
pub fn map_floor(root: &str, out: &str, flags: &[&str]) {
    let dataset = format!("{root}/map");
    let mut args = vec!["map", "--dataset", &dataset, "--out", out];
    args.extend_from_slice(flags);
    args.push("--quiet");
    ok(&args);
}

/// `floor map --dataset ROOT/map --out DIR/floor.fmap --fast --quiet`: the fast map of the
/// floor at `root`, written to `floor.fmap` in `dir`, whose path is returned.
pub fn fast_map(dir: &TempDir, root: &str) -> String {
    let map = dir.join("floor.fmap");
    map_floor(root, &map, &["--fast"]);
    map
}

/// `floor synth` run in this process on a tiny area (0.05 x 0.03 m, asphalt, 3 queries, the
/// half camera) into `out`, with `flags` after the others.
pub fn synth_in_process(out: &Path, flags: &[&str]) -> Result<(), floor_cli::CliError> {
    let out = out.to_string_lossy().into_owned();
    let mut argv = vec![
        "floor",
        "synth",
        "--out",
        &out,
        "--half",
        "--area",
        "0.05x0.03",
        "--texture",
        "asphalt",
        "--queries",
        "3",
        "--quiet",
    ];
    argv.extend_from_slice(flags);
    floor_cli::run(floor_cli::Cli::try_parse_from(argv)?).map(|_| ())
}

/// Copies the folder `from` to `to`, subfolders included.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// Waits until `ready()` or the child ends, at most `timeout`; false if it ended first or
/// the time ran out.
pub fn wait_until(child: &mut Child, timeout: Duration, ready: impl Fn() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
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
