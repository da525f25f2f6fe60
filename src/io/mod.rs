//! Output files and the results folder: final.h5 (HDF5), stats.json, checkpoints, the
//! side outputs series.csv and trace.txt, and the rules that keep a user's earlier
//! results: a folder holding granpack output is refused unless `--overwrite`, files are
//! written under temporary names and renamed, and the pair final.h5 + stats.json is
//! replaced together or not at all.

pub mod checkpoint;
pub mod collective;
pub mod hdf5_out;
pub mod input;
pub mod particles;
pub mod series;
pub mod space;
pub mod stats;
pub mod trace;
pub mod xdmf;

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The final results of a run: replaced together ([`commit_all`]).
pub const RESULT_FILES: [&str; 2] = ["final.h5", "stats.json"];

/// Side outputs a run writes besides its results and checkpoints.
const SIDE_FILES: [&str; 4] = ["final.xmf", "series.csv", "trace.txt", checkpoint::LATEST];

/// Whether `file_name` is something granpack writes into a results folder (its temporary
/// files included).
pub fn is_output_name(file_name: &str) -> bool {
    let base = file_name.strip_suffix(".tmp").unwrap_or(file_name);
    let base = base.strip_suffix(".prev").unwrap_or(base);
    RESULT_FILES.contains(&base)
        || SIDE_FILES.contains(&base)
        || checkpoint::is_checkpoint_name(base)
}

/// The granpack outputs in `dir`, sorted by name (empty if `dir` does not exist).
pub fn outputs_in(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| is_output_name(n))
        .collect();
    found.sort();
    found
}

/// How a run may use its folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FolderUse {
    /// A new run: the folder must hold no granpack output.
    Fresh,
    /// A restart into the folder of the run it continues: its checkpoints and side outputs
    /// are this run's own; only finished results (final.h5, stats.json) need --overwrite.
    Continue,
}

/// Make sure `dir` can take a run's outputs without destroying earlier results (unless
/// `overwrite`), creating it if needed, and that it can be written and holds `need_bytes`.
/// Input errors (exit 2), before any step is taken.
pub fn prepare_out_dir(
    dir: &Path,
    overwrite: bool,
    usage: FolderUse,
    need_bytes: u64,
) -> Result<()> {
    let shown = dir.display();
    if dir.as_os_str().is_empty() {
        return Err(Error::input(
            "--out: an empty folder name (it would write into the current folder); give a folder, e.g. --out out/run1",
        ));
    }
    if dir.canonicalize().is_ok_and(|d| d.parent().is_none()) {
        return Err(Error::input(format!(
            "--out {shown}: the root of the file system is not a results folder; give a folder, e.g. --out out/run1"
        )));
    }
    if !overwrite {
        let found = outputs_in(dir);
        let blocking: Vec<&String> = match usage {
            FolderUse::Fresh => found.iter().collect(),
            FolderUse::Continue => found
                .iter()
                .filter(|n| RESULT_FILES.contains(&n.as_str()))
                .collect(),
        };
        if let Some(first) = blocking.first() {
            let more = match blocking.len() {
                1 => String::new(),
                k => format!(" and {} more", k - 1),
            };
            return Err(Error::input(format!(
                "--out {shown}: already holds results of an earlier run ({first}{more}); choose another --out or pass --overwrite"
            )));
        }
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::input(format!("--out {shown}: cannot create folder: {e}")))?;
    space::probe_writable(dir)
        .map_err(|e| Error::input(format!("--out {shown}: cannot write into the folder: {e}")))?;
    space::ensure_room(dir, need_bytes, |m| {
        Error::input(format!(
            "--out {shown}: no room for a checkpoint of this run: {m} (free some space or choose another --out)"
        ))
    })
}

/// Write `text` to stdout in one call and flush it: a stdout that cannot take it (a full
/// disk, a pipe whose reader has gone) is an error of the command (exit 1), not a panic.
pub fn print_stdout(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| Error::run(format!("stdout: cannot write: {e}")))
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

/// Rename several finished temporary files onto their final names, all or none: the
/// files they replace are kept under a second name until every rename succeeded, and put
/// back if one fails. The temporary files are gone afterwards in every case.
pub fn commit_all(files: &[(PathBuf, PathBuf)]) -> Result<()> {
    // `final.h5.prev.tmp`: a granpack output name, never a user's file.
    let backup = |p: &Path| {
        let mut name = p.file_name().unwrap_or_default().to_os_string();
        name.push(".prev");
        temp_path(&p.with_file_name(name))
    };
    let mut kept = Vec::new();
    let mut result = Ok(());
    for (_, path) in files {
        if path.exists() {
            let old = backup(path);
            space::remove_if_present(&old);
            // A hard link costs nothing; a file system without them gets a copy.
            let kept_copy =
                std::fs::hard_link(path, &old).or_else(|_| std::fs::copy(path, &old).map(|_| ()));
            if let Err(e) = kept_copy {
                result = Err(Error::run(format!(
                    "{}: cannot keep the earlier file: {e}",
                    path.display()
                )));
                break;
            }
            kept.push((old, path.clone()));
        }
    }
    let mut done = Vec::new();
    if result.is_ok() {
        for (tmp, path) in files {
            if let Err(e) = commit(tmp, path) {
                result = Err(e);
                break;
            }
            done.push(path.clone());
        }
    }
    if result.is_err() {
        // Undo: the earlier files back, the new ones that had no earlier file away.
        for path in &done {
            if !kept.iter().any(|(_, p)| p == path) {
                space::remove_if_present(path);
            }
        }
        for (old, path) in &kept {
            if let Err(e) = std::fs::rename(old, path) {
                // Keep the only copy under its second name, and say where it is.
                let shown = result
                    .as_ref()
                    .err()
                    .map(|r| r.to_string())
                    .unwrap_or_default();
                result = Err(Error::run(format!(
                    "{shown}; the earlier {} could not be put back ({e}) and is kept as {}",
                    path.display(),
                    old.display()
                )));
            }
        }
        for (tmp, _) in files {
            space::remove_if_present(tmp);
        }
        return result;
    }
    for (old, _) in &kept {
        space::remove_if_present(old);
    }
    result
}
