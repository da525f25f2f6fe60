//! Writing one HDF5 file from every rank (checkpoints, final.h5), so that a failure on
//! any rank ends the same way on every rank.
//!
//! HDF5's create, flush and close are collective over MPI-IO: a rank that leaves early
//! while the others are inside one of them hangs the job. So no rank returns on its own.
//! Each phase (create the file, claim the disk, create its datasets, write this rank's
//! rows, flush, close) records its failure, and all ranks take the verdict of
//! [`Comm::agree`] before the next collective call. Only rank 0 writes HDF5's own
//! structures; the others write just their rows, so that their failures are met outside
//! HDF5's collective calls. On a failure every rank abandons the file together, without
//! closing it (see [`abandon`]); the caller's rank 0 removes it.

use crate::error::{Error, Result};
use crate::files::space;
use crate::parallel::Comm;
use hdf5::plist::file_access::MetadataWriteStrategy;
use mpi::traits::AsRaw;
use std::path::Path;

/// HDF5's own structures in a file (`state::snapshot::FILE_METADATA_BYTES`).
pub const METADATA_BYTES: u64 = crate::state::snapshot::FILE_METADATA_BYTES;

/// Create, fill, flush and close the file at `tmp` with every rank in step: `create`
/// makes the attributes and empty datasets (the same calls on every rank), `rows` writes
/// this rank's part. Rank 0 first claims `bytes` of disk for the file (`what` names it
/// in the error: "checkpoint", "results"); `path` is the name errors give.
pub fn write(
    comm: &Comm,
    tmp: &Path,
    path: &Path,
    bytes: u64,
    what: &str,
    create: impl FnOnce(&hdf5::File) -> hdf5::Result<()>,
    rows: impl FnOnce(&hdf5::File) -> hdf5::Result<()>,
) -> Result<()> {
    let e = |err: hdf5::Error| Error::run(format!("{}: HDF5 error: {err}", path.display()));
    let created = match comm.raw_world() {
        Some(world) => hdf5::plist::FileAccess::try_new()
            .map(|defaults| {
                // Rank 0 alone writes HDF5's own structures: the other ranks write only
                // their rows, inside `rows`, where a failure is theirs to report and the
                // ranks agree on it. (Spread over the ranks, a write failing on one of
                // them inside HDF5's collective flush leaves the ranks in different
                // collective calls, a hang no agreement outside HDF5 can mend.)
                let mut mdc = defaults.mdc_config();
                mdc.metadata_write_strategy = MetadataWriteStrategy::ProcessZeroOnly;
                mdc
            })
            .and_then(|mdc| {
                hdf5::FileBuilder::new()
                    .with_fapl(|p| p.mpio(world.as_raw(), None).mdc_config(&mdc))
                    .create(tmp)
            }),
        None => hdf5::File::create(tmp),
    }
    .map_err(e);
    comm.agree_on(&created)?;
    let file = created?;
    // Claim the disk space before HDF5 writes anything: a full disk or quota met inside
    // HDF5's collective flush desynchronises the ranks there (one fails and moves on, the
    // others wait), which no agreement outside HDF5 can mend.
    let reserved = if comm.is_root() {
        reserve(tmp, bytes)
            .map_err(|m| Error::run(format!("{}: no room for the {what}: {m}", path.display())))
    } else {
        Ok(())
    };
    let mut outcome = comm.agree(reserved);
    if outcome.is_ok() {
        outcome = comm.agree(create(&file).map_err(e));
    }
    if outcome.is_ok() {
        outcome = comm.agree(rows(&file).map_err(e));
    }
    if outcome.is_ok() {
        outcome = comm.agree(file.flush().map_err(e));
    }
    if outcome.is_err() {
        abandon(file);
        return outcome;
    }
    comm.agree(file.close().map_err(e))
}

/// Give up a file whose writing failed (every rank, after agreeing on the failure). It is
/// not closed: closing makes HDF5 write its structures again, collectively, and a rank
/// whose writes keep failing (an I/O error that is not a full disk) would leave that
/// collective on its own while the others wait in it. The handle stays open until the
/// process ends, which it then does with `_exit` after its one line
/// ([`space::hdf5_unusable`]): MPI_Finalize would try to close the file.
fn abandon(file: hdf5::File) {
    std::mem::forget(file);
    space::mark_hdf5_unusable();
}

/// [`space::reserve`], skipped in the fault-injection test of a full disk met inside HDF5.
fn reserve(path: &Path, bytes: u64) -> std::result::Result<(), String> {
    if super::checkpoint::fault("no-reserve").is_some() {
        return Ok(());
    }
    space::reserve(path, bytes)
}
