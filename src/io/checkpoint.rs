//! Checkpoints: the complete state of a run in one parallel HDF5 file.
//!
//! Every rank writes its own rows (hyperslabs) of each dataset through MPI-IO; nothing is
//! gathered. The file is written under a temporary name and renamed only after every rank
//! has closed (and so flushed) it, so a crash at any moment leaves the previous checkpoint
//! intact. Layout (format version 1) in docs/formats.md.
//!
//! Reading: every rank reads the datasets and keeps the particles of its slab, so a
//! checkpoint restarts on any number of ranks.

use crate::engine::store::N_WALLS;
use crate::engine::{Equilibrium, Simulation, Store};
use crate::error::{Error, Result};
use crate::parallel::Comm;
use crate::physics::Vec3;
use hdf5::types::VarLenUnicode;
use mpi::traits::AsRaw;
use std::path::{Path, PathBuf};

pub const FORMAT_VERSION: u64 = 1;
/// Environment switch for the fault-injection test: `abort-during-checkpoint[:STEP]` makes
/// every rank abort after writing the particle rows of the checkpoint (of STEP), before the
/// file is closed and renamed.
pub const FAULT_ENV: &str = "GRANPACK_FAULT";

fn fault_requested(step: u64) -> bool {
    match std::env::var(FAULT_ENV) {
        Ok(v) => match v.strip_prefix("abort-during-checkpoint") {
            Some("") => true,
            Some(rest) => rest.strip_prefix(':').and_then(|s| s.parse().ok()) == Some(step),
            None => false,
        },
        Err(_) => false,
    }
}

/// Everything a checkpoint holds besides the particles.
#[derive(Debug, Clone)]
pub struct Header {
    pub config: String,
    pub model: String,
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    pub slab_axis: u64,
    pub slab_bounds: Vec<f64>,
    pub equilibrium: Equilibrium,
    /// rebuilds, migrations, rebalances so far.
    pub counters: [u64; 3],
    pub max_damp_number: f64,
}

/// Per-particle values in the file, in this order of datasets.
const VEC_SETS: [&str; 5] = [
    "position",
    "velocity",
    "angular_velocity",
    "force",
    "torque",
];

fn h5(path: &Path, e: hdf5::Error) -> Error {
    Error::run(format!("{}: HDF5 error: {e}", path.display()))
}

fn text(s: &str) -> VarLenUnicode {
    // Config text is UTF-8 from a TOML file; an interior NUL cannot occur in TOML.
    s.parse().unwrap_or_default()
}

/// Name of the checkpoint of `step` in `dir`.
pub fn name(dir: &Path, step: u64) -> PathBuf {
    dir.join(format!("checkpoint_{step:010}.h5"))
}

/// Write a checkpoint of `sim` into `dir` (collective), keep the newest `keep`.
pub fn write(comm: &Comm, sim: &Simulation, dir: &Path, keep: usize) -> Result<PathBuf> {
    let started = std::time::Instant::now();
    let path = name(dir, sim.step);
    let tmp = super::temp_path(&path);
    let st = &sim.store;
    let n = st.n_owned;
    // Rows of this rank start after those of the lower ranks.
    let counts = comm.all_gather_u64(n as u64);
    let offset: u64 = counts[..comm.rank as usize].iter().sum();
    let total: u64 = counts.iter().sum();
    let pairs = owned_pair_histories(sim);
    let pcounts = comm.all_gather_u64(pairs.len() as u64);
    let poffset: u64 = pcounts[..comm.rank as usize].iter().sum();
    let ptotal: u64 = pcounts.iter().sum();
    let e = |err| h5(&path, err);
    {
        let file = match comm.raw_world() {
            Some(world) => hdf5::FileBuilder::new()
                .with_fapl(|p| p.mpio(world.as_raw(), None))
                .create(&tmp),
            None => hdf5::File::create(&tmp),
        }
        .map_err(e)?;
        let h = header_of(sim);
        let attr_str = |name: &str, v: &str| -> hdf5::Result<()> {
            file.new_attr::<VarLenUnicode>()
                .create(name)?
                .write_scalar(&text(v))
        };
        attr_str("config", &h.config).map_err(e)?;
        attr_str("model", &h.model).map_err(e)?;
        attr_str("granpack_version", env!("CARGO_PKG_VERSION")).map_err(e)?;
        for (name, v) in [
            ("format_version", FORMAT_VERSION),
            ("step", h.step),
            ("slab_axis", h.slab_axis),
            ("ranks", comm.size as u64),
        ] {
            file.new_attr::<u64>()
                .create(name)
                .map_err(e)?
                .write_scalar(&v)
                .map_err(e)?;
        }
        for (name, v) in [
            ("time", h.time),
            ("dt", h.dt),
            ("max_damp_number", h.max_damp_number),
        ] {
            file.new_attr::<f64>()
                .create(name)
                .map_err(e)?
                .write_scalar(&v)
                .map_err(e)?;
        }
        let eq = [
            h.equilibrium.calm_steps,
            h.equilibrium.reached_at.is_some() as u64,
            h.equilibrium.reached_at.unwrap_or(0),
        ];
        let state = file.create_group("state").map_err(e)?;
        state
            .new_dataset::<u64>()
            .shape(3)
            .create("equilibrium")
            .map_err(e)?;
        state
            .new_dataset::<u64>()
            .shape(3)
            .create("counters")
            .map_err(e)?;
        state
            .new_dataset::<f64>()
            .shape(h.slab_bounds.len())
            .create("slab_bounds")
            .map_err(e)?;
        let g = file.create_group("particles").map_err(e)?;
        let total = total as usize;
        g.new_dataset::<u64>()
            .shape(total)
            .create("id")
            .map_err(e)?;
        g.new_dataset::<f64>()
            .shape(total)
            .create("radius")
            .map_err(e)?;
        g.new_dataset::<f64>()
            .shape(total)
            .create("mass")
            .map_err(e)?;
        g.new_dataset::<f64>()
            .shape(total)
            .create("damp_rate")
            .map_err(e)?;
        for name in VEC_SETS {
            g.new_dataset::<f64>()
                .shape((total, 3))
                .create(name)
                .map_err(e)?;
        }
        g.new_dataset::<f64>()
            .shape((total, 3 * N_WALLS))
            .create("wall_history")
            .map_err(e)?;
        let c = file.create_group("contacts").map_err(e)?;
        let ptotal = ptotal as usize;
        c.new_dataset::<u64>()
            .shape((ptotal, 2))
            .create("pair_ids")
            .map_err(e)?;
        c.new_dataset::<f64>()
            .shape((ptotal, 3))
            .create("pair_history")
            .map_err(e)?;

        // Datasets exist on every rank now; each writes its own rows.
        if comm.is_root() {
            state
                .dataset("equilibrium")
                .map_err(e)?
                .write_raw(&eq)
                .map_err(e)?;
            state
                .dataset("counters")
                .map_err(e)?
                .write_raw(&h.counters)
                .map_err(e)?;
            state
                .dataset("slab_bounds")
                .map_err(e)?
                .write_raw(&h.slab_bounds)
                .map_err(e)?;
        }
        let (o, n) = (offset as usize, n);
        if n > 0 {
            let rows1 = |name: &str, v: &[f64]| -> hdf5::Result<()> {
                g.dataset(name)?.write_slice(v, o..o + n)
            };
            g.dataset("id")
                .map_err(e)?
                .write_slice(&st.id[..n], o..o + n)
                .map_err(e)?;
            rows1("radius", &st.radius[..n]).map_err(e)?;
            rows1("mass", &st.mass[..n]).map_err(e)?;
            rows1("damp_rate", &st.damp_rate[..n]).map_err(e)?;
            for (name, data) in VEC_SETS
                .iter()
                .zip([&st.x, &st.v, &st.omega, &st.force, &st.torque])
            {
                let flat: Vec<f64> = data[..n].iter().flat_map(|v| [v.x, v.y, v.z]).collect();
                let view = ndarray::ArrayView2::from_shape((n, 3), &flat).expect("n x 3");
                g.dataset(name)
                    .map_err(e)?
                    .write_slice(view, (o..o + n, ..))
                    .map_err(e)?;
            }
            let flat: Vec<f64> = st.wall_history[..n]
                .iter()
                .flat_map(|w| w.iter().flat_map(|v| [v.x, v.y, v.z]))
                .collect();
            let view = ndarray::ArrayView2::from_shape((n, 3 * N_WALLS), &flat).expect("n x 18");
            g.dataset("wall_history")
                .map_err(e)?
                .write_slice(view, (o..o + n, ..))
                .map_err(e)?;
        }
        if fault_requested(sim.step) {
            log::error!("{FAULT_ENV}: aborting during the checkpoint write (fault injection)");
            std::process::abort();
        }
        let (po, pn) = (poffset as usize, pairs.len());
        if pn > 0 {
            let ids: Vec<u64> = pairs.iter().flat_map(|(k, _)| [k.0, k.1]).collect();
            let hs: Vec<f64> = pairs.iter().flat_map(|(_, v)| [v.x, v.y, v.z]).collect();
            let ids = ndarray::ArrayView2::from_shape((pn, 2), &ids).expect("m x 2");
            let hs = ndarray::ArrayView2::from_shape((pn, 3), &hs).expect("m x 3");
            c.dataset("pair_ids")
                .map_err(e)?
                .write_slice(ids, (po..po + pn, ..))
                .map_err(e)?;
            c.dataset("pair_history")
                .map_err(e)?
                .write_slice(hs, (po..po + pn, ..))
                .map_err(e)?;
        }
        file.flush().map_err(e)?;
        // Dropping `file` closes it on every rank (collective for MPI-IO).
    }
    comm.barrier();
    let mut result = Ok(());
    if comm.is_root() {
        result = super::commit(&tmp, &path).and_then(|_| {
            super::xdmf::write_sidecar(&path, total as usize, "particles")?;
            prune(dir, keep);
            Ok(())
        });
    }
    comm.barrier();
    if comm.any(result.is_err()) {
        return Err(result
            .err()
            .unwrap_or_else(|| Error::run("checkpoint failed on rank 0")));
    }
    if comm.is_root() {
        log::info!(
            "checkpoint {} ({total} particles, {ptotal} contact histories) written in {:.3} s",
            path.display(),
            started.elapsed().as_secs_f64()
        );
    }
    Ok(path)
}

/// Keep the newest `keep` checkpoints in `dir` (by step in the name).
fn prune(dir: &Path, keep: usize) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut found: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            n.starts_with("checkpoint_") && n.ends_with(".h5")
        })
        .collect();
    found.sort();
    let excess = found.len().saturating_sub(keep.max(1));
    for old in &found[..excess] {
        let _ = std::fs::remove_file(old);
        let _ = std::fs::remove_file(old.with_extension("xmf"));
    }
}

/// Pair histories this rank is responsible for in the file: pairs whose lower id it owns
/// (each pair is then written exactly once over all ranks), non-zero only.
fn owned_pair_histories(sim: &Simulation) -> Vec<((u64, u64), Vec3)> {
    let st = &sim.store;
    let owned: Vec<u64> = st.id[..st.n_owned].to_vec();
    // Owned ids are sorted at every rebuild and do not change until the next.
    let is_owned = |id: u64| owned.binary_search(&id).is_ok();
    sim.nlist
        .keys
        .iter()
        .zip(&sim.nlist.history)
        .filter(|(k, h)| **h != Vec3::zeros() && is_owned(k.0))
        .map(|(k, h)| (*k, *h))
        .collect()
}

fn header_of(sim: &Simulation) -> Header {
    Header {
        config: sim.scene.config_text.clone(),
        model: sim.scene.model.name().to_string(),
        step: sim.step,
        time: sim.time,
        dt: sim.scene.dt,
        slab_axis: sim.slabs.axis as u64,
        slab_bounds: sim.slabs.bounds.clone(),
        equilibrium: sim.equilibrium,
        counters: [
            sim.totals.rebuilds,
            sim.balance.migrations,
            sim.balance.rebalances,
        ],
        max_damp_number: sim.totals.max_damp_number,
    }
}

/// A checkpoint as read from disk: header, all particles, all pair histories.
pub struct Loaded {
    pub header: Header,
    pub store: Store,
    pub pairs: Vec<((u64, u64), Vec3)>,
}

fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::input(format!("{}: {what}", path.display()))
}

/// Read a checkpoint (every rank reads the whole file). Bad files are input errors.
pub fn read(path: &Path) -> Result<Loaded> {
    if !path.exists() {
        return Err(bad(path, "no such checkpoint file"));
    }
    let file = hdf5::File::open(path).map_err(|_| {
        bad(
            path,
            "not a readable HDF5 file (truncated, or not a checkpoint)",
        )
    })?;
    let corrupt = |what: &str| {
        bad(
            path,
            format!("not a granpack checkpoint or damaged: {what}"),
        )
    };
    let u64_attr = |n: &str| -> Result<u64> {
        file.attr(n)
            .and_then(|a| a.read_scalar::<u64>())
            .map_err(|_| corrupt(n))
    };
    let f64_attr = |n: &str| -> Result<f64> {
        file.attr(n)
            .and_then(|a| a.read_scalar::<f64>())
            .map_err(|_| corrupt(n))
    };
    let str_attr = |n: &str| -> Result<String> {
        file.attr(n)
            .and_then(|a| a.read_scalar::<VarLenUnicode>())
            .map(|s| s.as_str().to_string())
            .map_err(|_| corrupt(n))
    };
    let version = u64_attr("format_version")?;
    if version != FORMAT_VERSION {
        return Err(bad(
            path,
            format!(
                "checkpoint format version {version}, this granpack reads version {FORMAT_VERSION}"
            ),
        ));
    }
    let read_u64 = |n: &str| -> Result<Vec<u64>> {
        file.dataset(n)
            .and_then(|d| d.read_raw::<u64>())
            .map_err(|_| corrupt(n))
    };
    let read_f64 = |n: &str| -> Result<Vec<f64>> {
        file.dataset(n)
            .and_then(|d| d.read_raw::<f64>())
            .map_err(|_| corrupt(n))
    };
    let eq = read_u64("state/equilibrium")?;
    let counters = read_u64("state/counters")?;
    if eq.len() != 3 || counters.len() != 3 {
        return Err(corrupt("state"));
    }
    let header = Header {
        config: str_attr("config")?,
        model: str_attr("model")?,
        step: u64_attr("step")?,
        time: f64_attr("time")?,
        dt: f64_attr("dt")?,
        slab_axis: u64_attr("slab_axis")?,
        slab_bounds: read_f64("state/slab_bounds")?,
        equilibrium: Equilibrium {
            calm_steps: eq[0],
            reached_at: (eq[1] != 0).then_some(eq[2]),
        },
        counters: [counters[0], counters[1], counters[2]],
        max_damp_number: f64_attr("max_damp_number")?,
    };
    let id = read_u64("particles/id")?;
    let n = id.len();
    let radius = read_f64("particles/radius")?;
    let mass = read_f64("particles/mass")?;
    let damp = read_f64("particles/damp_rate")?;
    let vecs: Vec<Vec<f64>> = VEC_SETS
        .iter()
        .map(|s| read_f64(&format!("particles/{s}")))
        .collect::<Result<_>>()?;
    let walls = read_f64("particles/wall_history")?;
    if radius.len() != n
        || mass.len() != n
        || damp.len() != n
        || vecs.iter().any(|v| v.len() != 3 * n)
        || walls.len() != 3 * N_WALLS * n
    {
        return Err(corrupt("particle datasets of different lengths"));
    }
    let v3 = |v: &[f64], k: usize| Vec3::new(v[3 * k], v[3 * k + 1], v[3 * k + 2]);
    let mut store = Store::default();
    for k in 0..n {
        store.push_owned(id[k], radius[k], mass[k], v3(&vecs[0], k));
        store.v[k] = v3(&vecs[1], k);
        store.omega[k] = v3(&vecs[2], k);
        store.force[k] = v3(&vecs[3], k);
        store.torque[k] = v3(&vecs[4], k);
        store.damp_rate[k] = damp[k];
        for w in 0..N_WALLS {
            store.wall_history[k][w] = v3(&walls[3 * N_WALLS * k..], w);
        }
    }
    let pid = read_u64("contacts/pair_ids")?;
    let ph = read_f64("contacts/pair_history")?;
    if pid.len() % 2 != 0 || ph.len() != pid.len() / 2 * 3 {
        return Err(corrupt("contact datasets of different lengths"));
    }
    let pairs = (0..pid.len() / 2)
        .map(|k| ((pid[2 * k], pid[2 * k + 1]), v3(&ph, k)))
        .collect();
    Ok(Loaded {
        header,
        store,
        pairs,
    })
}
