//! Where a job writes its side outputs (series.csv, trace.txt), so that an earlier run's
//! are kept until this job's results replace them.
//!
//! A job whose results would replace a folder's (a run with `--overwrite`, a restart
//! from an older checkpoint, a restart of a finished run) writes `series.csv.pending`
//! and `trace.txt.pending`, and renames them onto their names together with final.h5
//! and stats.json ([`crate::io::commit`]). Its checkpoints say so (attribute
//! `side_outputs`), and `DIR/.granpack.pending` names the run the pending files are of,
//! so that a restart continues them only if they are its own. A job that continues a
//! run's own outputs in place writes series.csv directly; a restart first cuts the rows
//! after its checkpoint's step, which it computes again. The committed series.csv is the
//! run of stats.json's `run_id` (without results: of the run that writes it in place).

use super::commit::Change;
use crate::state::SideOutputs;
use std::io::{BufRead, Read, Seek, Write};
use std::path::{Path, PathBuf};

pub const SERIES: &str = "series.csv";
pub const TRACE: &str = "trace.txt";
/// The suffix of a side output written until the job's results replace the folder's.
pub const PENDING: &str = ".pending";
/// The file naming the run whose pending side outputs are in the folder (hidden).
pub const OWNER: &str = ".granpack.pending";

/// The pending name of side output `name` in `dir`.
pub fn pending_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("{name}{PENDING}"))
}

/// A run id as files show it: 16 hexadecimal digits.
pub fn run_id_text(id: u64) -> String {
    format!("{id:016x}")
}

/// The run whose pending files are in `dir`.
fn pending_owner(dir: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join(OWNER)).ok()?;
    u64::from_str_radix(text.trim(), 16).ok()
}

/// The run of the results in `dir` (stats.json's `run_id`; None without one).
fn results_run(dir: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join("stats.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    u64::from_str_radix(v.get("run_id")?.as_str()?, 16).ok()
}

/// What a side output file starts from.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// A new file.
    New,
    /// The file's rows through `step` kept and the rest cut (created if missing).
    Continue { step: u64 },
    /// The rows through `step` of `from` copied into the file.
    CopyOf { from: PathBuf, step: u64 },
}

/// A job's side outputs: where each goes, and what it starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct SidePlan {
    /// How they are written (the job's checkpoints say so).
    pub mode: SideOutputs,
    pub series: (PathBuf, Start),
    pub trace: (PathBuf, Start),
    /// The restart's earlier rows are not in the folder any more (another run's results
    /// took their place): its series starts anew after the checkpoint's step.
    pub lost_rows: bool,
}

impl SidePlan {
    /// A new run, or a restart into another folder: pending (replacing) if the folder
    /// holds an earlier run's results or side outputs (which only `--overwrite` lets
    /// through).
    pub fn fresh(dir: &Path) -> SidePlan {
        let earlier = super::RESULT_FILES
            .iter()
            .chain(&[SERIES, TRACE])
            .any(|n| dir.join(n).exists());
        let at = |name: &str| {
            if earlier {
                pending_path(dir, name)
            } else {
                dir.join(name)
            }
        };
        SidePlan {
            mode: if earlier {
                SideOutputs::Replacing
            } else {
                SideOutputs::InPlace
            },
            series: (at(SERIES), Start::New),
            trace: (at(TRACE), Start::New),
            lost_rows: false,
        }
    }

    /// A restart at `step` into the folder of run `run`, which it continues, from a
    /// checkpoint whose run wrote its side outputs as `mode`. It continues the pending
    /// files if they are its run's; else it is pending if it would replace finished
    /// results or cut rows of series.csv or trace.txt (which then stay as they are until
    /// it ends), starting from their rows through `step` if they are its run's.
    pub fn continued(
        dir: &Path,
        step: u64,
        run: u64,
        mode: SideOutputs,
    ) -> std::io::Result<SidePlan> {
        let (series_p, trace_p) = (pending_path(dir, SERIES), pending_path(dir, TRACE));
        // A run that replaced an earlier one still does when it is continued.
        let pending_mode = match mode {
            SideOutputs::Replacing => SideOutputs::Replacing,
            _ => SideOutputs::Pending,
        };
        let own_pending =
            mode != SideOutputs::InPlace && pending_owner(dir) == Some(run) && series_p.exists();
        if own_pending {
            let trace = if trace_p.exists() {
                Start::Continue { step }
            } else {
                Start::New
            };
            return Ok(SidePlan {
                mode: pending_mode,
                series: (series_p, Start::Continue { step }),
                trace: (trace_p, trace),
                lost_rows: false,
            });
        }
        let (series, trace) = (dir.join(SERIES), dir.join(TRACE));
        // The committed files are another run's when stats.json says so.
        let ours = results_run(dir).is_none_or(|r| r == run);
        let results = super::RESULT_FILES.iter().any(|n| dir.join(n).exists());
        let cut = ours && (has_rows_after(&series, step)? || has_rows_after(&trace, step)?);
        let copy_or_new = |from: &Path| {
            if ours && from.exists() {
                Start::CopyOf {
                    from: from.to_path_buf(),
                    step,
                }
            } else {
                Start::New
            }
        };
        Ok(
            if results || cut || !ours || mode == SideOutputs::Replacing {
                SidePlan {
                    mode: pending_mode,
                    series: (series_p, copy_or_new(&series)),
                    trace: (trace_p, copy_or_new(&trace)),
                    lost_rows: !ours && series.exists(),
                }
            } else {
                SidePlan {
                    mode: SideOutputs::InPlace,
                    series: (series, Start::Continue { step }),
                    trace: (trace, Start::Continue { step }),
                    lost_rows: false,
                }
            },
        )
    }

    /// Whether the side outputs are written under their pending names.
    pub fn pending(&self) -> bool {
        self.mode != SideOutputs::InPlace
    }

    /// Before the job writes: a pending job names its run in `DIR/.granpack.pending`.
    pub fn claim(&self, dir: &Path, run: u64) -> std::io::Result<()> {
        if !self.pending() {
            return Ok(());
        }
        let path = dir.join(OWNER);
        let tmp = super::temp_path(&path);
        std::fs::write(&tmp, format!("{}\n", run_id_text(run)))?;
        std::fs::rename(&tmp, &path)
    }

    /// What the job's commit renames and removes besides its results (`tracing`: the
    /// job wrote a trace).
    pub fn changes(&self, dir: &Path, tracing: bool) -> Vec<Change> {
        let mut out = Vec::new();
        if !self.pending() {
            return out;
        }
        out.push(Change::rename(self.series.0.clone(), dir.join(SERIES)));
        if tracing {
            out.push(Change::rename(self.trace.0.clone(), dir.join(TRACE)));
        } else if self.mode == SideOutputs::Replacing {
            // Neither the earlier run's trace nor a failed run's pending one stays
            // beside results that have none.
            for p in [dir.join(TRACE), self.trace.0.clone()] {
                if p.exists() {
                    out.push(Change::remove(p));
                }
            }
        }
        if dir.join(OWNER).exists() {
            out.push(Change::remove(dir.join(OWNER)));
        }
        out
    }
}

/// Byte length of the part of `path` to keep through `step`: the complete lines before
/// the first whose leading number (the step; a header has none) is beyond it.
fn kept_prefix(path: &Path, step: u64) -> std::io::Result<u64> {
    let mut r = std::io::BufReader::new(std::fs::File::open(path)?);
    let mut kept = 0u64;
    let mut line = Vec::new();
    loop {
        line.clear();
        let n = r.read_until(b'\n', &mut line)?;
        if n == 0 || line.last() != Some(&b'\n') {
            return Ok(kept); // the end, or a line cut short by a killed writer
        }
        if leading_step(&line).is_some_and(|s| s > step) {
            return Ok(kept);
        }
        kept += n as u64;
    }
}

/// The step a row starts with (None for a header).
fn leading_step(line: &[u8]) -> Option<u64> {
    let first = line
        .split(|&b| b == b',' || b == b' ' || b == b'\n')
        .next()
        .unwrap_or_default();
    std::str::from_utf8(first).ok()?.trim().parse().ok()
}

/// The step of the last complete row of `path` (None without one).
pub fn last_row_step(path: &Path) -> Option<u64> {
    let r = std::io::BufReader::new(std::fs::File::open(path).ok()?);
    r.split(b'\n')
        .map_while(|l| l.ok())
        .filter_map(|l| leading_step(&l))
        .last()
}

/// Whether `path` holds anything beyond its rows through `step` (false if it is absent).
fn has_rows_after(path: &Path, step: u64) -> std::io::Result<bool> {
    match std::fs::metadata(path) {
        Ok(m) => Ok(kept_prefix(path, step)? < m.len()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(e),
    }
}

/// Open the side output `path` as `start` says, positioned at its end for appending.
pub fn open(path: &Path, start: &Start) -> std::io::Result<std::fs::File> {
    let mut o = std::fs::OpenOptions::new();
    o.read(true).write(true).create(true);
    match start {
        Start::New => {
            o.truncate(true);
            o.open(path)
        }
        Start::Continue { step } => {
            let keep = if path.exists() {
                kept_prefix(path, *step)?
            } else {
                0
            };
            let mut f = o.truncate(false).open(path)?;
            f.set_len(keep)?;
            f.seek(std::io::SeekFrom::End(0))?;
            Ok(f)
        }
        Start::CopyOf { from, step } => {
            let keep = kept_prefix(from, *step)?;
            let mut f = o.truncate(true).open(path)?;
            std::io::copy(&mut std::fs::File::open(from)?.take(keep), &mut f)?;
            f.flush()?;
            Ok(f)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(name: &str) -> PathBuf {
        crate::files::test_folder(&format!("side-{name}"))
    }

    const SERIES_TEXT: &str = "step,time_s\n1000,1e-4\n2000,2e-4\n3000,3e-4\n4000,4e";

    #[test]
    fn a_series_is_cut_after_the_step_and_a_cut_short_line_dropped() {
        let d = folder("cut");
        let p = d.join(SERIES);
        std::fs::write(&p, SERIES_TEXT).unwrap();
        assert_eq!(kept_prefix(&p, 2000).unwrap(), 32);
        assert!(has_rows_after(&p, 2000).unwrap());
        // The line cut short (no newline) is not a row to keep.
        assert!(has_rows_after(&p, 3000).unwrap());
        drop(open(&p, &Start::Continue { step: 2000 }).unwrap());
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "step,time_s\n1000,1e-4\n2000,2e-4\n"
        );
        assert_eq!(last_row_step(&p), Some(2000));
        let copy = pending_path(&d, SERIES);
        std::fs::write(&p, SERIES_TEXT).unwrap();
        let from = p.clone();
        drop(open(&copy, &Start::CopyOf { from, step: 1000 }).unwrap());
        assert_eq!(
            std::fs::read_to_string(&copy).unwrap(),
            "step,time_s\n1000,1e-4\n"
        );
        assert_eq!(std::fs::read_to_string(&p).unwrap(), SERIES_TEXT, "kept");
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn plans_keep_an_earlier_run_until_the_commit() {
        use SideOutputs::*;
        let d = folder("plan");
        assert!(!SidePlan::fresh(&d).pending(), "an empty folder");
        std::fs::write(d.join(SERIES), SERIES_TEXT).unwrap();
        let p = SidePlan::fresh(&d);
        assert!(p.mode == Replacing && p.series.0 == pending_path(&d, SERIES));
        // A restart from the newest step continues in place, from an older one it copies.
        let at_end = SidePlan::continued(&d, 4000, 7, InPlace).unwrap();
        assert!(
            at_end.pending(),
            "a line cut short is content the restart would cut"
        );
        std::fs::write(d.join(SERIES), "step,time_s\n1000,1e-4\n2000,2e-4\n").unwrap();
        let at_end = SidePlan::continued(&d, 2000, 7, InPlace).unwrap();
        assert_eq!(
            at_end.series,
            (d.join(SERIES), Start::Continue { step: 2000 })
        );
        let older = SidePlan::continued(&d, 1000, 7, InPlace).unwrap();
        assert!(older.mode == Pending && !older.lost_rows);
        let copy = Start::CopyOf {
            from: d.join(SERIES),
            step: 1000,
        };
        assert_eq!(older.series.1, copy);
        // A restart of a pending run continues its own pending files, not another run's.
        std::fs::write(pending_path(&d, SERIES), "step,time_s\n").unwrap();
        older.claim(&d, 7).unwrap();
        let again = SidePlan::continued(&d, 1000, 7, Replacing).unwrap();
        let pending = (pending_path(&d, SERIES), Start::Continue { step: 1000 });
        assert_eq!(again.series, pending);
        assert_eq!(again.mode, Replacing, "it still replaces the run before it");
        let other = SidePlan::continued(&d, 1000, 8, Pending).unwrap();
        assert_eq!(other.series.1, copy);
        // Results of another run: their series is not this run's to copy.
        std::fs::write(d.join("stats.json"), r#"{"run_id": "0000000000000009"}"#).unwrap();
        let foreign = SidePlan::continued(&d, 1000, 8, InPlace).unwrap();
        assert!(foreign.lost_rows);
        assert_eq!(foreign.series, (pending_path(&d, SERIES), Start::New));
        let _ = std::fs::remove_dir_all(d);
    }
}
