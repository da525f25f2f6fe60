//! The results folder of a job: taking and checking it before step 0 (its lock, what a
//! killed job left, where the side outputs go), the job's own checkpoints (written,
//! pruned, never another run's nor the restart's input), and the final replacement of
//! final.h5, stats.json, final.xmf and the side outputs they replace.

use crate::engine::Simulation;
use crate::error::{Error, Result};
use crate::files::space;
use crate::io::commit::{self, Change};
use crate::io::lock::FolderLock;
use crate::io::side::SidePlan;
use crate::io::{self, checkpoint, FolderUse};
use crate::parallel::Comm;
use crate::physics::Vec3;
use crate::state::SideOutputs;
use std::path::{Path, PathBuf};

/// Where a job's side outputs start from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum SideStart {
    /// A run, or a restart into another folder.
    Fresh,
    /// A restart at `step` into its own folder, from a checkpoint whose run wrote its
    /// side outputs as `mode`.
    Continue { step: u64, mode: SideOutputs },
}

/// The folder a job writes into, taken for the job's life.
pub(super) struct Folder {
    /// Rank 0's lock of the folder (released when the job ends).
    _lock: Option<FolderLock>,
    /// Rank 0: where series.csv and trace.txt go.
    pub side: Option<SidePlan>,
    /// Every rank: how the side outputs are written (the checkpoints say so).
    pub mode: SideOutputs,
}

/// The results folder a command asks for: where, whether it may replace results, what
/// it continues, the disk it needs, and the command's name (for the lock's holder line).
pub(super) struct FolderRequest<'a> {
    pub out_dir: &'a Path,
    pub overwrite: bool,
    pub usage: FolderUse,
    pub need_bytes: u64,
    pub command: &'a str,
}

/// Rank 0 takes, checks (and creates) the output folder `req` asks for, for run `run_id`,
/// and plans the side outputs; every rank learns the same verdict.
pub(super) fn prepare(
    comm: &Comm,
    req: &FolderRequest,
    run_id: u64,
    start: SideStart,
) -> Result<Folder> {
    let FolderRequest {
        out_dir,
        overwrite,
        usage,
        need_bytes,
        command,
    } = *req;
    let unreadable = |e: std::io::Error| {
        Error::input(format!(
            "--out {}: cannot read or write the run's series.csv or trace.txt: {e}",
            out_dir.display()
        ))
    };
    let local = if comm.is_root() {
        io::prepare_out_dir(out_dir, overwrite, usage, need_bytes, command).and_then(|lock| {
            let plan = match start {
                SideStart::Fresh => SidePlan::fresh(out_dir),
                SideStart::Continue { step, mode } => {
                    SidePlan::continued(out_dir, step, run_id, mode).map_err(unreadable)?
                }
            };
            plan.claim(out_dir, run_id).map_err(unreadable)?;
            if plan.lost_rows {
                log::warn!(
                    "--out {}: its series.csv and trace.txt are another run's now; this restart's start after its checkpoint's step",
                    out_dir.display()
                );
            }
            Ok((Some(lock), Some(plan)))
        })
    } else {
        Ok((None, None))
    };
    comm.agree_on(&local)?;
    let (lock, side) = local?;
    // Rank 0's plan, to every rank.
    let code = side.as_ref().map_or(0, |p| p.mode as u64);
    let mode = match comm.all_gather_u64(code)[0] {
        c if c == SideOutputs::Replacing as u64 => SideOutputs::Replacing,
        c if c == SideOutputs::Pending as u64 => SideOutputs::Pending,
        _ => SideOutputs::InPlace,
    };
    Ok(Folder {
        _lock: lock,
        side,
        mode,
    })
}

/// A new run's id (rank 0 draws it, every rank gets it): the clock, the process and the
/// host mixed, so that two runs into one folder are told apart.
pub(super) fn new_run_id(comm: &Comm) -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    h.write_u128(nanos);
    h.write_u32(std::process::id());
    // Never 0: that marks files written before runs had ids.
    let mine = h.finish().max(1);
    comm.all_gather_u64(mine)[0]
}

/// The checkpoints this run writes. Pruning keeps the newest `keep` of them and touches
/// nothing this run did not write: an earlier run's checkpoints in the folder are
/// results, and a restart's input is never replaced or removed.
pub(super) struct Checkpoints {
    dir: PathBuf,
    keep: usize,
    timeout_s: f64,
    own: Vec<PathBuf>,
    /// The run's id and how it writes its side outputs (written into every checkpoint).
    run_id: u64,
    side: SideOutputs,
    /// The restart's input file (device, inode).
    input: Option<space::FileId>,
}

impl Checkpoints {
    pub(super) fn new(
        dir: &Path,
        keep: usize,
        timeout_s: f64,
        (run_id, side): (u64, SideOutputs),
        input: Option<space::FileId>,
    ) -> Checkpoints {
        Checkpoints {
            dir: dir.to_path_buf(),
            keep: keep.max(1),
            timeout_s,
            own: Vec::new(),
            run_id,
            side,
            input,
        }
    }

    fn is_input(&self, path: &Path) -> bool {
        self.input.is_some() && space::file_id(path) == self.input
    }

    /// Write a checkpoint of `sim` (collective), then prune this run's older ones. The
    /// checkpoint of the restart's own input (a restart that ran no step) is that file.
    pub(super) fn save(&mut self, comm: &Comm, sim: &Simulation) -> Result<PathBuf> {
        let path = checkpoint::name(&self.dir, sim.step);
        // Every rank decides alike: rank 0's view of the file.
        let ours = comm.all_gather_u64((comm.is_root() && self.is_input(&path)) as u64)[0] == 1;
        if ours {
            if comm.is_root() {
                log::info!(
                    "{}: this restart's input, the state of step {}, kept as it is",
                    path.display(),
                    sim.step
                );
            }
            return Ok(path);
        }
        let mut snap = sim.snapshot();
        snap.header.run_id = self.run_id;
        snap.header.side_outputs = self.side;
        let protect = self.input;
        let path = checkpoint::write(comm, &snap, &self.dir, self.timeout_s, protect)?;
        if !self.own.contains(&path) {
            self.own.push(path.clone());
        }
        let excess = self.own.len().saturating_sub(self.keep);
        for old in self.own.drain(..excess) {
            if comm.is_root() {
                space::remove_if_present(&old);
                space::remove_if_present(&old.with_extension("xmf"));
            }
        }
        Ok(path)
    }

    /// After this run's results replaced an earlier run's: remove the checkpoints of
    /// other runs (by their `run_id`; one that cannot be read is kept), so that the folder
    /// holds one run.
    pub(super) fn remove_foreign(&self, comm: &Comm) {
        if !comm.is_root() {
            return;
        }
        for name in io::outputs_in(&self.dir) {
            let path = self.dir.join(&name);
            if !checkpoint::is_checkpoint_name(&name) || self.is_input(&path) {
                continue;
            }
            let h5 = path.with_extension("h5");
            let foreign = if name.ends_with(".h5") {
                !self.own.contains(&path)
                    && checkpoint::run_id_of(&path).is_some_and(|id| id != self.run_id)
            } else {
                // A sidecar goes with its checkpoint.
                !h5.exists()
            };
            if foreign {
                space::remove_if_present(&path);
                if name.ends_with(".h5") {
                    space::remove_if_present(&path.with_extension("xmf"));
                }
            }
        }
    }
}

/// Write final.h5 (every rank, `write_final(tmp, path)`), stats.json and final.xmf (for
/// `particles` rows; rank 0) under temporary names, and replace them together with the
/// side outputs of `side` (rank 0, [`commit::commit`]). On any failure the temporary
/// files are removed and the earlier files are untouched; every rank returns the same
/// verdict.
pub(super) fn write_results(
    comm: &Comm,
    dir: &Path,
    particles: usize,
    side: Vec<Change>,
    write_final: impl FnOnce(&Path, &Path) -> Result<()>,
    write_stats: impl FnOnce(&Path) -> Result<()>,
) -> Result<()> {
    let final_h5 = dir.join(io::RESULT_FILES[0]);
    let stats = dir.join(io::RESULT_FILES[1]);
    let xmf = final_h5.with_extension("xmf");
    let tmps = [&final_h5, &stats, &xmf].map(|p| io::temp_path(p));
    let written = write_final(&tmps[0], &final_h5);
    let result = written.and_then(|()| {
        comm.agree(if comm.is_root() {
            write_stats(&tmps[1])
                .and_then(|()| {
                    io::xdmf::write_sidecar_at(&tmps[2], &final_h5, particles, "particles")
                })
                .and_then(|()| {
                    let mut changes: Vec<Change> = tmps
                        .iter()
                        .zip([&final_h5, &stats, &xmf])
                        .map(|(t, p)| Change::rename(t.clone(), p.to_path_buf()))
                        .collect();
                    changes.extend(side);
                    commit::commit(dir, &changes)
                })
        } else {
            Ok(())
        })
    });
    // A replacement whose undo failed keeps its files for the next job to finish it.
    if result.is_err() && comm.is_root() && !commit::in_progress(dir) {
        for tmp in &tmps {
            space::remove_if_present(tmp);
        }
    }
    result
}

/// This rank's particles at the end of a run, and the forces on them.
pub(super) struct OwnedBed<'a> {
    pub id: &'a [u64],
    pub radius: &'a [f64],
    pub mass: &'a [f64],
    /// Species index per particle (None: no species).
    pub species: Option<&'a [f64]>,
    pub x: &'a [Vec3],
    pub v: &'a [Vec3],
    pub omega: &'a [Vec3],
    pub vdw: &'a [Vec3],
    pub contact: &'a [Vec3],
}

/// A non-finite value in the bed is a failed run, never a result (this rank's
/// particles; the caller agrees on the verdict).
pub(super) fn check_finite(bed: &OwnedBed, step: u64) -> Result<()> {
    for k in 0..bed.id.len() {
        let fields = [
            ("position", bed.x[k]),
            ("velocity", bed.v[k]),
            ("angular velocity", bed.omega[k]),
            ("van der Waals force", bed.vdw[k]),
            ("contact force", bed.contact[k]),
        ];
        let radius_ok = bed.radius[k].is_finite() && bed.radius[k] > 0.0;
        if let Some((what, _)) = fields
            .iter()
            .find(|(_, v)| !v.iter().all(|x| x.is_finite()))
            .or((!radius_ok).then_some(&("radius", fields[0].1)))
        {
            return Err(Error::run(format!(
                "step {step}: particle {} has a non-finite {what}; no results written (try a smaller run.dt)",
                bed.id[k]
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{check_finite, OwnedBed};
    use crate::physics::Vec3;

    /// The columns of an owned bed of `n` particles at rest, apart.
    struct Bed {
        id: Vec<u64>,
        radius: Vec<f64>,
        x: Vec<Vec3>,
        v: Vec<Vec3>,
        omega: Vec<Vec3>,
        vdw: Vec<Vec3>,
        contact: Vec<Vec3>,
    }

    impl Bed {
        fn view(&self) -> OwnedBed<'_> {
            OwnedBed {
                id: &self.id,
                radius: &self.radius,
                mass: &self.radius, // not read by check_finite
                species: None,
                x: &self.x,
                v: &self.v,
                omega: &self.omega,
                vdw: &self.vdw,
                contact: &self.contact,
            }
        }
    }

    fn bed(n: usize) -> Bed {
        let zero = vec![Vec3::zeros(); n];
        Bed {
            id: (0..n as u64).collect(),
            radius: vec![25e-6; n],
            x: vec![Vec3::new(1e-4, 1e-4, 1e-4); n],
            v: zero.clone(),
            omega: zero.clone(),
            vdw: zero.clone(),
            contact: zero,
        }
    }

    #[test]
    fn a_non_finite_bed_names_the_particle_and_the_quantity() {
        assert!(check_finite(&bed(3).view(), 7).is_ok());
        let mut b = bed(3);
        b.v[2].y = f64::NAN;
        let e = check_finite(&b.view(), 7).unwrap_err().to_string();
        assert!(
            e.contains("step 7: particle 2 has a non-finite velocity"),
            "{e}"
        );
        let mut b = bed(3);
        b.radius[1] = 0.0;
        let e = check_finite(&b.view(), 7).unwrap_err().to_string();
        assert!(e.contains("particle 1 has a non-finite radius"), "{e}");
        let mut b = bed(3);
        b.contact[0].z = f64::INFINITY;
        let e = check_finite(&b.view(), 7).unwrap_err().to_string();
        assert!(
            e.contains("particle 0 has a non-finite contact force"),
            "{e}"
        );
    }
}
