//! What the `floor` command's integration tests share: running the binary, and a temporary
//! folder that removes itself.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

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
