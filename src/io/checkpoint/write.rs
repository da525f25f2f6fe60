//! Writing a checkpoint collectively ([`collective::write`]), so that a failure on any
//! rank ends the same way on every rank: room on disk, then the file's phases with the
//! ranks agreeing after each, then the rename. On a failure rank 0 removes the file, the
//! previous checkpoint stays, and the process ends after its line. A watchdog ends the
//! process if a write hangs anyway (a file system that stops answering, or a failure
//! inside HDF5's collective flush on rank 0): `run.checkpoint_timeout`.

use super::{fault, name, particle_set, FORMAT_VERSION, LATEST};
use crate::error::{Error, Result};
use crate::files::space;
use crate::io::collective;
use crate::io::temp_path;
use crate::parallel::Comm;
use crate::state::{ColumnInfo, Kind, SideOutputs, SnapshotView, Store, COLUMNS};
use hdf5::types::VarLenUnicode;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Extra seconds the watchdogs of ranks other than 0 wait.
const WATCHDOG_GRACE_S: f64 = 3.0;

/// Checkpointed columns that hold values (a law without history has no wall history).
fn written(store: &Store) -> impl Iterator<Item = &'static ColumnInfo> + '_ {
    COLUMNS
        .iter()
        .filter(move |c| c.checkpoint && (c.get)(store).width() > 0)
}

/// What this rank writes, and where its rows start.
struct Layout {
    ranks: u64,
    n: usize,
    offset: usize,
    total: usize,
    poffset: usize,
    ptotal: usize,
    bytes: u64,
}

impl Layout {
    fn of(comm: &Comm, snap: &SnapshotView) -> Layout {
        let n = snap.store.n_owned;
        // Rows of this rank start after those of the lower ranks.
        let counts = comm.all_gather_u64(n as u64);
        let pcounts = comm.all_gather_u64(snap.pairs.len() as u64);
        let r = comm.rank as usize;
        let total = counts.iter().sum::<u64>() as usize;
        let ptotal = pcounts.iter().sum::<u64>() as usize;
        Layout {
            ranks: comm.size as u64,
            n,
            offset: counts[..r].iter().sum::<u64>() as usize,
            total,
            poffset: pcounts[..r].iter().sum::<u64>() as usize,
            ptotal,
            bytes: crate::state::snapshot::checkpoint_file_bytes(
                total as u64,
                ptotal as u64,
                snap.pairs.width,
                snap.header.config.len(),
            ),
        }
    }
}

/// Write a checkpoint of `snap` into `dir` (collective) and point `DIR/latest.h5` at it,
/// unless `latest.h5` is the file `keep` (device, inode: a restart's input kept as a
/// regular file of that name, which is never replaced). On failure no rank has left
/// early, the temporary file is gone and the previous checkpoint is untouched; every
/// rank returns the same error.
pub fn write(
    comm: &Comm,
    snap: &SnapshotView,
    dir: &Path,
    timeout_s: f64,
    keep: Option<space::FileId>,
) -> Result<PathBuf> {
    let started = Instant::now();
    let path = name(dir, snap.header.step);
    let tmp = temp_path(&path);
    let layout = Layout::of(comm, snap);
    let kept = "earlier checkpoints are kept";
    comm.agree(check_room(comm, dir, &path, layout.bytes, kept))?;
    let watchdog = Watchdog::arm(timeout_s, &tmp, &path, comm.is_root());
    let result = write_file(comm, snap, &layout, &tmp, &path).and_then(|()| {
        comm.agree(if comm.is_root() {
            publish(&tmp, &path, layout.total, keep)
        } else {
            Ok(())
        })
    });
    drop(watchdog);
    if let Err(e) = result {
        if comm.is_root() {
            space::remove_if_present(&tmp);
        }
        return Err(Error::run(format!("{e}; {kept}")));
    }
    if comm.is_root() {
        log::info!(
            "checkpoint {} ({} particles, {} contact histories) written in {:.3} s",
            path.display(),
            layout.total,
            layout.ptotal,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(path)
}

/// Rank 0: enough free space on `dir`'s file system for `bytes` (skipped by the
/// fault-injection test of a full disk met later).
fn check_room(comm: &Comm, dir: &Path, path: &Path, bytes: u64, kept: &str) -> Result<()> {
    if !comm.is_root() || fault("no-space-check").is_some() {
        return Ok(());
    }
    space::ensure_room(dir, bytes, |m| {
        Error::run(format!(
            "{}: no room for the checkpoint: {m}; {kept}",
            path.display()
        ))
    })
}

/// Rank 0, once every rank has closed the file: rename it into place, write its sidecar,
/// move `latest.h5` onto it (unless it is the file `keep`).
fn publish(tmp: &Path, path: &Path, particles: usize, keep: Option<space::FileId>) -> Result<()> {
    crate::io::rename_into_place(tmp, path)?;
    crate::io::xdmf::write_sidecar(path, particles, "particles")?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let link = dir.join(LATEST);
    let kept = space::entry_id(&link).is_some_and(|(id, file)| file && keep == Some(id));
    if kept {
        log::warn!(
            "{}: a regular file and this restart's input, kept as it is (not moved onto {})",
            link.display(),
            path.display()
        );
        return Ok(());
    }
    let link_tmp = temp_path(&link);
    space::remove_if_present(&link_tmp);
    let target = path.file_name().unwrap_or_default();
    std::os::unix::fs::symlink(target, &link_tmp)
        .and_then(|()| std::fs::rename(&link_tmp, &link))
        .map_err(|e| {
            Error::run(format!(
                "{}: cannot point at {}: {e}",
                link.display(),
                path.display()
            ))
        })
}

/// Create, fill, flush and close the file at `tmp` with every rank in step.
fn write_file(comm: &Comm, snap: &SnapshotView, l: &Layout, tmp: &Path, path: &Path) -> Result<()> {
    collective::write(
        comm,
        tmp,
        path,
        l.bytes,
        "checkpoint",
        |file| create_datasets(file, snap, l),
        |file| write_rows(comm, file, snap, l),
    )
}

fn text(s: &str) -> VarLenUnicode {
    // Config text is UTF-8 from a TOML file; an interior NUL cannot occur in TOML.
    s.parse().unwrap_or_default()
}

/// Attributes and empty datasets (collective: the same calls on every rank).
fn create_datasets(file: &hdf5::File, snap: &SnapshotView, l: &Layout) -> hdf5::Result<()> {
    write_attributes(file, snap, l)?;
    let h = &snap.header;
    let state = file.create_group("state")?;
    state.new_dataset::<u64>().shape(3).create("equilibrium")?;
    state.new_dataset::<u64>().shape(3).create("counters")?;
    state
        .new_dataset::<f64>()
        .shape(h.slab_bounds.len())
        .create("slab_bounds")?;
    let g = file.create_group("particles")?;
    for c in written(snap.store) {
        let w = (c.get)(snap.store).width();
        let name = c.name;
        match (c.kind, w) {
            (Kind::Id, _) => g.new_dataset::<u64>().shape(l.total).create(name)?,
            (Kind::Real, 1) => g.new_dataset::<f64>().shape(l.total).create(name)?,
            (Kind::Real, w) => g.new_dataset::<f64>().shape((l.total, w)).create(name)?,
        };
    }
    let c = file.create_group("contacts")?;
    c.new_dataset::<u64>()
        .shape((l.ptotal, 2))
        .create("pair_ids")?;
    if snap.pairs.width > 0 {
        c.new_dataset::<f64>()
            .shape((l.ptotal, snap.pairs.width))
            .create("pair_history")?;
    }
    Ok(())
}

fn write_attributes(file: &hdf5::File, snap: &SnapshotView, l: &Layout) -> hdf5::Result<()> {
    let h = &snap.header;
    for (name, v) in [
        ("config", h.config.as_str()),
        ("model", h.model.as_str()),
        ("physics", h.physics.as_str()),
        ("granpack_version", env!("CARGO_PKG_VERSION")),
    ] {
        file.new_attr::<VarLenUnicode>()
            .create(name)?
            .write_scalar(&text(v))?;
    }
    let side = match h.side_outputs {
        SideOutputs::InPlace => None,
        SideOutputs::Pending => Some(super::PENDING),
        SideOutputs::Replacing => Some(super::REPLACING),
    };
    if let Some(side) = side {
        file.new_attr::<VarLenUnicode>()
            .create(super::SIDE_OUTPUTS)?
            .write_scalar(&text(side))?;
    }
    for (name, v) in [
        ("format_version", FORMAT_VERSION),
        ("step", h.step),
        ("slab_axis", h.slab_axis),
        ("ranks", l.ranks),
        (super::RUN_ID, h.run_id),
    ] {
        file.new_attr::<u64>().create(name)?.write_scalar(&v)?;
    }
    for (name, v) in [
        ("time", h.time),
        ("dt", h.dt),
        ("max_damp_number", h.max_damp_number),
    ] {
        file.new_attr::<f64>().create(name)?.write_scalar(&v)?;
    }
    Ok(())
}

/// This rank's rows, independent writes. Rank 0 also writes the small state datasets.
fn write_rows(comm: &Comm, file: &hdf5::File, snap: &SnapshotView, l: &Layout) -> hdf5::Result<()> {
    if fault("write-error-on-rank").and_then(|r| r.parse().ok()) == Some(comm.rank) {
        return Err(hdf5::Error::from(format!(
            "{}: injected write error on rank {}",
            super::FAULT_ENV,
            comm.rank
        )));
    }
    if comm.is_root() {
        write_state(file, snap)?;
    }
    write_particles(file, snap.store, l)?;
    if let Some(at) = fault("abort-during-checkpoint") {
        if at.is_empty() || at.parse() == Ok(snap.header.step) {
            log::error!(
                "{}: aborting during the checkpoint write (fault injection)",
                super::FAULT_ENV
            );
            std::process::abort();
        }
    }
    write_pairs(file, snap, l)
}

fn write_state(file: &hdf5::File, snap: &SnapshotView) -> hdf5::Result<()> {
    let h = &snap.header;
    let eq = [
        h.equilibrium.calm_steps,
        h.equilibrium.reached_at.is_some() as u64,
        h.equilibrium.reached_at.unwrap_or(0),
    ];
    file.dataset("state/equilibrium")?.write_raw(&eq)?;
    file.dataset("state/counters")?.write_raw(&h.counters)?;
    file.dataset("state/slab_bounds")?.write_raw(&h.slab_bounds)
}

/// Rows of a column written at once: the packing buffer stays a few MB however many
/// particles a rank holds (a whole column of a million spheres' wall histories is 144 MB).
const ROWS_PER_WRITE: usize = 1 << 16;

/// The owned rows of every checkpointed column at this rank's offset.
fn write_particles(file: &hdf5::File, st: &Store, l: &Layout) -> hdf5::Result<()> {
    let (o, n) = (l.offset, l.n);
    let mut values = Vec::new();
    for c in written(st) {
        let col = (c.get)(st);
        let w = col.width();
        let d = file.dataset(&particle_set(c.name))?;
        for lo in (0..n).step_by(ROWS_PER_WRITE) {
            let hi = (lo + ROWS_PER_WRITE).min(n);
            values.clear();
            col.pack_range(lo, hi, &mut values);
            let rows = o + lo..o + hi;
            match (c.kind, w) {
                (Kind::Id, _) => {
                    let ids: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
                    d.write_slice(&ids, rows)?
                }
                (Kind::Real, 1) => d.write_slice(&values, rows)?,
                (Kind::Real, w) => {
                    let view =
                        ndarray::ArrayView2::from_shape((hi - lo, w), &values).expect("rows x w");
                    d.write_slice(view, (rows, ..))?
                }
            }
        }
    }
    Ok(())
}

fn write_pairs(file: &hdf5::File, snap: &SnapshotView, l: &Layout) -> hdf5::Result<()> {
    let p = &snap.pairs;
    let (po, pn) = (l.poffset, p.len());
    if pn == 0 {
        return Ok(());
    }
    let ids: Vec<u64> = p.keys.iter().flat_map(|k| [k.0, k.1]).collect();
    let ids = ndarray::ArrayView2::from_shape((pn, 2), &ids).expect("m x 2");
    file.dataset("contacts/pair_ids")?
        .write_slice(ids, (po..po + pn, ..))?;
    if p.width > 0 {
        let hs = ndarray::ArrayView2::from_shape((pn, p.width), &p.values).expect("m x w");
        file.dataset("contacts/pair_history")?
            .write_slice(hs, (po..po + pn, ..))?;
    }
    Ok(())
}

/// Ends the process if a checkpoint write has not finished within its time: a rank stuck
/// in a collective call of a file system that stopped answering cannot be unwound, and a
/// hung job burns its allocation. Disarmed when dropped.
struct Watchdog {
    done: Option<std::sync::mpsc::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Watchdog {
    fn arm(timeout_s: f64, tmp: &Path, path: &Path, root: bool) -> Watchdog {
        if timeout_s.is_nan() || timeout_s <= 0.0 {
            return Watchdog {
                done: None,
                thread: None,
            };
        }
        // The other ranks wait a little longer, so that rank 0 can remove the temporary
        // file and print its line before mpirun reacts to the first exit.
        let timeout_s = if root {
            timeout_s
        } else {
            timeout_s + WATCHDOG_GRACE_S
        };
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let (tmp, path) = (tmp.to_path_buf(), path.to_path_buf());
        let thread = std::thread::spawn(move || {
            if let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
                rx.recv_timeout(Duration::from_secs_f64(timeout_s))
            {
                if root {
                    space::remove_if_present(&tmp);
                    crate::error::print_line(&format!(
                        "granpack: error: {}: the checkpoint write did not finish within run.checkpoint_timeout = {timeout_s} s (a file system that stopped answering?); the run ends, earlier checkpoints are kept",
                        path.display()
                    ));
                }
                // Not exit(): its handlers would call into HDF5 and MPI, which are stuck.
                // SAFETY: _exit takes no pointers and ends the process at once.
                unsafe { libc::_exit(1) };
            }
        });
        Watchdog {
            done: Some(tx),
            thread: Some(thread),
        }
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        if let Some(tx) = self.done.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
