//! Files as the operating system gives them, below every layer that reads or writes
//! one: input files as untrusted (`input`: regular files of bounded size, read before they
//! are trusted), a bed to start from streamed row by row (`bed`, its text forms in
//! `bed_text`), comma-separated records (`csv`), room on disk and file identities (`space`).

pub mod bed;
mod bed_text;
pub mod csv;
pub mod input;
pub mod space;

/// A fresh, empty folder for a unit test of the file modules (`name` tells the
/// tests apart, the process id the test runs).
#[cfg(test)]
pub(crate) fn test_folder(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("granpack-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
