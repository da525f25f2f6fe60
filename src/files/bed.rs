//! A bed to start from, read from a file as untrusted input (`particles.distribution =
//! "file"`): granpack's own final.h5 or a checkpoint, a CSV of `d,x,y,z` (optionally
//! velocities and spins), or a LAMMPS/LIGGGHTS data file (`atom_style sphere` or
//! `granular`).
//!
//! The rows are streamed: text line by line, HDF5 in blocks of [`BLOCK`] rows, each row
//! handed to the caller as it is read and checked, so a rank keeps only the rows it wants
//! (its slab) and none holds the whole bed. Every rank reads the file itself, in
//! parallel, and meets the same error at the same row. A bad row is one line naming the
//! file, the row (a line of a text file, a row of an HDF5 dataset) and what is wrong.

use crate::error::{Error, Result};
use std::io::BufRead;
use std::path::Path;

/// Rows of an HDF5 dataset read at a time.
pub const BLOCK: usize = 1 << 16;

/// Relative difference allowed between a file's box and the scene's: the same numbers
/// written and read again agree to rounding.
const BOX_RTOL: f64 = 1e-9;

/// The kinds of file a bed can come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// granpack's final.h5 or a checkpoint.
    Granpack,
    /// A header `d,x,y,z` (then `vx,vy,vz`, then `wx,wy,wz`), one row per sphere, SI.
    Csv,
    /// A LAMMPS data file of `atom_style sphere` (LIGGGHTS: `granular`).
    LammpsData,
}

impl Format {
    /// `particles.file_format`; `auto` tells HDF5 by its signature, a CSV by the
    /// extension `.csv` and a data file by `.data`, `.lmp` or `.dat`.
    pub fn of(path: &Path, given: &str) -> std::result::Result<Format, String> {
        match given {
            "granpack" => Ok(Format::Granpack),
            "csv" => Ok(Format::Csv),
            "lammps_data" => Ok(Format::LammpsData),
            "auto" => {
                let mut sig = [0u8; 8];
                let hdf5 = std::fs::File::open(path)
                    .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut sig))
                    .is_ok()
                    && &sig == b"\x89HDF\r\n\x1a\n";
                let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase());
                match (hdf5, ext.as_deref()) {
                    (true, _) => Ok(Format::Granpack),
                    (false, Some("csv")) => Ok(Format::Csv),
                    (false, Some("data" | "lmp" | "dat")) => Ok(Format::LammpsData),
                    _ => Err(format!(
                        "cannot tell the format of `{}` (not HDF5; extension not .csv, .data, .lmp or .dat): set particles.file_format",
                        path.display()
                    )),
                }
            }
            other => Err(format!(
                "unknown format `{other}` (allowed: auto, granpack, csv, lammps_data)"
            )),
        }
    }
}

/// One sphere as read: its id (0-based: a CSV's row order, a data file's id - 1), its
/// diameter, centre, velocity and angular velocity (SI), and the density a data file
/// gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub id: u64,
    pub d: f64,
    pub x: [f64; 3],
    pub v: [f64; 3],
    pub w: [f64; 3],
    pub density: Option<f64>,
}

/// What a file holds, row by row; a data file's velocities come in a section of their
/// own, after every sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Item {
    Sphere(Row),
    Velocity { id: u64, v: [f64; 3], w: [f64; 3] },
}

/// Where a row is, for messages: `file:line` or `file: dataset row k`.
pub struct Place<'a> {
    path: &'a Path,
    line: Option<usize>,
    dataset: &'a str,
    row: usize,
}

impl std::fmt::Display for Place<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}", self.path.display()),
            None => write!(
                f,
                "{}: {} row {}",
                self.path.display(),
                self.dataset,
                self.row
            ),
        }
    }
}

fn at(place: &Place, what: impl std::fmt::Display) -> Error {
    Error::input(format!("{place}: {what}"))
}

/// Read every item of the bed in `path`, checking each sphere against the box
/// [0, box_size]: finite numbers, a positive diameter narrower than the box, the centre
/// inside, ids 0..n each once. `f` gets each item as it is read (and may refuse it with
/// an error of its own). Returns the number of spheres.
pub fn read(
    path: &Path,
    format: Format,
    box_size: [f64; 3],
    f: &mut dyn FnMut(&Item, &Place) -> Result<()>,
) -> Result<u64> {
    crate::files::input::regular_file(path, "bed file", None)?;
    let mut seen = Seen::default();
    let mut check = |item: &Item, place: &Place| -> Result<()> {
        match item {
            Item::Sphere(r) => {
                check_sphere(r, box_size, place)?;
                seen.mark(r.id, place)?;
            }
            Item::Velocity { id, .. } if !seen.has(*id) => {
                return Err(at(
                    place,
                    format!(
                        "velocities of atom {}, which the Atoms section does not have",
                        id + 1
                    ),
                ))
            }
            Item::Velocity { .. } => {}
        }
        f(item, place)
    };
    match format {
        Format::Csv => super::bed_text::csv(path, &mut check)?,
        Format::LammpsData => super::bed_text::lammps_data(path, box_size, &mut check)?,
        Format::Granpack => granpack(path, box_size, &mut check)?,
    }
    seen.complete(path)
}

/// Ids met so far: each at most once, and at the end 0..n all of them.
#[derive(Default)]
struct Seen {
    bits: Vec<u64>,
    count: u64,
    largest: u64,
}

impl Seen {
    fn mark(&mut self, id: u64, place: &Place) -> Result<()> {
        let (word, bit) = ((id / 64) as usize, id % 64);
        if word >= self.bits.len() {
            // Each format bounds its ids by its count; this is a backstop (512 MB).
            if id >= 1 << 32 {
                return Err(at(place, format!("id {id} is beyond any bed")));
            }
            self.bits.resize(word + 1, 0);
        }
        if self.bits[word] >> bit & 1 == 1 {
            return Err(at(place, format!("particle {id} appears twice")));
        }
        self.bits[word] |= 1 << bit;
        self.count += 1;
        self.largest = self.largest.max(id);
        Ok(())
    }

    fn has(&self, id: u64) -> bool {
        let word = (id / 64) as usize;
        word < self.bits.len() && self.bits[word] >> (id % 64) & 1 == 1
    }

    fn complete(&self, path: &Path) -> Result<u64> {
        if self.count == 0 {
            return Err(Error::input(format!(
                "{}: no particles in the file",
                path.display()
            )));
        }
        if self.largest + 1 != self.count {
            let missing = (0..=self.largest)
                .find(|&i| self.bits[(i / 64) as usize] >> (i % 64) & 1 == 0)
                .unwrap_or(0);
            return Err(Error::input(format!(
                "{}: {} particles with ids up to {}: particle {missing} is missing (ids must run 0..n-1, a data file's 1..n)",
                path.display(),
                self.count,
                self.largest
            )));
        }
        Ok(self.count)
    }
}

fn check_sphere(r: &Row, box_size: [f64; 3], place: &Place) -> Result<()> {
    let values = [r.d].into_iter().chain(r.x).chain(r.v).chain(r.w);
    if let Some(bad) = values.chain(r.density).find(|x| !x.is_finite()) {
        return Err(at(place, format!("{bad} is not a finite number")));
    }
    if r.d <= 0.0 {
        return Err(at(place, format!("diameter {:e} m must be > 0", r.d)));
    }
    let narrowest = box_size.iter().cloned().fold(f64::INFINITY, f64::min);
    if r.d >= narrowest {
        return Err(at(
            place,
            format!(
                "diameter {:e} m is not narrower than the box ({narrowest:e} m)",
                r.d
            ),
        ));
    }
    if let Some(k) = (0..3).find(|&k| !(r.x[k] > 0.0 && r.x[k] < box_size[k])) {
        return Err(at(
            place,
            format!(
                "centre ({:e}, {:e}, {:e}) m is outside the box: {} must be in (0, {:e}) m",
                r.x[0],
                r.x[1],
                r.x[2],
                ["x", "y", "z"][k],
                box_size[k]
            ),
        ));
    }
    if let Some(rho) = r.density.filter(|&d| d <= 0.0) {
        return Err(at(place, format!("density {rho:e} kg/m^3 must be > 0")));
    }
    Ok(())
}

/// A file's box [lo, hi] per axis against the scene's [0, box_size]: `what` names it.
pub fn same_box(
    path: &Path,
    what: &str,
    lo: [f64; 3],
    hi: [f64; 3],
    box_size: [f64; 3],
) -> Result<()> {
    let off = |a: f64, b: f64, l: f64| (a - b).abs() > BOX_RTOL * l;
    if (0..3).any(|k| off(lo[k], 0.0, box_size[k]) || off(hi[k], box_size[k], box_size[k])) {
        let shown = |a: [f64; 3], b: [f64; 3]| {
            (0..3)
                .map(|k| format!("{:e} .. {:e}", a[k], b[k]))
                .collect::<Vec<_>>()
                .join(", ")
        };
        return Err(Error::input(format!(
            "{}: {what} {} m is not the scene's box {} m (box.size; a bed from a file keeps its box unscaled)",
            path.display(),
            shown(lo, hi),
            shown([0.0; 3], box_size)
        )));
    }
    Ok(())
}

/// granpack's final.h5 or checkpoint: `particles/{id, radius, position, velocity,
/// angular_velocity}` in blocks, in the box the file records.
fn granpack(
    path: &Path,
    box_size: [f64; 3],
    f: &mut dyn FnMut(&Item, &Place) -> Result<()>,
) -> Result<()> {
    let shown = path.display();
    let file = hdf5::File::open(path).map_err(|e| Error::input(format!("{shown}: HDF5: {e}")))?;
    let b = file_box(&file)
        .ok_or_else(|| {
            Error::input(format!(
                "{shown}: not a granpack final.h5 or checkpoint: no box_size attribute and no box in its physics figures"
            ))
        })?;
    same_box(path, "the file's box", [0.0; 3], b, box_size)?;
    let dataset = |name: &str| {
        file.dataset(name).map_err(|_| {
            Error::input(format!(
                "{shown}: not a granpack final.h5 or checkpoint: no dataset `{name}`"
            ))
        })
    };
    let id = dataset("particles/id")?;
    let n = id.shape().first().copied().unwrap_or(0);
    // Each row's id alone takes 8 bytes: more rows than the file holds are not stored.
    let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    if n as u64 > bytes / 8 {
        return Err(Error::input(format!(
            "{shown}: particles/id has {n} rows, more than a file of {bytes} bytes holds"
        )));
    }
    let names = [
        "particles/radius",
        "particles/position",
        "particles/velocity",
        "particles/angular_velocity",
    ];
    let sets: Vec<hdf5::Dataset> = names.iter().map(|n| dataset(n)).collect::<Result<_>>()?;
    for (s, name) in sets.iter().zip(names) {
        let want: &[usize] = if name == "particles/radius" {
            &[n]
        } else {
            &[n, 3]
        };
        if s.shape() != want {
            return Err(Error::input(format!(
                "{shown}: {name}: shape {:?}, expected {want:?} (particles/id has {n} rows)",
                s.shape()
            )));
        }
    }
    let unreadable = |name: &str| Error::input(format!("{shown}: {name} cannot be read"));
    for start in (0..n).step_by(BLOCK) {
        let end = (start + BLOCK).min(n);
        let ids: Vec<u64> = id
            .read_slice_1d(start..end)
            .map_err(|_| unreadable("particles/id"))?
            .to_vec();
        let radius: Vec<f64> = sets[0]
            .read_slice_1d(start..end)
            .map_err(|_| unreadable(names[0]))?
            .to_vec();
        let mut vecs = Vec::with_capacity(3);
        for (s, name) in sets[1..].iter().zip(&names[1..]) {
            let a: ndarray::Array2<f64> = s
                .read_slice_2d((start..end, ..))
                .map_err(|_| unreadable(name))?;
            vecs.push(a);
        }
        if let Some(k) = ids.iter().position(|&i| i >= n as u64) {
            let place = Place {
                path,
                line: None,
                dataset: "particles/id",
                row: start + k,
            };
            return Err(at(
                &place,
                format!("id {} is not below the {n} rows", ids[k]),
            ));
        }
        for k in 0..end - start {
            let three = |a: &ndarray::Array2<f64>| [a[[k, 0]], a[[k, 1]], a[[k, 2]]];
            let row = Row {
                id: ids[k],
                d: 2.0 * radius[k],
                x: three(&vecs[0]),
                v: three(&vecs[1]),
                w: three(&vecs[2]),
                density: None,
            };
            let place = Place {
                path,
                line: None,
                dataset: "particles",
                row: start + k,
            };
            f(&Item::Sphere(row), &place)?;
        }
    }
    Ok(())
}

/// The box a granpack file records: final.h5's `box_size` attribute, or a checkpoint's
/// `physics` figures (`box_x = ...`).
pub fn file_box(file: &hdf5::File) -> Option<[f64; 3]> {
    if let Ok(b) = file.attr("box_size").and_then(|a| a.read_raw::<f64>()) {
        return <[f64; 3]>::try_from(b).ok();
    }
    let physics = file
        .attr("physics")
        .and_then(|a| a.read_scalar::<hdf5::types::VarLenUnicode>())
        .ok()?;
    let figure = |name: &str| {
        physics.as_str().lines().find_map(|l| {
            let (k, v) = l.split_once('=')?;
            (k.trim() == name).then(|| v.trim().parse::<f64>().ok())?
        })
    };
    Some([figure("box_x")?, figure("box_y")?, figure("box_z")?])
}

/// The lines of a text file, numbered from 1, read as they come.
pub(super) fn lines(path: &Path) -> Result<impl Iterator<Item = Result<(usize, String)>> + '_> {
    let file = std::fs::File::open(path)
        .map_err(|e| Error::input(format!("{}: cannot read bed file: {e}", path.display())))?;
    Ok(std::io::BufReader::new(file)
        .lines()
        .enumerate()
        .map(move |(k, l)| {
            l.map(|l| (k + 1, l)).map_err(|e| {
                Error::input(format!(
                    "{}:{}: cannot read bed file: {e}",
                    path.display(),
                    k + 1
                ))
            })
        }))
}

/// A place for text rows.
pub(super) fn line_place(path: &Path, line: usize) -> Place<'_> {
    Place {
        path,
        line: Some(line),
        dataset: "",
        row: 0,
    }
}

/// A field of a text row as a number.
pub(super) fn number(field: &str, place: &Place) -> Result<f64> {
    super::csv::number(field).map_err(|m| at(place, m))
}
