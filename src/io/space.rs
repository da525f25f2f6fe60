//! Room on disk: whether a folder can be written, and whether a file of a given size fits
//! the free space, asked before the work that would need it.

use crate::error::{Error, Result};
use std::path::Path;

/// Bytes free to an unprivileged writer on the file system of `dir` (None where the file
/// system does not say).
pub fn free_bytes(dir: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a NUL-terminated path and `s` a properly sized out-parameter.
    if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
        return None;
    }
    Some((s.f_bavail as u64).saturating_mul(s.f_frsize as u64))
}

/// Kilobytes or megabytes, for messages.
pub fn human(bytes: u64) -> String {
    if bytes >= 10 << 20 {
        format!("{:.0} MB", bytes as f64 / 1e6)
    } else {
        format!("{:.0} kB", bytes as f64 / 1e3)
    }
}

/// Free space in `dir` for a file of about `bytes` (with a tenth to spare), else an error
/// made by `err` from a one-line description.
pub fn ensure_room(dir: &Path, bytes: u64, err: impl Fn(String) -> Error) -> Result<()> {
    let need = bytes + bytes / 10;
    match free_bytes(dir) {
        Some(free) if free < need => Err(err(format!(
            "{} free on its file system, {} needed",
            human(free),
            human(need)
        ))),
        _ => Ok(()),
    }
}

/// Whether files can be created in `dir` (which exists): create and remove a probe file.
/// Permission bits alone do not say it (root ignores them; read-only mounts do not show
/// in them).
pub fn probe_writable(dir: &Path) -> std::io::Result<()> {
    let probe = dir.join(format!(".granpack-probe-{}", std::process::id()));
    std::fs::write(&probe, b"granpack")?;
    std::fs::remove_file(&probe)
}

/// Remove `path` if it exists, ignoring a file that is already gone.
pub fn remove_if_present(path: &Path) {
    if let Err(e) = std::fs::remove_file(path) {
        if e.kind() != std::io::ErrorKind::NotFound {
            log::warn!("{}: cannot remove: {e}", path.display());
        }
    }
}
