//! `particles.distribution = "file"`: the scene starts from the spheres of a file
//! (`files::bed`: granpack's final.h5 or a checkpoint, a CSV, a LAMMPS/LIGGGHTS data
//! file), in the box of `box.size` unscaled, at the file's sizes, positions and velocities.
//!
//! The scene needs what the bed implies before any rank holds its share of it (the count,
//! the diameter range the ghosts and cells are sized by, the mean diameter the analysis
//! uses): [`Summary`], from one pass over the file that keeps nothing else. Its sums do not
//! depend on the order of the rows (each term is rounded on its own to a fixed point, then
//! added exactly), so a restart, which takes the summary from its checkpoint and needs no
//! file, has the scene of the run it continues, bit for bit.

use super::scene::{bad, positive};
use crate::error::Result;
use crate::files::bed::{self, Format, Item};
use std::path::PathBuf;

/// What a bed implies for its scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub count: u64,
    pub min_d: f64,
    pub max_d: f64,
    /// Σd and Σd³ in units of 2⁻⁹⁰ m (m³), each term truncated there on its own.
    sum_d: i128,
    sum_d3: i128,
    /// The fastest sphere's speed (m/s), for the impact estimate.
    pub fastest: f64,
    /// Σ d³|v|² and Σ d⁵|ω|²: the kinetic energy over the density, up to constants.
    pub motion: [f64; 2],
    /// The sums left their range (spheres far beyond any powder).
    pub overflowed: bool,
}

/// The fixed point of the sums: 2⁹⁰. An i128 holds Σd³ up to about 1.4e11 m³ (beyond,
/// the summary is flagged); terms below 2⁻⁹⁰ m (m³) are lost, far below any sphere.
const FIXED: f64 = 1.2379400392853803e27;

impl Default for Summary {
    fn default() -> Self {
        Summary {
            count: 0,
            min_d: f64::INFINITY,
            max_d: 0.0,
            sum_d: 0,
            sum_d3: 0,
            fastest: 0.0,
            motion: [0.0; 2],
            overflowed: false,
        }
    }
}

impl Summary {
    /// One sphere of diameter `d`, velocity `v` and angular velocity `w`.
    pub fn add(&mut self, d: f64, v: [f64; 3], w: [f64; 3]) {
        self.count += 1;
        self.min_d = self.min_d.min(d);
        self.max_d = self.max_d.max(d);
        // Beyond 2^127 (a solid volume of ~1e11 m³): flagged, and the scene refuses it.
        let add = |sum: i128, x: f64| sum.checked_add((x * FIXED) as i128);
        match (add(self.sum_d, d), add(self.sum_d3, d * d * d)) {
            (Some(a), Some(b)) => (self.sum_d, self.sum_d3) = (a, b),
            _ => self.overflowed = true,
        }
        self.add_motion_at(d, v, w);
    }

    fn add_motion_at(&mut self, d: f64, v: [f64; 3], w: [f64; 3]) {
        let sq = |a: [f64; 3]| a.iter().map(|x| x * x).sum::<f64>();
        self.fastest = self.fastest.max(sq(v).sqrt());
        self.motion[0] += d * d * d * sq(v);
        self.motion[1] += d.powi(5) * sq(w);
    }

    /// A data file's velocities, which come after every sphere: the motion terms at the
    /// largest diameter, an upper bound (they only tell whether the energy is finite).
    pub fn add_motion(&mut self, v: [f64; 3], w: [f64; 3]) {
        self.add_motion_at(self.max_d, v, w);
    }

    pub fn mean_d(&self) -> f64 {
        self.sum_d as f64 / FIXED / self.count as f64
    }

    /// The mean volume of a sphere (m³).
    pub fn mean_volume(&self) -> f64 {
        std::f64::consts::PI / 6.0 * (self.sum_d3 as f64 / FIXED) / self.count as f64
    }
}

/// The bed a scene starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct BedFile {
    pub path: PathBuf,
    pub format: Format,
    pub summary: Summary,
    /// What is done with a bed whose spheres (or a sphere and a wall) overlap by more
    /// than `max_overlap` of the smaller radius.
    pub overlaps: Overlapping,
    pub max_overlap: f64,
}

/// `particles.overlaps`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overlapping {
    /// Exit 2, naming the deepest.
    Refuse,
    /// Started as it is, with a warning.
    Allow,
    /// Pushed apart before the first step, the deeper overlaps back to half the limit.
    Relax,
}

/// `particles.file` and the keys it uses. `summary` is the bed's when it is known (a
/// restart's, from its checkpoint); otherwise the file is read once for it, every row
/// checked (inside `box_size`, at the scene's `density` when the file gives one).
pub(super) fn bed_file(
    s: &str,
    p: &super::ParticlesCfg,
    box_size: [f64; 3],
    summary: Option<Summary>,
) -> Result<BedFile> {
    if p.file.is_empty() {
        return Err(bad(
            s,
            "particles.file",
            "distribution = \"file\" needs a bed file: granpack's final.h5 or a checkpoint, a CSV (d,x,y,z[,vx,vy,vz[,wx,wy,wz]]) or a LAMMPS data file",
        ));
    }
    let path = PathBuf::from(&p.file);
    if summary.is_none() {
        crate::files::input::regular_file(&path, "bed file", None)?;
    }
    // A restart reads no file (it may be gone): the format is then only named.
    let format = match (Format::of(&path, &p.file_format), summary) {
        (Ok(f), _) => f,
        (Err(_), Some(_)) => Format::Granpack,
        (Err(m), None) => return Err(bad(s, "particles.file_format", m)),
    };
    let overlaps = match p.overlaps.as_str() {
        "refuse" => Overlapping::Refuse,
        "allow" => Overlapping::Allow,
        "relax" => Overlapping::Relax,
        other => {
            return Err(bad(
                s,
                "particles.overlaps",
                format!("unknown `{other}` (allowed: refuse, allow, relax)"),
            ))
        }
    };
    let max_overlap = positive(s, "particles.max_overlap", p.max_overlap)?;
    let summary = match summary {
        Some(known) => known,
        None => scan(&path, format, box_size, p.density)?,
    };
    if summary.overflowed {
        return Err(bad(
            s,
            "particles.file",
            format!(
                "{}: spheres of {:e} m and a solid volume beyond what the scene can sum (1e11 m³)",
                path.display(),
                summary.max_d
            ),
        ));
    }
    Ok(BedFile {
        path,
        format,
        summary,
        overlaps,
        max_overlap,
    })
}

/// Relative difference allowed between a data file's density and the scene's.
const DENSITY_RTOL: f64 = 1e-9;

/// One pass over the file: every row checked, the summary kept.
fn scan(
    path: &std::path::Path,
    format: Format,
    box_size: [f64; 3],
    density: f64,
) -> Result<Summary> {
    let mut summary = Summary::default();
    bed::read(path, format, box_size, &mut |item, place| {
        if let Item::Sphere(r) = item {
            if let Some(rho) = r.density {
                if (rho - density).abs() > DENSITY_RTOL * density {
                    return Err(crate::error::Error::input(format!(
                        "{place}: density {rho:e} kg/m^3, the scene's particles.density is {density:e} (one material per scene)"
                    )));
                }
            }
            summary.add(r.d, r.v, r.w);
        }
        if let Item::Velocity { v, w, .. } = item {
            summary.add_motion(*v, *w);
        }
        Ok(())
    })?;
    Ok(summary)
}
