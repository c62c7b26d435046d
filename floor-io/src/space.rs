//! What a large write may use: free disk space and available memory (Linux), so a command
//! can refuse up front instead of failing hours in.

use std::path::Path;

/// Bytes an unprivileged process may still write on the file system holding `path` (or its
/// nearest existing parent folder); `None` where it cannot be told (not Linux, or `statvfs`
/// failed).
pub fn available_disk(path: &Path) -> Option<u64> {
    let existing = path
        .ancestors()
        .find(|p| p.exists())
        .unwrap_or(Path::new("."));
    let existing = if existing.as_os_str().is_empty() {
        Path::new(".")
    } else {
        existing
    };
    #[cfg(target_os = "linux")]
    {
        let s = rustix::fs::statvfs(existing).ok()?;
        Some(s.f_bavail.saturating_mul(s.f_frsize))
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = existing;
        None
    }
}

/// Memory the system can still give without swapping (`MemAvailable` of `/proc/meminfo`),
/// bytes; `None` where it cannot be told.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line
        .trim_start_matches("MemAvailable:")
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kib.saturating_mul(1024))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn linux_reports_disk_and_memory() {
        let disk = available_disk(&std::env::temp_dir().join("no/such/folder")).unwrap();
        assert!(disk > 0);
        assert!(available_memory().unwrap() > 1 << 20);
    }
}
