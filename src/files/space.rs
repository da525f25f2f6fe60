//! Room on disk: whether a folder can be written, and whether a file of a given size fits
//! the free space, asked before the work that would need it.

use crate::error::{Error, Result};
use std::path::Path;

/// Bytes free to an unprivileged writer on the file system of `dir` (None where the file
/// system does not say).
pub fn free_bytes(dir: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    // SAFETY: statvfs is a plain C struct of integers, for which all-zero bytes are valid.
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

/// A file's identity: device and inode.
pub type FileId = (u64, u64);

/// The identity of the file `path` names, symlinks followed.
pub fn file_id(path: &Path) -> Option<FileId> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// The identity of `path` itself (a symlink is not followed), and whether it is a
/// regular file.
pub fn entry_id(path: &Path) -> Option<(FileId, bool)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::symlink_metadata(path)
        .ok()
        .map(|m| ((m.dev(), m.ino()), m.is_file()))
}

/// Remove `path` if it exists, ignoring a file that is already gone.
pub fn remove_if_present(path: &Path) {
    if let Err(e) = std::fs::remove_file(path) {
        if e.kind() != std::io::ErrorKind::NotFound {
            log::warn!("{}: cannot remove: {e}", path.display());
        }
    }
}

/// Allocate `bytes` of disk for the file at `path` (open elsewhere, by HDF5), so that its
/// writes cannot meet a full disk or quota: HDF5 does not recover from a failed flush
/// (the file can then not be closed, and in parallel the ranks fall out of step).
pub fn reserve(path: &Path, bytes: u64) -> std::result::Result<(), String> {
    use std::os::unix::io::AsRawFd;
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| e.to_string())?;
    // SAFETY: a valid open descriptor; posix_fallocate only extends the allocation.
    match unsafe { libc::posix_fallocate(f.as_raw_fd(), 0, bytes as libc::off_t) } {
        0 => Ok(()),
        err => Err(format!(
            "cannot allocate {} on disk: {}",
            human(bytes),
            std::io::Error::from_raw_os_error(err)
        )),
    }
}

/// Set when HDF5 kept a file it failed to write open (see [`hdf5_unusable`]).
static HDF5_UNUSABLE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Record that HDF5 could not close a file after a failed write.
pub fn mark_hdf5_unusable() {
    HDF5_UNUSABLE.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// True after a failed write that HDF5 could not close: the process must then end with
/// `libc::_exit` (every rank alike), since MPI_Finalize would crash inside HDF5 trying to
/// close that file again.
pub fn hdf5_unusable() -> bool {
    HDF5_UNUSABLE.load(std::sync::atomic::Ordering::SeqCst)
}
