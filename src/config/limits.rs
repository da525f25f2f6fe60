//! Bounds on what a scene may ask for: derived sizes that would exhaust memory or never
//! finish (grids, histograms, size classes, redraws), lengths that make the analysis
//! meaningless, and run settings that have no meaning. Checked at the end of
//! [`Scene::new`], so `check`, `run` and `restart` refuse them with one line before
//! anything is allocated, and no run does all its work to fail in the analysis.

use super::Scene;
use crate::error::{Error, Result};

/// Cells of one largest diameter the box may hold: the placement grid (64 bytes per cell,
/// taken from the system as they are written) and the neighbor grid scale with it. A dense bed needs about 1.5 per particle; more
/// than this many per particle (with a floor for small scenes) is an almost empty box.
pub const GRID_CELLS_PER_PARTICLE: f64 = 8.0;
pub const MIN_GRID_CELL_LIMIT: f64 = (1u64 << 25) as f64;
/// Bins of a histogram (force distributions, RDF).
pub const MAX_BINS: f64 = 1e6;
/// Size classes of the uniform distribution.
pub const MAX_SIZE_CLASSES: f64 = 1e6;
/// Below this truncation nearly every Gaussian draw would be redrawn (at 0.1 σ, one in
/// twelve is kept).
pub const MIN_TRUNCATION_SIGMAS: f64 = 0.1;
/// Neighbor reach (vdW cutoff + skin) in largest diameters: the neighbor and ghost lists
/// grow with its cube.
pub const MAX_REACH_DIAMETERS: f64 = 2.0;
/// Contact criterion of the analysis: a centre distance below factor·(d1+d2)/2; beyond 2
/// it counts neighbours, not contacts, and its pair lists grow with the cube.
pub const MAX_CONTACT_FACTOR: f64 = 2.0;
/// Longest checkpoint timeout (s): a year; beyond, the timer cannot be set.
pub const MAX_CHECKPOINT_TIMEOUT: f64 = 3.2e7;
/// The length unit L must lie within this factor of the mean diameter: the RDF is
/// binned and forces are scaled in it.
pub const UNIT_LENGTH_FACTOR: f64 = 1e3;

fn bad(s: &Scene, key: &str, what: impl std::fmt::Display) -> Error {
    Error::input(format!("{}: {key}: {what}", s.source))
}

fn finite_non_negative(s: &Scene, key: &str, v: f64, meaning: &str) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(
            s,
            key,
            format!("must be a number >= 0 ({meaning}), got {v}"),
        ))
    }
}

/// The uniform distribution's classes mean-k·step ... mean+k·step must be countable
/// (checked as soon as they are known: the mean volume sums over them).
pub fn size_classes(source: &str, half: f64, step: f64) -> Result<()> {
    let classes = 2.0 * (half / step).floor() + 1.0;
    if classes <= MAX_SIZE_CLASSES {
        return Ok(());
    }
    Err(Error::input(format!(
        "{source}: particles.diameter_step: {step:e} m gives {classes:.2e} size classes over spread {half:e} m, at most {MAX_SIZE_CLASSES:e} are allowed"
    )))
}

/// Every bound above, and the run settings' allowed values.
pub fn check(s: &Scene) -> Result<()> {
    let cells: f64 = (0..3)
        .map(|k| (s.box_size[k] / s.max_diameter).floor().max(1.0))
        .product();
    let limit = MIN_GRID_CELL_LIMIT.max(GRID_CELLS_PER_PARTICLE * s.count as f64);
    if cells > limit {
        return Err(bad(
            s,
            "box.size",
            format!(
                "the box ({:.3e} × {:.3e} × {:.3e} m) holds {cells:.2e} cells of the largest diameter, more than {limit:.2e} ({GRID_CELLS_PER_PARTICLE} per particle, at least 2^25): its grids would not fit in memory; use a smaller box.size or more particles",
                s.box_size.x, s.box_size.y, s.box_size.z
            ),
        ));
    }
    let reach = s.gap_cutoff() + s.skin;
    if reach > MAX_REACH_DIAMETERS * s.max_diameter {
        return Err(bad(
            s,
            "neighbor.skin",
            format!(
                "skin {:e} m + vdW cutoff {:e} m reach {reach:.3e} m, more than {MAX_REACH_DIAMETERS} largest diameters ({:.3e} m): the neighbor lists would grow with its cube",
                s.skin,
                s.gap_cutoff(),
                MAX_REACH_DIAMETERS * s.max_diameter
            ),
        ));
    }
    let p = &s.config.particles;
    if p.distribution == "gaussian" && p.truncation_sigmas < MIN_TRUNCATION_SIGMAS {
        return Err(bad(
            s,
            "particles.truncation_sigmas",
            format!(
                "{:e} is below {MIN_TRUNCATION_SIGMAS}: almost every draw would fall outside mean ± truncation and be redrawn",
                p.truncation_sigmas
            ),
        ));
    }
    let a = &s.config.analysis;
    if a.force_bins as f64 > MAX_BINS {
        return Err(bad(
            s,
            "analysis.force_bins",
            format!("{} bins, at most {MAX_BINS:e} are allowed", a.force_bins),
        ));
    }
    let rdf_bins = (a.rdf_max / a.rdf_bin).round();
    if rdf_bins > MAX_BINS {
        return Err(bad(
            s,
            "analysis.rdf_bin",
            format!("rdf_max / rdf_bin = {rdf_bins:.2e} bins, at most {MAX_BINS:e} are allowed"),
        ));
    }
    let (lo, hi) = (
        s.mean_diameter / UNIT_LENGTH_FACTOR,
        s.mean_diameter * UNIT_LENGTH_FACTOR,
    );
    if !(a.unit_length >= lo && a.unit_length <= hi) {
        return Err(bad(
            s,
            "analysis.unit_length",
            format!(
                "{:e} m is not within a factor {UNIT_LENGTH_FACTOR:e} of the mean diameter {:.3e} m (allowed {lo:.3e} to {hi:.3e} m): the RDF is binned and the forces are scaled in this unit",
                a.unit_length, s.mean_diameter
            ),
        ));
    }
    let unit_force = a.unit_energy / a.unit_length;
    if !(unit_force.is_finite() && unit_force > 0.0) {
        return Err(bad(
            s,
            "analysis.unit_energy",
            format!("the force unit E/L = {unit_force:e} N is not a positive finite number"),
        ));
    }
    if a.contact_factor > MAX_CONTACT_FACTOR {
        return Err(bad(
            s,
            "analysis.contact_factor",
            format!(
                "{} is above {MAX_CONTACT_FACTOR}: a contact is a centre distance below factor·(d1+d2)/2",
                a.contact_factor
            ),
        ));
    }
    let r = &s.config.run;
    finite_non_negative(
        s,
        "equilibrium.min_time",
        s.config.equilibrium.min_time,
        "s; 0: the free-fall time from the box top",
    )?;
    finite_non_negative(
        s,
        "run.checkpoint_interval",
        r.checkpoint_interval,
        "s of wall time; 0: off",
    )?;
    finite_non_negative(
        s,
        "run.checkpoint_timeout",
        r.checkpoint_timeout,
        "s; 0: no limit",
    )?;
    if r.checkpoint_timeout > MAX_CHECKPOINT_TIMEOUT {
        return Err(bad(
            s,
            "run.checkpoint_timeout",
            format!(
                "{:e} s is more than {MAX_CHECKPOINT_TIMEOUT:e} s (a year); 0 means no limit",
                r.checkpoint_timeout
            ),
        ));
    }
    if let Some(id) = s.trace_ids.iter().find(|&&id| id >= s.count as u64) {
        return Err(bad(
            s,
            "run.trace_ids",
            format!(
                "no particle has id {id}: ids run from 0 to {} (particles.count - 1)",
                s.count - 1
            ),
        ));
    }
    Ok(())
}
