//! final.h5: the settled bed in SI units (layout in docs/formats.md).
//!
//! /particles/{id, radius, position, velocity, angular_velocity, vdw_force,
//! contact_force}, /contacts/{pair_ids, normal_force}, root attributes `config` (the
//! effective scene TOML), `granpack_version`, `box_size`, `step`, `time`.

use super::space;
use crate::error::{Error, Result};
use crate::parallel::GlobalBed;
use crate::physics::Vec3;
use hdf5::types::VarLenUnicode;
use std::path::Path;

fn h5err(path: &Path, e: hdf5::Error) -> Error {
    Error::run(format!("{}: HDF5 error: {e}", path.display()))
}

fn flat(v: &[Vec3]) -> Vec<f64> {
    v.iter().flat_map(|x| [x.x, x.y, x.z]).collect()
}

/// The touching pairs of the final bed (id order) and their normal contact forces (N).
pub struct Contacts<'a> {
    pub pairs: &'a [(u64, u64)],
    pub normal_force: &'a [f64],
}

/// What final.h5 holds.
pub struct FinalBed<'a> {
    pub bed: &'a GlobalBed,
    pub contacts: Contacts<'a>,
    /// The effective scene TOML.
    pub config_text: &'a str,
    pub box_size: [f64; 3],
    pub step: u64,
    pub time: f64,
}

/// Write the bed to `path` (a temporary name: the caller renames it with stats.json,
/// [`super::commit_all`], and removes it on failure).
pub fn write_final(path: &Path, f: &FinalBed) -> Result<()> {
    let (bed, contacts, config_text) = (f.bed, &f.contacts, f.config_text);
    let e = |err| h5err(path, err);
    let file = hdf5::File::create(path).map_err(e)?;
    // Claim the disk first: HDF5 cannot close a file whose flush failed (a full disk).
    let bytes = bed.id.len() as u64 * PARTICLE_BYTES
        + contacts.pairs.len() as u64 * PAIR_BYTES
        + 2 * config_text.len() as u64
        + METADATA_BYTES;
    let written = space::reserve(path, bytes)
        .map_err(|m| Error::run(format!("{}: no room for the results: {m}", path.display())))
        .and_then(|()| fill(&file, path, f));
    let closed = file.close().map_err(e);
    if closed.is_err() {
        space::mark_hdf5_unusable();
    }
    written.and(closed)
}

/// Bytes per particle of final.h5: id, radius, five vectors; per pair: two ids, a force.
const PARTICLE_BYTES: u64 = 8 * (2 + 3 * 5);
const PAIR_BYTES: u64 = 8 * 3;
/// HDF5's own structures, with room to spare.
const METADATA_BYTES: u64 = 16 << 10;

fn fill(file: &hdf5::File, path: &Path, f: &FinalBed) -> Result<()> {
    let (bed, contacts, config_text) = (f.bed, &f.contacts, f.config_text);
    let (box_size, step, time) = (f.box_size, f.step, f.time);
    let e = |err| h5err(path, err);
    {
        let text: VarLenUnicode = config_text
            .parse()
            .map_err(|_| Error::run("config text is not valid for HDF5".to_string()))?;
        file.new_attr::<VarLenUnicode>()
            .create("config")
            .map_err(e)?
            .write_scalar(&text)
            .map_err(e)?;
        let version: VarLenUnicode = env!("CARGO_PKG_VERSION").parse().expect("ascii version");
        file.new_attr::<VarLenUnicode>()
            .create("granpack_version")
            .map_err(e)?
            .write_scalar(&version)
            .map_err(e)?;
        file.new_attr::<f64>()
            .shape(3)
            .create("box_size")
            .map_err(e)?
            .write_raw(&box_size)
            .map_err(e)?;
        file.new_attr::<u64>()
            .create("step")
            .map_err(e)?
            .write_scalar(&step)
            .map_err(e)?;
        file.new_attr::<f64>()
            .create("time")
            .map_err(e)?
            .write_scalar(&time)
            .map_err(e)?;
        let g = file.create_group("particles").map_err(e)?;
        let n = bed.id.len();
        g.new_dataset::<u64>()
            .shape(n)
            .create("id")
            .map_err(e)?
            .write_raw(&bed.id)
            .map_err(e)?;
        g.new_dataset::<f64>()
            .shape(n)
            .create("radius")
            .map_err(e)?
            .write_raw(&bed.radius)
            .map_err(e)?;
        for (name, data) in [
            ("position", &bed.x),
            ("velocity", &bed.v),
            ("angular_velocity", &bed.omega),
            ("vdw_force", &bed.vdw),
            ("contact_force", &bed.contact),
        ] {
            g.new_dataset::<f64>()
                .shape((n, 3))
                .create(name)
                .map_err(e)?
                .write_raw(&flat(data))
                .map_err(e)?;
        }
        let c = file.create_group("contacts").map_err(e)?;
        let m = contacts.pairs.len();
        let ids: Vec<u64> = contacts.pairs.iter().flat_map(|p| [p.0, p.1]).collect();
        c.new_dataset::<u64>()
            .shape((m, 2))
            .create("pair_ids")
            .map_err(e)?
            .write_raw(&ids)
            .map_err(e)?;
        c.new_dataset::<f64>()
            .shape(m)
            .create("normal_force")
            .map_err(e)?
            .write_raw(contacts.normal_force)
            .map_err(e)?;
        drop((g, c));
        file.flush().map_err(e)
    }
}
