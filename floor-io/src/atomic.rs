//! Atomic file writing: a temporary file in the same folder, then a rename.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::Error;

fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Writes `path` atomically: readers see the old file or the whole new one, never a part.
///
/// # Errors
/// [`Error::Io`] naming the temporary file or the target.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), Error> {
    let tmp = temp_path(path);
    let result = (|| {
        let file = fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut buf = std::io::BufWriter::new(file);
        write(&mut buf).map_err(|e| Error::io(&tmp, e))?;
        buf.flush().map_err(|e| Error::io(&tmp, e))?;
        drop(buf);
        fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Writes bytes to `path` atomically.
///
/// # Errors
/// [`Error::Io`] naming the file.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    write_atomic(path, |w| w.write_all(bytes))
}
