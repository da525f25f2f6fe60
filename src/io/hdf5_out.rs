//! final.h5: the settled bed in SI units (layout in docs/formats.md).
//!
//! /particles/{id, radius, position, velocity, angular_velocity, vdw_force,
//! contact_force} in id order (and `species` in a scene with species), /contacts/{pair_ids,
//! normal_force} in id-pair order, root attributes `config` (the effective scene TOML),
//! `granpack_version`, `box_size`, `step`, `time` (and `species_names`). Written by every rank at once ([`collective::write`]): each its block
//! of ids as one hyperslab, so the file is the same on any rank count.

use super::collective::{self, METADATA_BYTES};
use crate::error::{Error, Result};
use crate::parallel::bed::KeyBlock;
use crate::parallel::Comm;
use hdf5::types::VarLenUnicode;
use std::path::Path;

/// f64 values per particle row of [`FinalBed::particles`]: radius, then position,
/// velocity, angular velocity, van der Waals force and contact force (3 each); a scene
/// with species adds the species index.
pub const PARTICLE_ROW: usize = 16;

/// The vector datasets of /particles, in row order after the radius.
const VECTORS: [&str; 5] = [
    "position",
    "velocity",
    "angular_velocity",
    "vdw_force",
    "contact_force",
];

/// What final.h5 holds, this rank's part of it.
pub struct FinalBed<'a> {
    /// This rank's block of particles in id order: keys are the ids, rows
    /// [`PARTICLE_ROW`] values each.
    pub particles: &'a KeyBlock,
    /// This rank's block of the touching pairs in id order: keys `id_lo << 32 | id_hi`,
    /// rows the magnitude of the normal contact force (N).
    pub contacts: &'a KeyBlock,
    /// The effective scene TOML.
    pub config_text: &'a str,
    pub box_size: [f64; 3],
    pub step: u64,
    pub time: f64,
    /// The species' names, in index order (None: no species; rows without the index).
    pub species_names: Option<Vec<String>>,
}

/// Bytes per particle of final.h5: id, radius, five vectors; per pair: two ids, a force.
const PARTICLE_BYTES: u64 = 8 * (2 + 3 * 5);
const PAIR_BYTES: u64 = 8 * 3;

/// Size of final.h5 for these many particles and pairs (with a species index each, or
/// not).
pub fn estimated_bytes(particles: u64, pairs: u64, config_len: usize, species: bool) -> u64 {
    let per_particle = PARTICLE_BYTES + if species { 8 } else { 0 };
    particles * per_particle + pairs * PAIR_BYTES + 2 * config_len as u64 + METADATA_BYTES
}

/// Write the bed to `tmp` from every rank, each its own rows (collective; the caller
/// renames it with stats.json and removes it on failure). `path` is the name errors give.
pub fn write_final(comm: &Comm, tmp: &Path, path: &Path, f: &FinalBed) -> Result<()> {
    let (np, nc) = (f.particles.total, f.contacts.total);
    let species = f.species_names.is_some();
    let bytes = estimated_bytes(np as u64, nc as u64, f.config_text.len(), species);
    let text: VarLenUnicode = f
        .config_text
        .parse()
        .map_err(|_| Error::run("config text is not valid for HDF5".to_string()))?;
    collective::write(
        comm,
        tmp,
        path,
        bytes,
        "results",
        |file| create(file, f, &text),
        |file| write_rows(file, f),
    )
}

/// Attributes and empty datasets (the same calls on every rank).
fn create(file: &hdf5::File, f: &FinalBed, config: &VarLenUnicode) -> hdf5::Result<()> {
    file.new_attr::<VarLenUnicode>()
        .create("config")?
        .write_scalar(config)?;
    let version: VarLenUnicode = env!("CARGO_PKG_VERSION").parse().expect("ascii version");
    file.new_attr::<VarLenUnicode>()
        .create("granpack_version")?
        .write_scalar(&version)?;
    file.new_attr::<f64>()
        .shape(3)
        .create("box_size")?
        .write_raw(&f.box_size)?;
    file.new_attr::<u64>()
        .create("step")?
        .write_scalar(&f.step)?;
    file.new_attr::<f64>()
        .create("time")?
        .write_scalar(&f.time)?;
    let n = f.particles.total;
    let g = file.create_group("particles")?;
    g.new_dataset::<u64>().shape(n).create("id")?;
    g.new_dataset::<f64>().shape(n).create("radius")?;
    for name in VECTORS {
        g.new_dataset::<f64>().shape((n, 3)).create(name)?;
    }
    if let Some(names) = &f.species_names {
        g.new_dataset::<u64>().shape(n).create("species")?;
        let joined: VarLenUnicode = names.join(",").parse().expect("names without NUL");
        file.new_attr::<VarLenUnicode>()
            .create("species_names")?
            .write_scalar(&joined)?;
    }
    let m = f.contacts.total;
    let c = file.create_group("contacts")?;
    c.new_dataset::<u64>().shape((m, 2)).create("pair_ids")?;
    c.new_dataset::<f64>().shape(m).create("normal_force")?;
    Ok(())
}

/// This rank's rows at its offsets (independent writes).
fn write_rows(file: &hdf5::File, f: &FinalBed) -> hdf5::Result<()> {
    let p = f.particles;
    let (o, n) = (p.offset, p.keys.len());
    if n > 0 {
        file.dataset("particles/id")?
            .write_slice(&p.keys, o..o + n)?;
        let radius: Vec<f64> = (0..n).map(|k| p.row(k)[0]).collect();
        file.dataset("particles/radius")?
            .write_slice(&radius, o..o + n)?;
        for (v, name) in VECTORS.iter().enumerate() {
            let values: Vec<f64> = (0..n)
                .flat_map(|k| p.row(k)[1 + 3 * v..4 + 3 * v].iter().copied())
                .collect();
            let view = ndarray::ArrayView2::from_shape((n, 3), &values).expect("n x 3");
            file.dataset(&format!("particles/{name}"))?
                .write_slice(view, (o..o + n, ..))?;
        }
        if f.species_names.is_some() {
            let species: Vec<u64> = (0..n).map(|k| p.row(k)[PARTICLE_ROW] as u64).collect();
            file.dataset("particles/species")?
                .write_slice(&species, o..o + n)?;
        }
    }
    let c = f.contacts;
    let (o, m) = (c.offset, c.keys.len());
    if m > 0 {
        let ids: Vec<u64> = c
            .keys
            .iter()
            .flat_map(|k| [k >> 32, k & 0xffff_ffff])
            .collect();
        let view = ndarray::ArrayView2::from_shape((m, 2), &ids).expect("m x 2");
        file.dataset("contacts/pair_ids")?
            .write_slice(view, (o..o + m, ..))?;
        file.dataset("contacts/normal_force")?
            .write_slice(&(0..m).map(|k| c.row(k)[0]).collect::<Vec<f64>>(), o..o + m)?;
    }
    Ok(())
}
