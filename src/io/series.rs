//! DIR/series.csv: a run's progress as a time series, one line per progress report and
//! one at the end, written by rank 0. A restart continues it after its checkpoint's step
//! (where and how: [`crate::io::side`]).

use super::side::{self, Start};
use crate::error::{Error, Result};
use crate::parallel::Comm;
use std::io::Write;
use std::path::PathBuf;

/// One line of series.csv: the state of the whole bed at `step`.
pub struct Row {
    pub step: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Kinetic energy of all particles (J).
    pub kinetic_energy: f64,
    /// Largest particle speed (m/s).
    pub max_speed: f64,
    /// Particles faster than the equilibrium criterion's speed.
    pub moving: u64,
    pub contacts: u64,
}

/// The series.csv writer: open on rank 0, a no-op on the other ranks.
pub struct Series {
    out: Option<(std::io::BufWriter<std::fs::File>, PathBuf)>,
    last_step: Option<u64>,
    /// The first row that could not be written, reported by [`Series::finish`].
    failed: Option<String>,
}

impl Series {
    const HEADER: &'static str =
        "step,time_s,kinetic_energy_j,max_speed_m_s,moving_particles,contacts";

    /// Rank 0 opens `at` as its plan says (a new series, or one continued after the
    /// checkpoint's step); the other ranks write nothing.
    pub fn open(comm: &Comm, at: Option<&(PathBuf, Start)>) -> Result<Series> {
        let Some((path, start)) = at.filter(|_| comm.is_root()) else {
            return Ok(Series {
                out: None,
                last_step: None,
                failed: None,
            });
        };
        let path = path.clone();
        let err = |e: std::io::Error| Error::run(format!("{}: cannot write: {e}", path.display()));
        let file = side::open(&path, start).map_err(err)?;
        let empty = file.metadata().map(|m| m.len() == 0).unwrap_or(true);
        let mut out = std::io::BufWriter::new(file);
        if empty {
            writeln!(out, "{}", Self::HEADER).map_err(err)?;
        }
        out.flush().map_err(err)?;
        // A restart continues after the rows it kept: the row of its own step is there.
        let last_step = side::last_row_step(&path);
        Ok(Series {
            out: Some((out, path)),
            last_step,
            failed: None,
        })
    }

    /// One line per step at most: a second row for the same step is dropped.
    pub fn record(&mut self, row: &Row) {
        if self.last_step == Some(row.step) {
            return;
        }
        self.last_step = Some(row.step);
        if let Some((out, path)) = self.out.as_mut() {
            // A failed progress line must not stop the run; finish() reports the first.
            // Flushed at once, so that the file can be watched during a long run.
            let written = writeln!(
                out,
                "{},{:e},{:e},{:e},{},{}",
                row.step, row.time, row.kinetic_energy, row.max_speed, row.moving, row.contacts
            )
            .and_then(|_| out.flush());
            if let (Err(e), None) = (written, &self.failed) {
                self.failed = Some(format!(
                    "{}: cannot write the row of step {}: {e}",
                    path.display(),
                    row.step
                ));
            }
        }
    }

    pub fn finish(&mut self) -> Result<()> {
        if let Some((out, path)) = self.out.as_mut() {
            out.flush()
                .map_err(|e| Error::run(format!("{}: cannot write: {e}", path.display())))?;
        }
        match self.failed.take() {
            Some(m) => Err(Error::run(m)),
            None => Ok(()),
        }
    }
}
