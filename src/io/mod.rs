//! Output files: final.h5 (HDF5) and stats.json, written so that a failure never
//! destroys earlier results (temporary name, then rename).

pub mod checkpoint;
pub mod hdf5_out;
pub mod particles;
pub mod stats;
pub mod xdmf;

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Files a run writes into its output folder; their presence marks earlier results.
pub const RESULT_FILES: [&str; 2] = ["final.h5", "stats.json"];

/// Make sure `dir` can take a new run's results without overwriting earlier ones
/// (unless `overwrite`), creating it if needed.
pub fn prepare_out_dir(dir: &Path, overwrite: bool) -> Result<()> {
    if !overwrite {
        for f in RESULT_FILES {
            if dir.join(f).exists() {
                return Err(Error::input(format!(
                    "--out {}: already holds results of an earlier run ({f}); choose another --out or pass --overwrite",
                    dir.display()
                )));
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| {
        Error::input(format!(
            "--out {}: cannot create folder: {e}",
            dir.display()
        ))
    })
}

/// A temporary sibling of `path`, renamed over it by [`commit`].
pub fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Rename a finished temporary file onto its final name.
pub fn commit(tmp: &Path, path: &Path) -> Result<()> {
    std::fs::rename(tmp, path)
        .map_err(|e| Error::run(format!("{}: cannot rename into place: {e}", path.display())))
}
