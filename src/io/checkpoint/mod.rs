//! Checkpoints: the complete state of a run in one parallel HDF5 file.
//!
//! Every rank writes its own rows (hyperslabs) of each dataset through MPI-IO; nothing is
//! gathered. What is written is a [`SnapshotView`](crate::state::SnapshotView) (the engine's share of the state on this
//! rank); what is read is a [`Snapshot`](crate::state::Snapshot). The particle datasets are the checkpointed columns
//! of the store's column table (`state::COLUMNS`), their widths those of the scene's
//! contact law. The file is written under a temporary name and renamed only after every rank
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

pub use read::{read, validate};
pub use write::write;

use std::path::{Path, PathBuf};

pub const FORMAT_VERSION: u64 = 1;

/// The link in a run's folder to its newest complete checkpoint.
pub const LATEST: &str = "latest.h5";

/// Attribute of a checkpoint whose run writes its side outputs under their pending
/// names: [`PENDING`], or [`REPLACING`] when its results replace an earlier run's;
/// absent otherwise.
pub const SIDE_OUTPUTS: &str = "side_outputs";
pub const PENDING: &str = "pending";
pub const REPLACING: &str = "replacing";
/// Attribute: the id of the run that wrote the checkpoint (restarts keep it).
pub const RUN_ID: &str = "run_id";

/// The run id of the checkpoint at `path`, if it can be read (0 for files written before
/// runs had ids).
pub fn run_id_of(path: &Path) -> Option<u64> {
    let file = hdf5::File::open(path).ok()?;
    match file.attr(RUN_ID) {
        Ok(a) => a.read_scalar::<u64>().ok(),
        Err(_) => file.attr("format_version").ok().map(|_| 0),
    }
}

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
pub(crate) fn fault(name: &str) -> Option<String> {
    let v = std::env::var(FAULT_ENV).ok()?;
    v.split(',').find_map(|f| match f.strip_prefix(name) {
        Some("") => Some(String::new()),
        Some(rest) => rest.strip_prefix(':').map(str::to_string),
        None => None,
    })
}

/// Name of the checkpoint of `step` in `dir`.
pub fn name(dir: &Path, step: u64) -> PathBuf {
    dir.join(format!("checkpoint_{step:010}.h5"))
}

/// Whether `file_name` is a checkpoint's name (or its sidecar's).
pub fn is_checkpoint_name(file_name: &str) -> bool {
    file_name.starts_with("checkpoint_")
        && (file_name.ends_with(".h5") || file_name.ends_with(".xmf"))
}

/// The dataset of a particle column.
fn particle_set(name: &str) -> String {
    format!("particles/{name}")
}
