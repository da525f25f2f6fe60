//! DIR/trace.txt (`run.trace_ids`): force, torque, velocity and the pair history with the
//! next traced id of each traced particle, every step, as exact f64 bit patterns; rank 0
//! writes what every rank's particles give.

use super::side::{self, Start};
use crate::error::{Error, Result};
use crate::parallel::Comm;
use crate::physics::Vec3;
use std::io::Write;
use std::path::PathBuf;

/// This rank's particles as the tracer reads them: `id` holds the owned ones only; the
/// other slices are indexed alike (they may be longer).
pub struct Particles<'a> {
    pub id: &'a [u64],
    pub force: &'a [Vec3],
    pub torque: &'a [Vec3],
    pub velocity: &'a [Vec3],
    /// The pairs of the neighbor list (sorted id pairs) and their histories,
    /// `history_width` values each.
    pub pair_keys: &'a [(u64, u64)],
    pub pair_history: &'a [f64],
    pub history_width: usize,
}

/// The trace.txt writer: open on rank 0 if any id is traced.
pub struct Tracer {
    ids: Vec<u64>,
    out: Option<std::io::BufWriter<std::fs::File>>,
    /// The first line that could not be written, reported by [`Tracer::finish`].
    failed: Option<String>,
}

const TRACE_ROW: usize = 12;

impl Tracer {
    /// Rank 0 opens `at` as its plan says if any id is traced (a new trace, or one
    /// continued after the checkpoint's step).
    pub fn new(comm: &Comm, ids: &[u64], at: Option<&(PathBuf, Start)>) -> Result<Tracer> {
        let mut ids = ids.to_vec();
        ids.sort_unstable();
        ids.dedup();
        let out = match at {
            Some((path, start)) if comm.is_root() && !ids.is_empty() => {
                let f = side::open(path, start)
                    .map_err(|e| Error::run(format!("{}: cannot write: {e}", path.display())))?;
                Some(std::io::BufWriter::new(f))
            }
            _ => None,
        };
        Ok(Tracer {
            ids,
            out,
            failed: None,
        })
    }

    /// Write out what is buffered (rank 0), before the trace is renamed into place.
    pub fn finish(&mut self) -> Result<()> {
        if let Some(out) = self.out.as_mut() {
            out.flush()
                .map_err(|e| Error::run(format!("trace.txt: cannot write: {e}")))?;
        }
        match self.failed.take() {
            Some(m) => Err(Error::run(m)),
            None => Ok(()),
        }
    }

    /// Whether `record` reads the particles (some ids are traced).
    pub fn is_active(&self) -> bool {
        !self.ids.is_empty()
    }

    /// The traced particles' lines for `step` (collective unless no id is traced).
    pub fn record(&mut self, comm: &Comm, step: u64, p: &Particles) {
        if self.ids.is_empty() {
            return;
        }
        let mut ids = Vec::new();
        let mut rows = Vec::new();
        for (k, &id) in p.id.iter().enumerate() {
            let Ok(pos) = self.ids.binary_search(&id) else {
                continue;
            };
            ids.push(id);
            for v in [&p.force[k], &p.torque[k], &p.velocity[k]] {
                rows.extend_from_slice(v.as_slice());
            }
            let partner = self.ids.get(pos + 1).copied();
            // The first three history values (the tangential displacement), zeros if none.
            let mut hist = [0.0; 3];
            if let Some(i) = partner.and_then(|q| p.pair_keys.binary_search(&(id, q)).ok()) {
                let w = p.history_width;
                for (h, v) in hist.iter_mut().zip(&p.pair_history[i * w..(i + 1) * w]) {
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
                    let written = writeln!(out, "{step} {id} {}", hex.join(" "));
                    if let (Err(e), None) = (written, &self.failed) {
                        self.failed = Some(format!("trace.txt: cannot write step {step}: {e}"));
                    }
                }
            }
        }
    }
}
