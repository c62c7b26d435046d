//! Atomic, durable writes: a hidden temporary file (or folder) beside the target, flushed to
//! disk, then renamed into place.
//!
//! Readers see the old file or the whole new one, never a part, and a power loss after the
//! call returns keeps the new one: the temporary file is `fsync`ed before the rename and its
//! folder after it. On Unix both syncs are real; elsewhere the file is synced and the
//! rename relies on the file system's own ordering (NTFS journals it), as the standard
//! library cannot open a folder there.
//!
//! Every temporary path in flight is listed in one process-wide registry. It is removed
//! when its write fails, when its guard is dropped (an early return or a panic), and by
//! [`abandon_unfinished`], which a Ctrl-C handler calls before it exits the process: an
//! interrupted run leaves neither a hidden temporary file nor a half-written output.
//!
//! Temporary names are `.NAME.PID-N.tmp` (and `.NAME.PID-N.old` for a folder being
//! replaced where the operating system cannot swap two folders), in the target's folder.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

use crate::DataError;

/// Temporary paths that exist now and are not yet in place.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
static COUNTER: AtomicU64 = AtomicU64::new(0);

fn pending() -> MutexGuard<'static, Vec<PathBuf>> {
    // A poisoned lock only means a thread panicked while holding it; the list is intact.
    PENDING.lock().unwrap_or_else(PoisonError::into_inner)
}

fn forget(list: &mut Vec<PathBuf>, path: &Path) {
    if let Some(i) = list.iter().position(|p| p == path) {
        list.swap_remove(i);
    }
}

/// The hidden sibling `.NAME.PID-N.SUFFIX` of `path`.
fn sibling(path: &Path, suffix: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}-{n}.{suffix}", std::process::id()))
}

/// The folder `path` is in (`.` for a bare file name).
fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Flushes a folder's entries (a rename or a new file in it) to disk.
///
/// On Unix the folder is opened and `fsync`ed; a file system that cannot sync folders
/// (`EINVAL`) is accepted as it is. Elsewhere this does nothing (see the module docs).
fn sync_dir(dir: &Path) -> Result<(), DataError> {
    #[cfg(unix)]
    {
        let result = fs::File::open(dir).and_then(|d| d.sync_all());
        match result {
            Err(e)
                if !matches!(
                    e.kind(),
                    std::io::ErrorKind::InvalidInput | std::io::ErrorKind::Unsupported
                ) =>
            {
                return Err(DataError::io(dir, e));
            }
            _ => {}
        }
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// Removes a temporary file or folder, whichever it is; a missing one is fine.
fn remove_path(path: &Path) {
    match fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => {
            // Another thread may still be adding files to it: try again a few times.
            for _ in 0..5 {
                if fs::remove_dir_all(path).is_ok() || !path.exists() {
                    break;
                }
            }
        }
        Ok(_) => {
            let _ = fs::remove_file(path);
        }
        Err(_) => {}
    }
}

/// A temporary file being written; removed on drop unless it was renamed into place.
struct TempFile {
    path: PathBuf,
    file: Option<fs::File>,
}

impl TempFile {
    /// Creates the hidden sibling of `target` and lists it in the registry (both under the
    /// registry's lock, so [`abandon_unfinished`] never misses it).
    fn create(target: &Path) -> Result<Self, DataError> {
        let path = sibling(target, "tmp");
        let mut list = pending();
        let file = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|e| match e.kind() {
                // Name the folder the user gave, not the hidden file.
                std::io::ErrorKind::NotFound => DataError::io(parent_of(target), e),
                _ => DataError::io(&path, e),
            })?;
        list.push(path.clone());
        Ok(Self {
            path,
            file: Some(file),
        })
    }

    /// Syncs the file, renames it to `target` and syncs `target`'s folder.
    fn commit(mut self, target: &Path) -> Result<(), DataError> {
        if let Some(file) = self.file.take() {
            file.sync_all().map_err(|e| DataError::io(&self.path, e))?;
        }
        {
            let mut list = pending();
            fs::rename(&self.path, target).map_err(|e| DataError::io(target, e))?;
            forget(&mut list, &self.path);
        }
        sync_dir(parent_of(target))
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        drop(self.file.take());
        let mut list = pending();
        if list.contains(&self.path) {
            let _ = fs::remove_file(&self.path);
            forget(&mut list, &self.path);
        }
    }
}

/// Writes `path` atomically and durably: `write` fills a hidden temporary file beside it,
/// which is synced to disk and renamed over `path`; then the folder is synced.
///
/// On any error (or a panic in `write`) the temporary file is removed and `path` is left as
/// it was.
///
/// # Errors
/// [`DataError::Io`] naming the temporary file (creating, writing, syncing it) or `path`
/// (renaming onto it, syncing its folder).
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), DataError> {
    let mut tmp = TempFile::create(path)?;
    {
        let Some(file) = tmp.file.as_mut() else {
            return Err(DataError::invalid("temporary file already closed"));
        };
        let mut buf = std::io::BufWriter::new(file);
        write(&mut buf).map_err(|e| DataError::io(&tmp.path, e))?;
        buf.flush().map_err(|e| DataError::io(&tmp.path, e))?;
    }
    tmp.commit(path)
}

/// Writes bytes to `path` atomically and durably (see [`write_atomic`]).
///
/// # Errors
/// [`DataError::Io`] naming the file.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), DataError> {
    write_atomic(path, |w| w.write_all(bytes))
}

/// Writes `bytes` to `path` (created or truncated) and syncs it, without a temporary file:
/// for files inside a [`StagedDir`], which is put in place whole.
///
/// # Errors
/// [`DataError::Io`] naming `path`.
pub fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), DataError> {
    let mut file = fs::File::create(path).map_err(|e| DataError::io(path, e))?;
    file.write_all(bytes).map_err(|e| DataError::io(path, e))?;
    file.sync_all().map_err(|e| DataError::io(path, e))
}

/// A folder written as a hidden sibling of its target and put in place whole by
/// [`commit`](Self::commit): readers of the target see the old folder or the complete new
/// one, never a mix.
///
/// An existing target is replaced only at the commit. On Linux the two folders are swapped
/// in one step (`renameat2(RENAME_EXCHANGE)`), so the target path is never empty; elsewhere
/// (or on a file system that cannot swap) the old folder is first renamed aside to
/// `.NAME.PID-N.old`, and restored if the new one cannot be moved in. Either way the old
/// folder is then deleted, with everything in it. Dropping an uncommitted `StagedDir`
/// deletes the temporary folder.
#[derive(Debug)]
pub struct StagedDir {
    target: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// Creates the temporary folder beside `target` (and `target`'s parent folders). An
    /// existing `target` must be a folder; it is not touched until the commit.
    ///
    /// # Errors
    /// [`DataError::InvalidArgument`] if `target` exists and is not a folder; [`DataError::Io`].
    pub fn create(target: &Path) -> Result<Self, DataError> {
        if target.file_name().is_none() {
            return Err(DataError::invalid(format!(
                "{}: the output folder needs a name (not `.`, `..` or `/`)",
                target.display()
            )));
        }
        if fs::symlink_metadata(target).is_ok_and(|m| !m.is_dir()) {
            return Err(DataError::invalid(format!(
                "{} exists and is not a folder: pick another output folder or remove it",
                target.display()
            )));
        }
        let parent = parent_of(target);
        fs::create_dir_all(parent).map_err(|e| DataError::io(parent, e))?;
        let tmp = sibling(target, "tmp");
        {
            let mut list = pending();
            fs::create_dir(&tmp).map_err(|e| DataError::io(&tmp, e))?;
            list.push(tmp.clone());
        }
        Ok(Self {
            target: target.to_owned(),
            tmp,
            committed: false,
        })
    }

    /// The temporary folder to write into.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Where the folder goes at the commit.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Syncs the temporary folder and its subfolders, puts it in place of the target
    /// (replacing an existing target folder), syncs the parent folder and deletes the old
    /// folder.
    ///
    /// # Errors
    /// [`DataError::Io`]; the target is then as it was before (the old folder, or none).
    pub fn commit(mut self) -> Result<(), DataError> {
        sync_tree(&self.tmp)?;
        let old = {
            let mut list = pending();
            let old = swap_into_place(&self.tmp, &self.target, &mut list)?;
            if old.as_deref() != Some(self.tmp.as_path()) {
                forget(&mut list, &self.tmp);
            }
            self.committed = true;
            old
        };
        sync_dir(parent_of(&self.target))?;
        if let Some(old) = old {
            // Still listed, so an interruption while deleting it finishes the deletion.
            remove_path(&old);
            forget(&mut pending(), &old);
        }
        Ok(())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        let mut list = pending();
        if list.contains(&self.tmp) {
            remove_path(&self.tmp);
            forget(&mut list, &self.tmp);
        }
    }
}

/// Syncs every folder under `dir` (files written with [`write_synced`] or
/// [`write_atomic`] are synced already).
fn sync_tree(dir: &Path) -> Result<(), DataError> {
    for entry in fs::read_dir(dir).map_err(|e| DataError::io(dir, e))? {
        let entry = entry.map_err(|e| DataError::io(dir, e))?;
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            sync_tree(&entry.path())?;
        }
    }
    sync_dir(dir)
}

/// Moves `tmp` to `target` and returns where the old target folder went (listed in `list`),
/// if there was one. Called with the registry locked.
fn swap_into_place(
    tmp: &Path,
    target: &Path,
    list: &mut Vec<PathBuf>,
) -> Result<Option<PathBuf>, DataError> {
    if fs::symlink_metadata(target).is_err() {
        fs::rename(tmp, target).map_err(|e| DataError::io(target, e))?;
        return Ok(None);
    }
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        match renameat_with(CWD, tmp, CWD, target, RenameFlags::EXCHANGE) {
            // `tmp` now holds the old folder; it stays listed until deleted.
            Ok(()) => return Ok(Some(tmp.to_owned())),
            // No swap on this file system (or kernel): fall back to two renames.
            Err(e) if e == rustix::io::Errno::INVAL || e == rustix::io::Errno::NOSYS => {}
            Err(e) => return Err(DataError::io(target, e.into())),
        }
    }
    let old = sibling(target, "old");
    fs::rename(target, &old).map_err(|e| DataError::io(target, e))?;
    list.push(old.clone());
    if let Err(e) = fs::rename(tmp, target) {
        let _ = fs::rename(&old, target);
        forget(list, &old);
        return Err(DataError::io(target, e));
    }
    Ok(Some(old))
}

/// What [`abandon_unfinished`] did; while it is alive no temporary file or folder can be
/// created or committed, so hold it until the process exits.
#[derive(Debug)]
#[must_use = "dropping it lets other threads write again"]
pub struct Abandoned {
    removed: Vec<PathBuf>,
    _lock: MutexGuard<'static, Vec<PathBuf>>,
}

impl Abandoned {
    /// The temporary files and folders that were removed.
    pub fn removed(&self) -> &[PathBuf] {
        &self.removed
    }
}

/// Removes every temporary file and folder of this process that is not yet in place, and
/// blocks every other thread's atomic writes and commits while the returned guard lives.
///
/// For a Ctrl-C handler that then exits the process: each output is either the old one or
/// the complete new one, and no hidden temporary is left. A commit that is under way
/// finishes first (it holds the same lock), so its output is the complete new one; an old
/// folder it was deleting is deleted here.
pub fn abandon_unfinished() -> Abandoned {
    let mut list = pending();
    let removed = std::mem::take(&mut *list);
    for path in &removed {
        remove_path(path);
    }
    Abandoned {
        removed,
        _lock: list,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "floor-io-atomic-{name}-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn hidden(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = temp_dir("fail");
        let path = dir.join("x.fmap");
        write_bytes_atomic(&path, b"old contents").unwrap();
        let err = write_atomic(&path, |w| {
            w.write_all(b"half of the new")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("disk full"), "{err}");
        assert!(
            err.to_string().contains(".x.fmap."),
            "names the temp: {err}"
        );
        assert_eq!(fs::read(&path).unwrap(), b"old contents");
        assert_eq!(hidden(&dir), Vec::<String>::new());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_panic_in_the_writer_leaves_no_temporary() {
        let dir = temp_dir("panic");
        let path = dir.join("w.fgcn");
        write_bytes_atomic(&path, b"weights").unwrap();
        let p = path.clone();
        let outcome = std::panic::catch_unwind(move || {
            let _ = write_atomic(&p, |w| {
                w.write_all(b"partial")?;
                panic!("writer bug");
            });
        });
        assert!(outcome.is_err());
        assert_eq!(fs::read(&path).unwrap(), b"weights");
        assert_eq!(hidden(&dir), Vec::<String>::new());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_folder_is_named_in_the_error() {
        let dir = temp_dir("missing");
        let path = dir.join("no/such/dir/x.fmap");
        let err = write_bytes_atomic(&path, b"x").unwrap_err().to_string();
        assert!(err.contains("no/such/dir"), "{err}");
        assert!(
            !err.contains(".tmp"),
            "names the folder, not the temporary: {err}"
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_staged_folder_replaces_the_old_one_only_at_the_commit() {
        let dir = temp_dir("staged");
        let target = dir.join("set");
        fs::create_dir_all(target.join("images")).unwrap();
        fs::write(target.join("images/a.png"), b"old a").unwrap();
        fs::write(target.join("index"), b"old").unwrap();

        let staged = StagedDir::create(&target).unwrap();
        fs::create_dir(staged.path().join("images")).unwrap();
        write_synced(&staged.path().join("images/a.png"), b"new a").unwrap();
        // Not committed yet: the old folder is whole.
        assert_eq!(fs::read(target.join("images/a.png")).unwrap(), b"old a");
        write_synced(&staged.path().join("index"), b"new").unwrap();
        staged.commit().unwrap();

        assert_eq!(fs::read(target.join("images/a.png")).unwrap(), b"new a");
        assert_eq!(fs::read(target.join("index")).unwrap(), b"new");
        assert_eq!(hidden(&dir), Vec::<String>::new());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_abandoned_staged_folder_leaves_the_old_one_intact() {
        let dir = temp_dir("abandon");
        let target = dir.join("set");
        fs::create_dir_all(&target).unwrap();
        fs::write(target.join("index"), b"old").unwrap();
        {
            let staged = StagedDir::create(&target).unwrap();
            write_synced(&staged.path().join("index"), b"half").unwrap();
            assert_eq!(hidden(&dir).len(), 1);
            // Dropped: an error or an interruption before the commit.
        }
        assert_eq!(fs::read(target.join("index")).unwrap(), b"old");
        assert_eq!(hidden(&dir), Vec::<String>::new());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_file_in_the_way_of_a_staged_folder_is_refused() {
        let dir = temp_dir("file");
        let target = dir.join("set");
        fs::write(&target, b"a file").unwrap();
        let err = StagedDir::create(&target).unwrap_err().to_string();
        assert!(err.contains("not a folder"), "{err}");
        assert_eq!(fs::read(&target).unwrap(), b"a file");
        fs::remove_dir_all(&dir).unwrap();
    }
}
