//! A temporary folder for an integration test, removed on drop.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// A folder under the system temp dir, removed on drop.
pub struct TempDir(PathBuf);

impl TempDir {
    /// A fresh folder named after the test and the process.
    pub fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("floor-io-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
