//! Reading a bed back for `granpack analyse`: granpack's own HDF5 files (final.h5, a
//! checkpoint) or a text dump of another code (LIGGGHTS/LAMMPS `dump custom` or
//! `write_dump` with columns `id radius x y z`, or bare rows of those five numbers).

use crate::error::{Error, Result};
use crate::physics::Vec3;
use std::path::Path;

/// A bed as read. Forces are present only in final.h5.
#[derive(Debug, Clone, Default)]
pub struct ReadBed {
    pub id: Vec<u64>,
    pub radius: Vec<f64>,
    pub x: Vec<Vec3>,
    pub vdw: Option<Vec<Vec3>>,
    pub contact: Option<Vec<Vec3>>,
    /// Normal contact force of every touching pair (N).
    pub normal_force: Option<Vec<f64>>,
}

fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::input(format!("{}: {what}", path.display()))
}

fn vec3s(flat: &[f64]) -> Vec<Vec3> {
    flat.chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect()
}

/// Read `path`: HDF5 by its signature, text otherwise. Particles come out in id order.
pub fn read(path: &Path) -> Result<ReadBed> {
    use super::input;
    input::regular_file(path, "particle file", None)?;
    let mut signature = [0u8; 8];
    let is_hdf5 = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut signature))
        .is_ok()
        && &signature == b"\x89HDF\r\n\x1a\n";
    let mut bed = if is_hdf5 {
        read_hdf5(path)?
    } else {
        let text = input::read_bytes(path, "particle file", input::MAX_DUMP_BYTES)?;
        read_text(path, &String::from_utf8_lossy(&text))?
    };
    if bed.id.is_empty() {
        return Err(bad(path, "no particles in the file"));
    }
    sort_by_id(&mut bed);
    Ok(bed)
}

fn sort_by_id(b: &mut ReadBed) {
    let mut order: Vec<usize> = (0..b.id.len()).collect();
    order.sort_by_key(|&k| b.id[k]);
    fn pick(order: &[usize], v: &[Vec3]) -> Vec<Vec3> {
        order.iter().map(|&k| v[k]).collect()
    }
    b.x = pick(&order, &b.x);
    b.vdw = b.vdw.as_deref().map(|v| pick(&order, v));
    b.contact = b.contact.as_deref().map(|v| pick(&order, v));
    b.radius = order.iter().map(|&k| b.radius[k]).collect();
    b.id = order.iter().map(|&k| b.id[k]).collect();
}

fn read_hdf5(path: &Path) -> Result<ReadBed> {
    let file = hdf5::File::open(path).map_err(|e| bad(path, format!("HDF5: {e}")))?;
    let f64s = |name: &str| -> Result<Vec<f64>> {
        file.dataset(name)
            .and_then(|d| d.read_raw::<f64>())
            .map_err(|_| bad(path, format!("no readable dataset `{name}`")))
    };
    let optional = |name: &str| file.dataset(name).and_then(|d| d.read_raw::<f64>()).ok();
    let id = file
        .dataset("particles/id")
        .and_then(|d| d.read_raw::<u64>())
        .map_err(|_| bad(path, "no readable dataset `particles/id`"))?;
    let radius = f64s("particles/radius")?;
    let x = vec3s(&f64s("particles/position")?);
    if radius.len() != id.len() || x.len() != id.len() {
        return Err(bad(path, "particle datasets of different lengths"));
    }
    let same_len = |v: Vec<Vec3>| (v.len() == id.len()).then_some(v);
    Ok(ReadBed {
        vdw: optional("particles/vdw_force")
            .map(|v| vec3s(&v))
            .and_then(same_len),
        contact: optional("particles/contact_force")
            .map(|v| vec3s(&v))
            .and_then(same_len),
        normal_force: optional("contacts/normal_force"),
        id,
        radius,
        x,
    })
}

/// Text: an `ITEM: ATOMS ...` header names the columns (id, radius, x, y, z are needed;
/// the last snapshot of a multi-snapshot dump is used); without one, every line of
/// exactly five numbers is a row `id radius x y z`.
fn read_text(path: &Path, text: &str) -> Result<ReadBed> {
    let mut cols: Option<[usize; 5]> = None;
    let mut bed = ReadBed::default();
    let mut in_atoms = false;
    for (no, line) in text.lines().enumerate() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix("ITEM:") {
            let rest = rest.trim();
            in_atoms = false;
            if let Some(names) = rest.strip_prefix("ATOMS") {
                let names: Vec<&str> = names.split_whitespace().collect();
                let find = |n: &str| names.iter().position(|&c| c == n);
                let want = ["id", "radius", "x", "y", "z"];
                let mut c = [0usize; 5];
                for (k, w) in want.iter().enumerate() {
                    c[k] = find(w).ok_or_else(|| {
                        bad(
                            path,
                            format!(
                                "line {}: dump has no `{w}` column (needed: id radius x y z)",
                                no + 1
                            ),
                        )
                    })?;
                }
                cols = Some(c);
                bed = ReadBed::default(); // a later snapshot replaces an earlier one
                in_atoms = true;
            }
            continue;
        }
        let nums: Vec<&str> = line.split_whitespace().collect();
        let c = match cols {
            Some(c) if in_atoms => c,
            Some(_) => continue,
            None if nums.len() == 5 && nums.iter().all(|s| s.parse::<f64>().is_ok()) => {
                [0, 1, 2, 3, 4]
            }
            None => continue,
        };
        let get = |k: usize| -> Result<f64> {
            nums.get(c[k])
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(path, format!("line {}: not a particle row", no + 1)))
        };
        let id = get(0)?;
        let r = get(1)?;
        if id < 0.0 || id.fract() != 0.0 || r <= 0.0 {
            return Err(bad(
                path,
                format!("line {}: id must be a whole number and radius > 0", no + 1),
            ));
        }
        bed.id.push(id as u64);
        bed.radius.push(r);
        bed.x.push(Vec3::new(get(2)?, get(3)?, get(4)?));
    }
    Ok(bed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dump_with_header_uses_its_columns_and_last_snapshot() {
        let text = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: ATOMS id x y z radius\n\
                    9 1 1 1 0.5\nITEM: TIMESTEP\n10\nITEM: ATOMS id x y z radius\n\
                    2 0.1 0.2 0.3 0.05\n1 0.4 0.5 0.6 0.06\n";
        let mut b = read_text(Path::new("d"), text).unwrap();
        sort_by_id(&mut b);
        assert_eq!(b.id, vec![1, 2]);
        assert_eq!(b.radius, vec![0.06, 0.05]);
        assert_eq!(b.x[1], Vec3::new(0.1, 0.2, 0.3));
    }

    #[test]
    fn bare_rows_and_bad_rows() {
        let b = read_text(Path::new("d"), "# id r x y z\n1 0.5 1 2 3\n").unwrap();
        assert_eq!(b.id, vec![1]);
        let e = read_text(Path::new("d"), "ITEM: ATOMS id radius x y\n").unwrap_err();
        assert!(e.to_string().contains("no `z` column"), "{e}");
        let e = read_text(Path::new("d"), "1 -0.5 1 2 3\n").unwrap_err();
        assert!(e.to_string().contains("radius > 0"), "{e}");
    }
}
