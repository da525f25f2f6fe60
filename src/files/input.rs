//! Input files as untrusted: a config, a particle file or a checkpoint must be a regular
//! file of a size a scene can need, checked before it is opened. A device (`/dev/zero`)
//! would be read without end, a FIFO would block the open, a folder is no file, and a
//! symlink loop is named as one rather than as a missing file.

use crate::error::{Error, Result};
use crate::files::space::human;
use std::io::Read;
use std::path::Path;

/// Largest config file: 10⁶ explicit rows of about 250 bytes each. A bed beyond that
/// belongs in a particle file, not in TOML.
pub const MAX_CONFIG_BYTES: u64 = 256 << 20;
/// Largest text dump `analyse` reads (it is read whole): 10⁸ rows of about 80 bytes.
pub const MAX_DUMP_BYTES: u64 = 8 << 30;

/// The size of the regular file at `path` (symlinks followed), or one line naming what
/// is wrong; `what` names the file's role in messages ("config file", "checkpoint").
pub fn regular_file(path: &Path, what: &str, max_bytes: Option<u64>) -> Result<u64> {
    let shown = path.display();
    let meta = std::fs::metadata(path).map_err(|e| {
        let why = match e.raw_os_error() {
            Some(libc::ELOOP) => "a symlink loop (its links lead back to themselves)".into(),
            _ if e.kind() == std::io::ErrorKind::NotFound => {
                match std::fs::symlink_metadata(path) {
                    Ok(_) => "a symlink to nothing (its target does not exist)".into(),
                    Err(_) => "no such file".into(),
                }
            }
            _ => e.to_string(),
        };
        Error::input(format!("{shown}: cannot read {what}: {why}"))
    })?;
    if meta.is_dir() {
        return Err(Error::input(format!(
            "{shown}: cannot read {what}: a folder, not a file"
        )));
    }
    if !meta.is_file() {
        return Err(Error::input(format!(
            "{shown}: cannot read {what}: not a regular file (a device, FIFO or socket); give a file"
        )));
    }
    if let Some(max) = max_bytes.filter(|&m| meta.len() > m) {
        return Err(Error::input(format!(
            "{shown}: {what} of {}, more than the {} a scene can need",
            human(meta.len()),
            human(max)
        )));
    }
    Ok(meta.len())
}

/// The bytes of the regular file at `path`, at most `max_bytes` of them (a file that
/// grows past the limit while it is read is refused too).
pub fn read_bytes(path: &Path, what: &str, max_bytes: u64) -> Result<Vec<u8>> {
    let size = regular_file(path, what, Some(max_bytes))?;
    let cannot =
        |e: std::io::Error| Error::input(format!("{}: cannot read {what}: {e}", path.display()));
    let file = std::fs::File::open(path).map_err(cannot)?;
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > max_bytes {
        return Err(Error::input(format!(
            "{}: {what} grew past {} while it was read",
            path.display(),
            human(max_bytes)
        )));
    }
    Ok(bytes)
}

/// The text of the regular file at `path` (see [`read_bytes`]), which must be UTF-8.
pub fn read_text(path: &Path, what: &str, max_bytes: u64) -> Result<String> {
    String::from_utf8(read_bytes(path, what, max_bytes)?).map_err(|e| {
        Error::input(format!(
            "{}: cannot read {what}: not UTF-8 text (byte {})",
            path.display(),
            e.utf8_error().valid_up_to()
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_folders_loops_and_large_files_are_refused() {
        let dir = crate::files::test_folder("input");
        let err = |p: &Path, max: u64| read_bytes(p, "config file", max).unwrap_err().to_string();
        assert!(err(Path::new("/dev/zero"), 1 << 20).contains("not a regular file"));
        assert!(err(&dir, 1 << 20).contains("a folder, not a file"));
        let fifo = dir.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: `c` is a NUL-terminated path that outlives the call.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        // Refused before the open, which would block until a writer came.
        assert!(err(&fifo, 1 << 20).contains("not a regular file"));
        let looped = dir.join("latest.h5");
        std::os::unix::fs::symlink("latest.h5", &looped).unwrap();
        assert!(
            err(&looped, 1 << 20).contains("symlink loop"),
            "{}",
            err(&looped, 1)
        );
        let dangling = dir.join("dangling");
        std::os::unix::fs::symlink("nowhere", &dangling).unwrap();
        assert!(err(&dangling, 1 << 20).contains("symlink to nothing"));
        assert!(err(&dir.join("absent"), 1 << 20).contains("no such file"));
        let big = dir.join("big.toml");
        std::fs::write(&big, vec![b'#'; 2000]).unwrap();
        assert!(err(&big, 1000).contains("more than the 1 kB a scene can need"));
        assert_eq!(read_bytes(&big, "config file", 2000).unwrap().len(), 2000);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
