//! The text forms of a bed file ([`super::bed`]): a CSV of spheres, and a LAMMPS/LIGGGHTS
//! data file (`write_data` of `atom_style sphere`, LIGGGHTS `granular`), read line by line.

use super::bed::{line_place, lines, number, same_box, Item, Place, Row};
use crate::error::{Error, Result};
use std::path::Path;

fn at(place: &Place, what: impl std::fmt::Display) -> Error {
    Error::input(format!("{place}: {what}"))
}

/// The CSV headers allowed, by the number of columns they name.
const CSV_HEADERS: [&str; 3] = ["d,x,y,z", "d,x,y,z,vx,vy,vz", "d,x,y,z,vx,vy,vz,wx,wy,wz"];

/// A CSV: `#` lines and empty lines skipped, a header from [`CSV_HEADERS`], then one
/// sphere per line (id = its row, from 0), SI units.
pub fn csv(path: &Path, f: &mut dyn FnMut(&Item, &Place) -> Result<()>) -> Result<()> {
    let mut columns = None;
    let mut id = 0u64;
    for record in super::csv::records(path, "bed file")? {
        let (no, fields) = record?;
        let place = line_place(path, no);
        let Some(n) = columns else {
            let header = fields.join(",");
            columns = Some(
                CSV_HEADERS
                    .iter()
                    .find(|h| **h == header)
                    .map(|h| h.split(',').count())
                    .ok_or_else(|| {
                        at(
                            &place,
                            format!(
                                "header `{header}`: expected {} (SI units: m, m/s, rad/s)",
                                CSV_HEADERS.join(" or ")
                            ),
                        )
                    })?,
            );
            continue;
        };
        if fields.len() != n {
            return Err(at(
                &place,
                format!("{} fields, the header names {n}", fields.len()),
            ));
        }
        let v: Vec<f64> = fields
            .iter()
            .map(|x| number(x, &place))
            .collect::<Result<_>>()?;
        let get = |k: usize| v.get(k).copied().unwrap_or(0.0);
        let row = Row {
            id,
            d: v[0],
            x: [v[1], v[2], v[3]],
            v: [get(4), get(5), get(6)],
            w: [get(7), get(8), get(9)],
            density: None,
        };
        f(&Item::Sphere(row), &place)?;
        id += 1;
    }
    if columns.is_none() {
        return Err(Error::input(format!(
            "{}: bed file: no header and no rows (expected a header {})",
            path.display(),
            CSV_HEADERS[0]
        )));
    }
    Ok(())
}

/// Where a data file is: its header, or the rows of a section.
#[derive(PartialEq)]
enum Part {
    Header,
    Atoms,
    Velocities,
    /// A section the bed does not need (Masses, Pair Coeffs, ...): skipped.
    Other,
}

/// The header of a data file as far as it is read: the atom count and the box.
#[derive(Default)]
struct DataHeader {
    file_bytes: u64,
    atoms: Option<u64>,
    lo: [Option<f64>; 3],
    hi: [Option<f64>; 3],
}

/// A LAMMPS data file: the first line is a title; the header gives `N atoms` and the box
/// (`xlo xhi` ...; a tilted box is refused); `Atoms` rows are `id type diameter density x
/// y z` (image flags after them ignored), `Velocities` rows `id vx vy vz wx wy wz`. Ids
/// run 1..N (granpack numbers them from 0).
pub fn lammps_data(
    path: &Path,
    box_size: [f64; 3],
    f: &mut dyn FnMut(&Item, &Place) -> Result<()>,
) -> Result<()> {
    let mut header = DataHeader {
        file_bytes: std::fs::metadata(path).map(|m| m.len()).unwrap_or(0),
        ..DataHeader::default()
    };
    let mut part = Part::Header;
    let mut atoms = 0u64;
    for line in lines(path)?.skip(1) {
        let (no, text) = line?;
        let place = line_place(path, no);
        let (body, comment) = match text.split_once('#') {
            Some((b, c)) => (b.trim(), c.trim()),
            None => (text.trim(), ""),
        };
        if body.is_empty() {
            continue;
        }
        if let Some(next) = section(body, comment, &place)? {
            if part == Part::Header {
                check_header(path, &header, box_size)?;
            }
            part = next;
            continue;
        }
        let fields: Vec<&str> = body.split_whitespace().collect();
        match part {
            Part::Header => header_line(&fields, &mut header, &place)?,
            Part::Atoms => {
                let sphere = atom(&fields, &place)?;
                let n = header.atoms.unwrap_or(0);
                if sphere.id >= n {
                    return Err(at(
                        &place,
                        format!(
                            "atom id {} is above the {n} atoms of the header",
                            sphere.id + 1
                        ),
                    ));
                }
                f(&Item::Sphere(sphere), &place)?;
                atoms += 1;
            }
            Part::Velocities => f(&velocity(&fields, &place)?, &place)?,
            Part::Other => {}
        }
    }
    let want = header.atoms.unwrap_or(0);
    if atoms != want {
        return Err(Error::input(format!(
            "{}: the header says {want} atoms, the Atoms section has {atoms}",
            path.display()
        )));
    }
    Ok(())
}

/// The section a line opens, if it is a section keyword.
fn section(body: &str, comment: &str, place: &Place) -> Result<Option<Part>> {
    Ok(Some(match body {
        "Atoms" => {
            if !(comment.is_empty() || comment == "sphere" || comment == "granular") {
                return Err(at(
                    place,
                    format!("Atoms of atom_style `{comment}`: granpack reads sphere (LIGGGHTS: granular), rows id type diameter density x y z"),
                ));
            }
            Part::Atoms
        }
        "Velocities" => Part::Velocities,
        "Masses" | "Pair Coeffs" | "PairIJ Coeffs" | "Ellipsoids" | "Lines" | "Triangles"
        | "Bodies" => Part::Other,
        _ => return Ok(None),
    }))
}

fn header_line(fields: &[&str], h: &mut DataHeader, place: &Place) -> Result<()> {
    match fields {
        [n, "atoms"] => {
            let count = n.parse::<u64>().map_err(|_| {
                at(
                    place,
                    format!("`{n} atoms`: the atom count must be a whole number"),
                )
            })?;
            // An Atoms row is at least 14 bytes: a count beyond the file is not its own.
            if count > h.file_bytes / 14 {
                return Err(at(
                    place,
                    format!("{count} atoms cannot fit a file of {} bytes", h.file_bytes),
                ));
            }
            h.atoms = Some(count);
        }
        [lo, hi, axis @ ("xlo" | "ylo" | "zlo"), _] => {
            let k = ["xlo", "ylo", "zlo"]
                .iter()
                .position(|a| a == axis)
                .unwrap();
            h.lo[k] = Some(number(lo, place)?);
            h.hi[k] = Some(number(hi, place)?);
        }
        [_, _, _, "xy", "xz", "yz"] => {
            return Err(at(
                place,
                "a tilted (triclinic) box: the scene's box is orthogonal",
            ))
        }
        _ => {} // atom types, bonds, extra/... per-atom counts: not needed
    }
    Ok(())
}

fn check_header(path: &Path, h: &DataHeader, box_size: [f64; 3]) -> Result<()> {
    if h.atoms.is_none() {
        return Err(Error::input(format!(
            "{}: the header has no `N atoms` line",
            path.display()
        )));
    }
    let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
    for k in 0..3 {
        match (h.lo[k], h.hi[k]) {
            (Some(a), Some(b)) => (lo[k], hi[k]) = (a, b),
            _ => {
                return Err(Error::input(format!(
                    "{}: the header has no `{} {}` line",
                    path.display(),
                    ["xlo", "ylo", "zlo"][k],
                    ["xhi", "yhi", "zhi"][k]
                )))
            }
        }
    }
    same_box(path, "the data file's box", lo, hi, box_size)
}

/// An id of a data file (1..N) as granpack's (0..N-1).
fn data_id(field: &str, place: &Place) -> Result<u64> {
    match field.parse::<u64>() {
        Ok(i) if i >= 1 => Ok(i - 1),
        _ => Err(at(
            place,
            format!("atom id `{field}`: ids are whole numbers from 1"),
        )),
    }
}

fn atom(fields: &[&str], place: &Place) -> Result<Row> {
    if !(fields.len() == 7 || fields.len() == 10) {
        return Err(at(
            place,
            format!(
                "{} fields: an Atoms row of atom_style sphere is id type diameter density x y z (and image flags ix iy iz)",
                fields.len()
            ),
        ));
    }
    let num = |k: usize| number(fields[k], place);
    Ok(Row {
        id: data_id(fields[0], place)?,
        d: num(2)?,
        density: Some(num(3)?),
        x: [num(4)?, num(5)?, num(6)?],
        v: [0.0; 3],
        w: [0.0; 3],
    })
}

fn velocity(fields: &[&str], place: &Place) -> Result<Item> {
    if fields.len() != 7 {
        return Err(at(
            place,
            format!(
                "{} fields: a Velocities row of atom_style sphere is id vx vy vz wx wy wz",
                fields.len()
            ),
        ));
    }
    let mut v = [0.0; 6];
    for k in 0..6 {
        v[k] = number(fields[k + 1], place)?;
        if !v[k].is_finite() {
            return Err(at(place, format!("{} is not a finite number", v[k])));
        }
    }
    Ok(Item::Velocity {
        id: data_id(fields[0], place)?,
        v: [v[0], v[1], v[2]],
        w: [v[3], v[4], v[5]],
    })
}
