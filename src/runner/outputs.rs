//! Side outputs of a run, written by rank 0 while it runs: DIR/series.csv (the progress as a
//! time series) and DIR/trace.txt (exact per-step traces of chosen particles).

use crate::engine::Simulation;
use crate::error::{Error, Result};
use crate::parallel::Comm;
use std::path::{Path, PathBuf};

/// DIR/series.csv: the run's progress as a time series, one line per progress report and
/// one at the end (rank 0). A restart appends to it.
pub(super) struct Series {
    out: Option<(std::io::BufWriter<std::fs::File>, PathBuf)>,
    last_step: Option<u64>,
}

impl Series {
    const HEADER: &'static str =
        "step,time_s,kinetic_energy_j,max_speed_m_s,moving_particles,contacts";

    pub(super) fn open(comm: &Comm, dir: &Path, fresh: bool) -> Result<Series> {
        if !comm.is_root() {
            return Ok(Series {
                out: None,
                last_step: None,
            });
        }
        let path = dir.join("series.csv");
        let err = |e: std::io::Error| Error::run(format!("{}: cannot write: {e}", path.display()));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(!fresh)
            .write(true)
            .truncate(fresh)
            .open(&path)
            .map_err(err)?;
        let empty = file.metadata().map(|m| m.len() == 0).unwrap_or(true);
        let mut out = std::io::BufWriter::new(file);
        if empty {
            use std::io::Write;
            writeln!(out, "{}", Self::HEADER).map_err(err)?;
        }
        Ok(Series {
            out: Some((out, path)),
            last_step: None,
        })
    }

    pub(super) fn record(&mut self, s: &Simulation, ke: f64, contacts: u64) {
        use std::io::Write;
        if self.last_step == Some(s.step) {
            return;
        }
        self.last_step = Some(s.step);
        if let Some((out, _)) = self.out.as_mut() {
            // A failed progress line must not stop the run; finish() reports it. Flushed
            // at once, so that the file can be watched during a long run.
            let _ = writeln!(
                out,
                "{},{:e},{:e},{:e},{},{}",
                s.step, s.time, ke, s.totals.max_speed, s.totals.moving, contacts
            )
            .and_then(|_| out.flush());
        }
    }

    pub(super) fn finish(&mut self) -> Result<()> {
        use std::io::Write;
        if let Some((out, path)) = self.out.as_mut() {
            out.flush()
                .map_err(|e| Error::run(format!("{}: cannot write: {e}", path.display())))?;
        }
        Ok(())
    }
}

/// `run.trace_ids`: force, torque, velocity and the pair history with the next traced id
/// of each traced particle, every step, as exact f64 bit patterns in DIR/trace.txt.
pub(super) struct Tracer {
    ids: Vec<u64>,
    out: Option<std::io::BufWriter<std::fs::File>>,
}

const TRACE_ROW: usize = 12;

impl Tracer {
    /// A restart (`fresh` false) appends to the trace of the run it continues.
    pub(super) fn new(comm: &Comm, ids: &[u64], dir: &Path, fresh: bool) -> Result<Tracer> {
        let mut ids = ids.to_vec();
        ids.sort_unstable();
        ids.dedup();
        let out = if comm.is_root() && !ids.is_empty() {
            let path = dir.join("trace.txt");
            let f = std::fs::OpenOptions::new()
                .create(true)
                .write(true)
                .append(!fresh)
                .truncate(fresh)
                .open(&path)
                .map_err(|e| Error::run(format!("{}: cannot write: {e}", path.display())))?;
            Some(std::io::BufWriter::new(f))
        } else {
            None
        };
        Ok(Tracer { ids, out })
    }

    pub(super) fn record(&mut self, comm: &Comm, sim: &Simulation) {
        use std::io::Write;
        if self.ids.is_empty() {
            return;
        }
        let st = &sim.store;
        let mut ids = Vec::new();
        let mut rows = Vec::new();
        for k in 0..st.n_owned {
            let Ok(pos) = self.ids.binary_search(&st.id[k]) else {
                continue;
            };
            ids.push(st.id[k]);
            for v in [&st.force[k], &st.torque[k], &st.v[k]] {
                rows.extend_from_slice(v.as_slice());
            }
            let partner = self.ids.get(pos + 1).copied();
            // The first three history values (the tangential displacement), zeros if none.
            let mut hist = [0.0; 3];
            if let Some(i) =
                partner.and_then(|p| sim.nlist.keys.binary_search(&(st.id[k], p)).ok())
            {
                for (h, v) in hist.iter_mut().zip(sim.nlist.history_of(i)) {
                    *h = *v;
                }
            }
            rows.extend_from_slice(&hist);
        }
        if let Some((ids, rows)) = comm.gather_rows(&ids, &rows, TRACE_ROW) {
            if let Some(out) = self.out.as_mut() {
                for (id, r) in ids.iter().zip(rows.chunks_exact(TRACE_ROW)) {
                    let hex: Vec<String> =
                        r.iter().map(|x| format!("{:016x}", x.to_bits())).collect();
                    let _ = writeln!(out, "{} {id} {}", sim.step, hex.join(" "));
                }
            }
        }
    }
}
