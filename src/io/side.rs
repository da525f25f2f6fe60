//! Where a job writes its side outputs (series.csv, trace.txt), so that an earlier run's
//! are kept until this job's results replace them.
//!
//! A job whose results would replace a folder's (a run with `--overwrite`, a restart
//! from an older checkpoint, a restart of a finished run) writes `series.csv.pending`
//! and `trace.txt.pending`, and renames them onto their names together with final.h5
//! and stats.json ([`crate::io::commit`]). Its checkpoints say so (attribute
//! `side_outputs = "pending"`), so that its restart continues the pending files. A job
//! that continues a run's own outputs in place writes series.csv directly; a restart
//! first cuts the rows after its checkpoint's step, which it computes again.

use super::commit::Change;
use std::io::{BufRead, Read, Seek, Write};
use std::path::{Path, PathBuf};

pub const SERIES: &str = "series.csv";
pub const TRACE: &str = "trace.txt";
/// The suffix of a side output written until the job's results replace the folder's.
pub const PENDING: &str = ".pending";

/// The pending name of side output `name` in `dir`.
pub fn pending_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("{name}{PENDING}"))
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
    /// The side outputs are written under their pending names.
    pub pending: bool,
    pub series: (PathBuf, Start),
    pub trace: (PathBuf, Start),
    /// A run that replaces the folder's earlier run: its trace.txt goes at the commit if
    /// this run writes none.
    pub replaces_run: bool,
}

impl SidePlan {
    /// A new run, or a restart into another folder: pending if the folder holds an
    /// earlier run's results or side outputs (which only `--overwrite` lets through).
    pub fn fresh(dir: &Path) -> SidePlan {
        let earlier = ["final.h5", "stats.json", SERIES, TRACE]
            .iter()
            .any(|n| dir.join(n).exists());
        let at = |name: &str| {
            if earlier {
                pending_path(dir, name)
            } else {
                dir.join(name)
            }
        };
        SidePlan {
            pending: earlier,
            series: (at(SERIES), Start::New),
            trace: (at(TRACE), Start::New),
            replaces_run: earlier,
        }
    }

    /// A restart at `step` into the folder of the run it continues, from a checkpoint
    /// whose run wrote pending side outputs (`pending`) or not. Pending again if the
    /// pending files are there to continue, or if it would replace finished results or
    /// cut rows of series.csv or trace.txt (which then stay as they are until it ends).
    pub fn continued(dir: &Path, step: u64, pending: bool) -> std::io::Result<SidePlan> {
        let (series_p, trace_p) = (pending_path(dir, SERIES), pending_path(dir, TRACE));
        let continue_or_new = |p: &Path| {
            if p.exists() {
                Start::Continue { step }
            } else {
                Start::New
            }
        };
        if pending && series_p.exists() {
            return Ok(SidePlan {
                pending: true,
                series: (series_p, Start::Continue { step }),
                trace: (trace_p.clone(), continue_or_new(&trace_p)),
                replaces_run: false,
            });
        }
        let (series, trace) = (dir.join(SERIES), dir.join(TRACE));
        let results = ["final.h5", "stats.json"]
            .iter()
            .any(|n| dir.join(n).exists());
        let pending = results || has_rows_after(&series, step)? || has_rows_after(&trace, step)?;
        let copy_or_new = |from: &Path| {
            if from.exists() {
                Start::CopyOf {
                    from: from.to_path_buf(),
                    step,
                }
            } else {
                Start::New
            }
        };
        Ok(if pending {
            SidePlan {
                pending: true,
                series: (series_p, copy_or_new(&series)),
                trace: (trace_p, copy_or_new(&trace)),
                replaces_run: false,
            }
        } else {
            SidePlan {
                pending: false,
                series: (series, Start::Continue { step }),
                trace: (trace, Start::Continue { step }),
                replaces_run: false,
            }
        })
    }

    /// What the job's commit renames and removes besides its results (`tracing`: the
    /// job wrote a trace).
    pub fn changes(&self, dir: &Path, tracing: bool) -> Vec<Change> {
        let mut out = Vec::new();
        if self.pending {
            out.push(Change::rename(self.series.0.clone(), dir.join(SERIES)));
            if tracing {
                out.push(Change::rename(self.trace.0.clone(), dir.join(TRACE)));
            }
        }
        if self.replaces_run && !tracing {
            // Neither the earlier run's trace nor a failed run's pending one stays
            // beside results that have none.
            for p in [dir.join(TRACE), self.trace.0.clone()] {
                if p.exists() && !out.iter().any(|c| c.path == p) {
                    out.push(Change::remove(p));
                }
            }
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
        let first = line
            .split(|&b| b == b',' || b == b' ' || b == b'\n')
            .next()
            .unwrap_or_default();
        let beyond = std::str::from_utf8(first)
            .ok()
            .and_then(|s| s.trim().parse::<u64>().ok())
            .is_some_and(|s| s > step);
        if beyond {
            return Ok(kept);
        }
        kept += n as u64;
    }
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
        let d = std::env::temp_dir().join(format!("granpack-side-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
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
        let copy = pending_path(&d, SERIES);
        std::fs::write(&p, SERIES_TEXT).unwrap();
        drop(
            open(
                &copy,
                &Start::CopyOf {
                    from: p.clone(),
                    step: 1000,
                },
            )
            .unwrap(),
        );
        assert_eq!(
            std::fs::read_to_string(&copy).unwrap(),
            "step,time_s\n1000,1e-4\n"
        );
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            SERIES_TEXT,
            "the source is kept"
        );
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn plans_keep_an_earlier_run_until_the_commit() {
        let d = folder("plan");
        assert!(!SidePlan::fresh(&d).pending, "an empty folder");
        std::fs::write(d.join(SERIES), SERIES_TEXT).unwrap();
        let p = SidePlan::fresh(&d);
        assert!(p.pending && p.series.0 == pending_path(&d, SERIES));
        // A restart from the newest step continues in place, from an older one it copies.
        let at_end = SidePlan::continued(&d, 4000, false).unwrap();
        assert!(
            at_end.pending,
            "a line cut short is content the restart would cut"
        );
        std::fs::write(d.join(SERIES), "step,time_s\n1000,1e-4\n2000,2e-4\n").unwrap();
        let at_end = SidePlan::continued(&d, 2000, false).unwrap();
        assert_eq!(
            at_end.series,
            (d.join(SERIES), Start::Continue { step: 2000 })
        );
        let older = SidePlan::continued(&d, 1000, false).unwrap();
        assert!(older.pending);
        assert_eq!(
            older.series.1,
            Start::CopyOf {
                from: d.join(SERIES),
                step: 1000
            }
        );
        // A restart of a pending run continues its pending files.
        std::fs::write(pending_path(&d, SERIES), "step,time_s\n").unwrap();
        let again = SidePlan::continued(&d, 1000, true).unwrap();
        assert_eq!(
            again.series,
            (pending_path(&d, SERIES), Start::Continue { step: 1000 })
        );
        let _ = std::fs::remove_dir_all(d);
    }
}
