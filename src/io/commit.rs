//! Replacing a run's results together or not at all, also against kill -9, and putting
//! a folder right after a job that was killed in it.
//!
//! [`commit`] renames finished temporary files onto their names (final.h5, stats.json,
//! final.xmf, and the side outputs a run replaces) in steps that a killed process can
//! leave at any point:
//! 1. each earlier file is kept under a second name, `NAME.prev.tmp` (a hard link);
//! 2. the journal `DIR/.granpack.commit` is written (atomically): from here on the
//!    replacement is decided, and finishing it is the way out;
//! 3. the renames (and removals);
//! 4. the second names are removed, then the journal.
//!
//! [`recover`] runs when a job takes a folder's lock (so no other job writes there): with
//! a journal it finishes the renames (or, after a failed rename, puts the earlier files
//! back); without one, the replacement never began, and the earlier files are kept. Then
//! the temporary files of dead jobs (a checkpoint cut short, a link being moved) go.

use super::temp_path;
use crate::error::{Error, Result};
use crate::files::space::remove_if_present;
use std::path::{Path, PathBuf};

/// The journal of a replacement in progress (hidden; not a granpack output).
pub const JOURNAL: &str = ".granpack.commit";

/// One file of a replacement: `tmp` renamed onto `path`, or (`tmp` None) `path` removed.
#[derive(Debug, Clone, PartialEq)]
pub struct Change {
    pub tmp: Option<PathBuf>,
    pub path: PathBuf,
}

impl Change {
    pub fn rename(tmp: PathBuf, path: PathBuf) -> Change {
        Change {
            tmp: Some(tmp),
            path,
        }
    }
    pub fn remove(path: PathBuf) -> Change {
        Change { tmp: None, path }
    }
}

/// Where `path` is kept while it is being replaced: `final.h5.prev.tmp` (a granpack
/// output name, never a user's file).
pub fn backup_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".prev");
    temp_path(&path.with_file_name(name))
}

/// Fault injection for the kill tests: `GRANPACK_FAULT=commit-kill:K` kills the process
/// (SIGKILL, as an out-of-memory kill) at stage K of [`commit`]: 1 after the earlier
/// files are kept, 2 after the journal, 3 after the first rename, 4 after the last, 5
/// after the second names are removed.
fn kill_at(stage: u32) {
    if super::checkpoint::fault("commit-kill").and_then(|k| k.parse().ok()) == Some(stage) {
        // SAFETY: raising a signal at ourselves.
        unsafe { libc::raise(libc::SIGKILL) };
    }
}

/// A file's content on disk before the journal says it is the result.
fn sync_file(path: &Path) -> std::io::Result<()> {
    std::fs::File::open(path)?.sync_all()
}

fn sync_dir(dir: &Path) {
    // Best effort: a folder that cannot be opened for syncing is still consistent.
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// The journal's text: `STATE` on the first line (commit, abort), then one line per
/// change: `rename TMP NAME EARLIER` or `remove NAME EARLIER`, names within the folder,
/// EARLIER 1 if the name held a file before.
fn journal_text(state: &str, changes: &[Change], earlier: &[bool]) -> String {
    let name = |p: &Path| {
        p.file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned()
    };
    let mut text = format!("{state}\n");
    for (c, &e) in changes.iter().zip(earlier) {
        let e = e as u8;
        match &c.tmp {
            Some(t) => text += &format!("rename {} {} {e}\n", name(t), name(&c.path)),
            None => text += &format!("remove {} {e}\n", name(&c.path)),
        }
    }
    text
}

fn write_journal(dir: &Path, text: &str) -> std::io::Result<()> {
    let path = dir.join(JOURNAL);
    let tmp = temp_path(&path);
    std::fs::write(&tmp, text)?;
    sync_file(&tmp)?;
    std::fs::rename(&tmp, &path)?;
    sync_dir(dir);
    Ok(())
}

/// Replace the files of `changes` (all in `dir`) together: every temporary file renamed
/// onto its name and every removal done, or, on an error, the folder as it was, the
/// temporary files still under their names (for the caller to remove or keep: a pending
/// series is the run's own). If even the undo failed, the journal stays (see
/// [`in_progress`]) and the temporary files must stay with it: the next job's
/// [`recover`] finishes the undo from them.
pub fn commit(dir: &Path, changes: &[Change]) -> Result<()> {
    let io = |what: &Path, e: std::io::Error| {
        Error::run(format!("{}: cannot replace: {e}", what.display()))
    };
    let result = (|| {
        for c in changes {
            if let Some(t) = &c.tmp {
                sync_file(t).map_err(|e| io(t, e))?;
            }
        }
        let mut earlier = Vec::new();
        for c in changes {
            let had = std::fs::symlink_metadata(&c.path).is_ok();
            if had {
                let kept = backup_path(&c.path);
                remove_if_present(&kept);
                // A hard link costs nothing; a file system without them gets a copy.
                std::fs::hard_link(&c.path, &kept)
                    .or_else(|_| std::fs::copy(&c.path, &kept).map(|_| ()))
                    .map_err(|e| {
                        Error::run(format!(
                            "{}: cannot keep the earlier file: {e}",
                            c.path.display()
                        ))
                    })?;
            }
            earlier.push(had);
        }
        kill_at(1);
        write_journal(dir, &journal_text("commit", changes, &earlier))
            .map_err(|e| io(&dir.join(JOURNAL), e))?;
        kill_at(2);
        Ok(earlier)
    })();
    let earlier = match result {
        Ok(e) => e,
        Err(e) => {
            // Nothing was replaced yet: drop the second names.
            for c in changes {
                remove_if_present(&backup_path(&c.path));
            }
            return Err(e);
        }
    };
    for (k, c) in changes.iter().enumerate() {
        let done = match &c.tmp {
            Some(t) => std::fs::rename(t, &c.path).map_err(|e| {
                Error::run(format!(
                    "{}: cannot rename into place: {e}",
                    c.path.display()
                ))
            }),
            None => match std::fs::remove_file(&c.path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io(&c.path, e)),
                _ => Ok(()),
            },
        };
        if let Err(e) = done {
            let _ = write_journal(dir, &journal_text("abort", changes, &earlier));
            return Err(match roll_back(dir, changes, &earlier) {
                Ok(()) => e,
                Err(more) => Error::run(format!("{e}; {more}")),
            });
        }
        if k == 0 {
            kill_at(3);
        }
    }
    kill_at(4);
    for c in changes {
        remove_if_present(&backup_path(&c.path));
    }
    kill_at(5);
    remove_if_present(&dir.join(JOURNAL));
    Ok(())
}

/// Whether `a` and `b` are the same file (hard links of one inode).
fn same_file(a: &Path, b: &Path) -> bool {
    let id = |p: &Path| crate::files::space::entry_id(p).map(|(id, _)| id);
    id(a).is_some_and(|x| id(b) == Some(x))
}

/// Undo a replacement: each new file renamed back to its temporary name and each
/// earlier file back from its second name, then the journal removed. Safe to repeat
/// after a kill at any point of it, since each change's state shows in its names: a
/// change not made has the earlier file at its name (the second name is a hard link of
/// it, and just goes); a change made has the new file there (and its temporary name
/// free); one half undone has its name free and its earlier file under the second name.
/// A rename that fails leaves that change as it is, the journal in place, and says so.
fn roll_back(dir: &Path, changes: &[Change], earlier: &[bool]) -> Result<()> {
    let mut lost = Vec::new();
    for (c, &had) in changes.iter().zip(earlier) {
        let kept = backup_path(&c.path);
        if let Some(t) = &c.tmp {
            // A file that had an earlier one and has lost its second name is undone
            // already (the earlier file went back under its name).
            let new_at_name = !t.exists() && c.path.exists();
            let made = if had {
                new_at_name && kept.exists() && !same_file(&c.path, &kept)
            } else {
                new_at_name
            };
            if made {
                if let Err(e) = std::fs::rename(&c.path, t) {
                    lost.push(format!(
                        "{} could not be moved back to {} ({e})",
                        c.path.display(),
                        t.display()
                    ));
                    continue;
                }
            }
        }
        if !kept.exists() {
            continue;
        }
        if c.path.exists() {
            // The name still holds the earlier file.
            remove_if_present(&kept);
        } else if let Err(e) = std::fs::rename(&kept, &c.path) {
            lost.push(format!(
                "the earlier {} could not be put back ({e}) and is kept as {}",
                c.path.display(),
                kept.display()
            ));
        }
    }
    if !lost.is_empty() {
        return Err(Error::run(lost.join("; ")));
    }
    remove_if_present(&dir.join(JOURNAL));
    Ok(())
}

/// Whether a replacement in `dir` is still recorded (its undo failed): its files must be
/// left for [`recover`].
pub fn in_progress(dir: &Path) -> bool {
    dir.join(JOURNAL).exists()
}

/// A journal read back: its state and changes.
fn parse_journal(dir: &Path, text: &str) -> Option<(String, Vec<Change>, Vec<bool>)> {
    let mut lines = text.lines();
    let state = lines.next()?.trim().to_string();
    let (mut changes, mut earlier) = (Vec::new(), Vec::new());
    for l in lines {
        let w: Vec<&str> = l.split_whitespace().collect();
        let plain = |n: &str| !n.contains('/') && n != ".." && n != ".";
        match w.as_slice() {
            ["rename", t, n, e] if plain(t) && plain(n) => {
                changes.push(Change::rename(dir.join(t), dir.join(n)));
                earlier.push(*e == "1");
            }
            ["remove", n, e] if plain(n) => {
                changes.push(Change::remove(dir.join(n)));
                earlier.push(*e == "1");
            }
            _ => return None,
        }
    }
    (state == "commit" || state == "abort").then_some((state, changes, earlier))
}

/// Temporary names of granpack's own in a folder: written under them and renamed, they
/// are left only by a job that died. (`*.pending` side outputs are not temporary: they
/// are an unfinished run's series, kept for its restart. Nor are the write probes of
/// jobs that are still to take the lock.)
fn is_stale_temp(name: &str) -> bool {
    let Some(base) = name.strip_suffix(".tmp") else {
        return false;
    };
    let base = base.strip_suffix(".prev").unwrap_or(base);
    super::is_output_name(base) || base == JOURNAL || base == super::side::OWNER
}

/// What [`recover`] did, for the job's log.
#[derive(Debug, Default, PartialEq)]
pub struct Recovered {
    /// "finished" or "rolled back", and the names of the replacement.
    pub replacement: Option<(String, Vec<String>)>,
    /// Temporary files removed.
    pub removed: Vec<String>,
}

/// Put `dir` right after a job that died in it (the caller holds the folder's lock): an
/// interrupted replacement finished or rolled back, earlier files kept under second
/// names put back, dead jobs' temporary files removed.
pub fn recover(dir: &Path) -> Result<Recovered> {
    let mut done = Recovered::default();
    let journal = dir.join(JOURNAL);
    if let Ok(text) = std::fs::read_to_string(&journal) {
        let (state, changes, earlier) = parse_journal(dir, &text).ok_or_else(|| {
            Error::input(format!(
                "{}: a damaged record of an interrupted replacement of results; compare final.h5 and stats.json with their *.prev.tmp copies, keep the pair you trust, and remove {}",
                journal.display(),
                journal.display()
            ))
        })?;
        let names = changes
            .iter()
            .map(|c| {
                c.path
                    .file_name()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        if state == "commit" {
            for c in &changes {
                match &c.tmp {
                    Some(t) if t.exists() => std::fs::rename(t, &c.path).map_err(|e| {
                        Error::run(format!(
                            "{}: cannot finish the interrupted replacement: {e}",
                            c.path.display()
                        ))
                    })?,
                    Some(_) => {}
                    None => remove_if_present(&c.path),
                }
            }
            for c in &changes {
                remove_if_present(&backup_path(&c.path));
            }
            remove_if_present(&journal);
            done.replacement = Some(("finished".into(), names));
        } else {
            roll_back(dir, &changes, &earlier)?;
            done.replacement = Some(("rolled back".into(), names));
        }
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(done);
    };
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for name in names.iter().filter(|n| is_stale_temp(n)) {
        let path = dir.join(name);
        if let Some(base) = name.strip_suffix(".prev.tmp") {
            // Kept before a replacement that never began: the file itself is the earlier
            // one (the copy goes), unless it is missing (the copy goes back).
            let original = dir.join(base);
            let file = std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_file());
            if file && !original.exists() && std::fs::rename(&path, &original).is_ok() {
                continue;
            }
        }
        if std::fs::remove_file(&path).is_ok() {
            done.removed.push(name.clone());
        }
    }
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(name: &str) -> PathBuf {
        crate::files::test_folder(&format!("commit-{name}"))
    }

    #[test]
    fn a_commit_replaces_renames_and_removes_and_leaves_nothing_behind() {
        let d = folder("ok");
        for (n, t) in [("final.h5", "old"), ("trace.txt", "old trace")] {
            std::fs::write(d.join(n), t).unwrap();
        }
        std::fs::write(d.join("final.h5.tmp"), "new").unwrap();
        std::fs::write(d.join("stats.json.tmp"), "new stats").unwrap();
        let changes = [
            Change::rename(d.join("final.h5.tmp"), d.join("final.h5")),
            Change::rename(d.join("stats.json.tmp"), d.join("stats.json")),
            Change::remove(d.join("trace.txt")),
        ];
        commit(&d, &changes).unwrap();
        assert_eq!(std::fs::read_to_string(d.join("final.h5")).unwrap(), "new");
        assert_eq!(
            std::fs::read_to_string(d.join("stats.json")).unwrap(),
            "new stats"
        );
        let mut left: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["final.h5", "stats.json"]);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn recovery_finishes_a_journaled_replacement_and_keeps_an_unjournaled_one() {
        // Killed after the journal and the first rename: finished.
        let d = folder("forward");
        std::fs::write(d.join("final.h5"), "new").unwrap();
        std::fs::write(d.join("final.h5.prev.tmp"), "old").unwrap();
        std::fs::write(d.join("stats.json"), "old stats").unwrap();
        std::fs::write(d.join("stats.json.prev.tmp"), "old stats").unwrap();
        std::fs::write(d.join("stats.json.tmp"), "new stats").unwrap();
        std::fs::write(
            d.join(JOURNAL),
            "commit\nrename final.h5.tmp final.h5 1\nrename stats.json.tmp stats.json 1\n",
        )
        .unwrap();
        std::fs::write(d.join("checkpoint_0000000300.h5.tmp"), "cut short").unwrap();
        std::fs::write(d.join("series.csv.pending"), "kept").unwrap();
        let r = recover(&d).unwrap();
        assert_eq!(r.replacement.unwrap().0, "finished");
        assert_eq!(r.removed, ["checkpoint_0000000300.h5.tmp"]);
        assert_eq!(
            std::fs::read_to_string(d.join("stats.json")).unwrap(),
            "new stats"
        );
        assert_eq!(std::fs::read_to_string(d.join("final.h5")).unwrap(), "new");
        assert!(d.join("series.csv.pending").exists());
        for gone in [
            JOURNAL,
            "final.h5.prev.tmp",
            "stats.json.prev.tmp",
            "stats.json.tmp",
        ] {
            assert!(!d.join(gone).exists(), "{gone}");
        }
        // Killed before the journal: the earlier pair stays.
        let d2 = folder("back");
        std::fs::write(d2.join("final.h5"), "old").unwrap();
        std::fs::write(d2.join("final.h5.prev.tmp"), "old").unwrap();
        std::fs::write(d2.join("final.h5.tmp"), "new").unwrap();
        let r = recover(&d2).unwrap();
        assert_eq!(r.replacement, None);
        assert_eq!(std::fs::read_to_string(d2.join("final.h5")).unwrap(), "old");
        assert!(!d2.join("final.h5.tmp").exists() && !d2.join("final.h5.prev.tmp").exists());
        // An undo that a failed rename stopped: the earlier final.h5 waits under its second
        // name, stats.json was put back already; nothing of either is lost.
        let d3 = folder("undo");
        std::fs::write(d3.join("final.h5.prev.tmp"), "old").unwrap();
        std::fs::write(d3.join("stats.json"), "old stats").unwrap();
        std::fs::write(
            d3.join(JOURNAL),
            "abort\nrename final.h5.tmp final.h5 1\nrename stats.json.tmp stats.json 1\n",
        )
        .unwrap();
        let r = recover(&d3).unwrap();
        assert_eq!(r.replacement.unwrap().0, "rolled back");
        assert_eq!(std::fs::read_to_string(d3.join("final.h5")).unwrap(), "old");
        assert_eq!(
            std::fs::read_to_string(d3.join("stats.json")).unwrap(),
            "old stats"
        );
        assert!(!d3.join(JOURNAL).exists());
        let _ = std::fs::remove_dir_all(d3);
        // A damaged journal is refused, naming what to do.
        std::fs::write(d2.join(JOURNAL), "commit\nrename ../x final.h5 1\n").unwrap();
        let e = recover(&d2).unwrap_err().to_string();
        assert!(
            e.contains("a damaged record of an interrupted replacement"),
            "{e}"
        );
        for d in [d, d2] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}
