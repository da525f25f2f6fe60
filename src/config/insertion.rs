//! `[insertion]`: pouring (`mode = "rate"`), particles inserted over time into a box-shaped
//! region of the box at an initial velocity, at a rate in particles or kilograms per
//! second, every `every` steps, until `particles.count` are in (as LIGGGHTS'
//! `insert/rate/region`). `mode = "none"` is the paper's random fill of the whole box at
//! the start.

use super::scene::{bad, non_negative, positive};
use crate::error::{num, Result};
use crate::physics::Vec3;

/// A pouring scene's insertion.
#[derive(Debug, Clone, PartialEq)]
pub struct Insertion {
    /// The region's corners (m): centres are drawn in [lo + r, hi - r].
    pub lo: Vec3,
    pub hi: Vec3,
    pub velocity: Vec3,
    /// Steps between insertions (the first at step 0).
    pub every: u64,
    /// What is inserted per second: particles, or kilograms.
    pub rate: Rate,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rate {
    Particles(f64),
    Mass(f64),
}

impl Insertion {
    /// `[insertion]` of a scene in `box_size` whose largest sphere is `d_max` across and
    /// weighs `m_max`, at time step `dt`.
    pub(super) fn new(
        s: &str,
        c: &super::InsertionCfg,
        box_size: Vec3,
        (d_max, m_max): (f64, f64),
        dt: f64,
    ) -> Result<Option<Insertion>> {
        match c.mode.as_str() {
            "none" => return Ok(None),
            "rate" => {}
            other => {
                return Err(bad(
                    s,
                    "insertion.mode",
                    format!("unknown `{other}` (allowed: none, rate)"),
                ))
            }
        }
        let (lo, hi) = region(s, c.region, box_size, d_max)?;
        let v = c.velocity;
        if !v.iter().all(|x| x.is_finite()) {
            return Err(bad(s, "insertion.velocity", "must be finite (m/s)"));
        }
        if c.every == 0 {
            return Err(bad(s, "insertion.every", "must be >= 1 step"));
        }
        let rate = match (c.rate != 0.0, c.mass_rate != 0.0) {
            (true, false) => Rate::Particles(positive(s, "insertion.rate", c.rate)?),
            (false, true) => Rate::Mass(positive(s, "insertion.mass_rate", c.mass_rate)?),
            _ => {
                return Err(bad(
                    s,
                    "insertion.rate",
                    "give the rate of insertion.mode = \"rate\" in particles per second (insertion.rate) or kilograms per second (insertion.mass_rate), one of the two",
                ))
            }
        };
        non_negative(s, "insertion.rate", c.rate)?;
        // Each insertion brings at least one sphere: the run never starts empty.
        let per_insertion = c.every as f64 * dt;
        let (key, brings, unit) = match rate {
            Rate::Particles(r) => ("insertion.rate", r * per_insertion, "spheres"),
            Rate::Mass(m) => (
                "insertion.mass_rate",
                m * per_insertion / m_max,
                "largest spheres' masses",
            ),
        };
        if brings < 1.0 {
            return Err(bad(
                s,
                key,
                format!(
                    "brings {brings:.3} {unit} per insertion (every {} steps of {dt:e} s): at least one is needed; raise the rate or insertion.every",
                    c.every
                ),
            ));
        }
        Ok(Some(Insertion {
            lo,
            hi,
            velocity: Vec3::new(v[0], v[1], v[2]),
            every: c.every,
            rate,
        }))
    }
}

/// `insertion.region` as its corners: inside the box, wider than the largest sphere.
fn region(s: &str, r: [f64; 6], box_size: Vec3, d_max: f64) -> Result<(Vec3, Vec3)> {
    let (lo, hi) = (Vec3::new(r[0], r[2], r[4]), Vec3::new(r[1], r[3], r[5]));
    for k in 0..3 {
        let axis = ["x", "y", "z"][k];
        if !(lo[k].is_finite() && hi[k].is_finite() && lo[k] >= 0.0 && hi[k] <= box_size[k]) {
            return Err(bad(
                s,
                "insertion.region",
                format!(
                    "[xlo, xhi, ylo, yhi, zlo, zhi] must lie in the box (0 .. {:e}, 0 .. {:e}, 0 .. {:e}) m; {axis}: {} .. {}",
                    box_size.x, box_size.y, box_size.z, num(lo[k]), num(hi[k])
                ),
            ));
        }
        // With a margin: a centre is drawn in [lo + r, hi - r], each end rounded.
        if hi[k] - lo[k] <= d_max * (1.0 + 1e-9) {
            return Err(bad(
                s,
                "insertion.region",
                format!(
                    "{axis}: {} .. {} m is not wider than the largest sphere ({d_max:e} m)",
                    num(lo[k]),
                    num(hi[k])
                ),
            ));
        }
    }
    Ok((lo, hi))
}

/// A scene's pouring: `[insertion]` for its particles (the largest of which, or with
/// species the heaviest sphere, weighs `heaviest`), refused with listed spheres (placed
/// already) and with spatial numbering (poured spheres are numbered as they come).
pub(super) fn of_scene(
    s: &str,
    c: &super::Config,
    particles: &super::sizes::Particles,
    heaviest: f64,
    (box_size, dt): (Vec3, f64),
) -> Result<Option<Insertion>> {
    let largest = (particles.max_diameter, heaviest);
    let insertion = Insertion::new(s, &c.insertion, box_size, largest, dt)?;
    if insertion.is_none() {
        return Ok(None);
    }
    if particles.spatial_ids {
        return Err(bad(
            s,
            "particles.numbering",
            "`spatial` renumbers spheres placed at the start; poured spheres are numbered as they come in (use placement)",
        ));
    }
    use super::scene::Distribution;
    if matches!(
        particles.distribution,
        Distribution::Explicit | Distribution::File(_)
    ) {
        return Err(bad(
            s,
            "insertion.mode",
            "pours spheres drawn from a size distribution; listed spheres (explicit, file) are placed already",
        ));
    }
    Ok(insertion)
}

impl super::Scene {
    /// `granpack check`'s row of a pouring scene.
    pub fn insertion_rows(&self) -> Vec<(String, String)> {
        let Some(ins) = &self.insertion else {
            return Vec::new();
        };
        let per = ins.every as f64 * self.dt();
        let what = match ins.rate {
            Rate::Particles(r) => {
                let insertions = (self.particles.count as f64 / (r * per) - 1e-9).ceil();
                format!(
                    "{:.1} spheres every {} steps ({r:e} per second): all {} in after {insertions} insertions, t = {:.4e} s",
                    r * per,
                    ins.every,
                    self.particles.count,
                    (insertions - 1.0) * per
                )
            }
            Rate::Mass(m) => format!(
                "{:.3e} kg every {} steps ({m:e} kg per second), up to {} spheres",
                m * per,
                ins.every,
                self.particles.count
            ),
        };
        vec![(
            "poured".into(),
            format!(
                "{what}; region {:.3e} .. {:.3e}, {:.3e} .. {:.3e}, {:.3e} .. {:.3e} m at ({:e}, {:e}, {:e}) m/s",
                ins.lo.x, ins.hi.x, ins.lo.y, ins.hi.y, ins.lo.z, ins.hi.z,
                ins.velocity.x, ins.velocity.y, ins.velocity.z
            ),
        )]
    }
}
