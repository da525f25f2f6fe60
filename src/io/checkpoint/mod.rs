//! Checkpoints: the complete state of a run in one parallel HDF5 file.
//!
//! Every rank writes its own rows (hyperslabs) of each dataset through MPI-IO; nothing is
//! gathered. The file is written under a temporary name and renamed only after every rank
//! has closed it and all ranks agreed that every step succeeded ([`write`]); a failure
//! anywhere, a crash or a full disk leave the previous checkpoint intact. `DIR/latest.h5`
//! (a relative symbolic link) is moved onto each checkpoint after its rename. Layout
//! (format version 1) in docs/formats.md.
//!
//! Reading ([`read`]): a checkpoint is untrusted input. Every rank reads and validates
//! the whole file (shapes, finite values, ids, positions, the config against the stored
//! values) before anything else happens, and keeps the particles of its slab, so a
//! checkpoint restarts on any number of ranks.

mod read;
mod write;

pub use read::read;
pub use write::{estimated_bytes, write};

use crate::engine::{Equilibrium, Simulation, Store};
use crate::physics::Vec3;
use std::path::{Path, PathBuf};

pub const FORMAT_VERSION: u64 = 1;

/// The link in a run's folder to its newest complete checkpoint.
pub const LATEST: &str = "latest.h5";

/// Environment switch for the fault-injection tests, a comma-separated list of
/// - `abort-during-checkpoint[:STEP]`: every rank aborts after writing the particle rows
///   of the checkpoint (of STEP), before the file is closed and renamed;
/// - `write-error-on-rank:R`: rank R's row writes fail as an I/O error would;
/// - `no-space-check`: skip the free-space check before a checkpoint, so that a full disk
///   is met when the file's space is claimed;
/// - `no-reserve`: do not claim the space either, so that a full disk is met inside
///   HDF5's writes (where only the watchdog ends the run);
/// - `final-write-error`: writing stats.json fails, after final.h5 was written.
pub const FAULT_ENV: &str = "GRANPACK_FAULT";

/// The value of fault `name` in [`FAULT_ENV`]: Some("") for a bare name, Some(arg) for
/// `name:arg`, None if absent.
fn fault(name: &str) -> Option<String> {
    let v = std::env::var(FAULT_ENV).ok()?;
    v.split(',').find_map(|f| match f.strip_prefix(name) {
        Some("") => Some(String::new()),
        Some(rest) => rest.strip_prefix(':').map(str::to_string),
        None => None,
    })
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

/// Per-particle vectors in the file, in this order of datasets.
const VEC_SETS: [&str; 5] = [
    "position",
    "velocity",
    "angular_velocity",
    "force",
    "torque",
];

/// Per-particle scalars in the file.
const SCALAR_SETS: [&str; 3] = ["radius", "mass", "damp_rate"];

/// Name of the checkpoint of `step` in `dir`.
pub fn name(dir: &Path, step: u64) -> PathBuf {
    dir.join(format!("checkpoint_{step:010}.h5"))
}

/// Whether `file_name` is a checkpoint's name (or its sidecar's).
pub fn is_checkpoint_name(file_name: &str) -> bool {
    file_name.starts_with("checkpoint_")
        && (file_name.ends_with(".h5") || file_name.ends_with(".xmf"))
}

/// A checkpoint as read from disk: header, all particles, all pair histories.
pub struct Loaded {
    pub header: Header,
    pub store: Store,
    pub pairs: Vec<((u64, u64), Vec3)>,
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
