//! Output files and the results folder: final.h5 (HDF5), stats.json, checkpoints, the
//! side outputs series.csv and trace.txt, and the rules that keep a user's earlier
//! results: one job at a time in a folder ([`lock`]), a folder holding granpack output
//! refused unless `--overwrite`, files written under temporary names and renamed, the
//! results and the side outputs they replace renamed together or not at all, also
//! against kill -9 ([`commit`], [`side`]). Input files are read as untrusted ([`input`]).

pub mod checkpoint;
pub mod collective;
pub mod commit;
pub mod hdf5_out;
pub mod lock;
pub mod particles;
pub mod series;
pub mod side;
pub mod stats;
pub mod trace;
pub mod xdmf;

use crate::error::{Error, Result};
use crate::files::space;
use lock::FolderLock;
use std::path::{Path, PathBuf};

/// The final results of a run: replaced together ([`commit::commit`]).
pub const RESULT_FILES: [&str; 2] = ["final.h5", "stats.json"];

/// Side outputs a run writes besides its results and checkpoints.
const SIDE_FILES: [&str; 4] = ["final.xmf", side::SERIES, side::TRACE, checkpoint::LATEST];

/// Whether `file_name` is something granpack writes into a results folder (its temporary
/// and pending files included).
pub fn is_output_name(file_name: &str) -> bool {
    let base = file_name.strip_suffix(".tmp").unwrap_or(file_name);
    let base = base.strip_suffix(".prev").unwrap_or(base);
    let base = base.strip_suffix(side::PENDING).unwrap_or(base);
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

/// Make sure `dir` can take a job's outputs without destroying earlier results (unless
/// `overwrite`): create it if needed, take its lock for `command` (held until the job
/// ends), put right what a killed job left there, and check that it can be written and
/// holds `need_bytes`. Input errors (exit 2), before any step is taken.
pub fn prepare_out_dir(
    dir: &Path,
    overwrite: bool,
    usage: FolderUse,
    need_bytes: u64,
    command: &str,
) -> Result<FolderLock> {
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
    if std::fs::metadata(dir).is_ok_and(|m| !m.is_dir()) {
        return Err(Error::input(format!(
            "--out {shown}: exists and is not a folder; give a folder"
        )));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::input(format!("--out {shown}: cannot create folder: {e}")))?;
    space::probe_writable(dir)
        .map_err(|e| Error::input(format!("--out {shown}: cannot write into the folder: {e}")))?;
    let lock = FolderLock::acquire(dir, command)?;
    if let Some(dead) = lock.describe_dead() {
        log::warn!("--out {shown}: the last job in this folder, {dead}, did not end (killed?)");
    }
    let recovered = commit::recover(dir)?;
    if let Some((how, names)) = &recovered.replacement {
        log::warn!(
            "--out {shown}: {how} the replacement of {} that a killed job left half done",
            names.join(", ")
        );
    }
    if !recovered.removed.is_empty() {
        log::warn!(
            "--out {shown}: removed what killed jobs left: {}",
            recovered.removed.join(", ")
        );
    }
    not_folders(dir)?;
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
    space::ensure_room(dir, need_bytes, |m| {
        Error::input(format!(
            "--out {shown}: no room for a checkpoint of this run: {m} (free some space or choose another --out)"
        ))
    })?;
    Ok(lock)
}

/// The names a job writes must not be folders (or anything but files and granpack's
/// link): the renames at the end would fail after every step. Their temporary and
/// second names neither (a dead job's temporary files are gone by now).
fn not_folders(dir: &Path) -> Result<()> {
    let names = RESULT_FILES.iter().chain(&SIDE_FILES).flat_map(|n| {
        [
            n.to_string(),
            format!("{n}{}", side::PENDING),
            format!("{n}.tmp"),
            format!("{n}.prev.tmp"),
        ]
    });
    for name in names {
        let path = dir.join(&name);
        let Ok(m) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        if !(m.is_file() || m.file_type().is_symlink() && name == checkpoint::LATEST) {
            let what = if m.is_dir() {
                "a folder"
            } else {
                "not a regular file"
            };
            return Err(Error::input(format!(
                "--out {}: {} is {what}, and a run writes a file of that name; move it away or choose another --out",
                dir.display(),
                path.display()
            )));
        }
    }
    Ok(())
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

/// A temporary sibling of `path`, renamed over it by [`rename_into_place`] or [`commit::commit`].
pub fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Rename a finished temporary file onto its final name.
pub fn rename_into_place(tmp: &Path, path: &Path) -> Result<()> {
    std::fs::rename(tmp, path)
        .map_err(|e| Error::run(format!("{}: cannot rename into place: {e}", path.display())))
}
