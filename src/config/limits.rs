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
/// The force unit E/L must lie within this factor of the weight of a mean particle under
/// standard gravity: forces are divided by it, and 1e30 leaves SI units (1 N) open to
/// spheres down to 10 nm while every force of a bed stays finite in it.
pub const UNIT_FORCE_FACTOR: f64 = 1e30;
/// Largest overlap, as a fraction of the mean radius, that the contact loads a scene can
/// know before it starts may press a contact to. Hertz and the linear law hold for
/// overlaps small against the radius (`check` shows the estimate); at half a radius the
/// contact law describes nothing real, and a little beyond the spheres pass through each
/// other and the walls (a run then fails as "unstable" with a time step that is not the
/// cause).
pub const MAX_OVERLAP_FRACTION: f64 = 0.5;
/// Shortest checkpoint timeout: a second, and the time to write a checkpoint of the scene
/// at this rate (a slow network file system), so that the first checkpoint cannot be
/// certain to time out after all the steps before it.
pub const MIN_CHECKPOINT_TIMEOUT_S: f64 = 1.0;
pub const SLOW_WRITE_BYTES_PER_S: f64 = 20e6;
/// Standard gravity (m/s²), the force scale of [`UNIT_FORCE_FACTOR`].
const STANDARD_GRAVITY: f64 = 9.80665;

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
            format!(
                "must be a number >= 0 ({meaning}), got {}",
                crate::error::num(v)
            ),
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
    grids_and_draws(s)?;
    histograms_and_length_unit(s)?;
    // Before the force unit: a load beyond the material names the cause that check would
    // report otherwise (a density of 1e308 also makes the force unit look small).
    contact_loads(s)?;
    force_unit_and_contacts(s)?;
    run_settings(s)
}

/// The grids, the neighbor reach and the Gaussian redraws the sizes and the box give.
fn grids_and_draws(s: &Scene) -> Result<()> {
    let cells: f64 = (0..3)
        .map(|k| (s.box_size[k] / s.particles.max_diameter).floor().max(1.0))
        .product();
    let limit = MIN_GRID_CELL_LIMIT.max(GRID_CELLS_PER_PARTICLE * s.particles.count as f64);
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
    let reach = s.gap_cutoff() + s.neighbor.skin;
    if reach > MAX_REACH_DIAMETERS * s.particles.max_diameter {
        return Err(bad(
            s,
            "neighbor.skin",
            format!(
                "skin {:e} m + vdW cutoff {:e} m reach {reach:.3e} m, more than {MAX_REACH_DIAMETERS} largest diameters ({:.3e} m): the neighbor lists would grow with its cube",
                s.neighbor.skin,
                s.gap_cutoff(),
                MAX_REACH_DIAMETERS * s.particles.max_diameter
            ),
        ));
    }
    let p = &s.config.particles;
    if (p.distribution == "gaussian" || p.distribution == "lognormal")
        && p.truncation_sigmas < MIN_TRUNCATION_SIGMAS
    {
        return Err(bad(
            s,
            "particles.truncation_sigmas",
            format!(
                "{:e} is below {MIN_TRUNCATION_SIGMAS}: almost every draw would fall outside mean ± truncation and be redrawn",
                p.truncation_sigmas
            ),
        ));
    }
    Ok(())
}

/// The histograms of the analysis and the length unit they are binned in.
fn histograms_and_length_unit(s: &Scene) -> Result<()> {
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
        s.particles.mean_diameter / UNIT_LENGTH_FACTOR,
        s.particles.mean_diameter * UNIT_LENGTH_FACTOR,
    );
    if !(a.unit_length >= lo && a.unit_length <= hi) {
        return Err(bad(
            s,
            "analysis.unit_length",
            format!(
                "{:e} m is not within a factor {UNIT_LENGTH_FACTOR:e} of the mean diameter {:.3e} m (allowed {lo:.3e} to {hi:.3e} m): the RDF is binned and the forces are scaled in this unit",
                a.unit_length, s.particles.mean_diameter
            ),
        ));
    }
    Ok(())
}

/// The force unit the forces are divided by, and the contact criterion of the analysis.
fn force_unit_and_contacts(s: &Scene) -> Result<()> {
    let a = &s.config.analysis;
    let unit_force = a.unit_energy / a.unit_length;
    let weight = s.material().mass(s.particles.mean_diameter / 2.0) * STANDARD_GRAVITY;
    let (lo, hi) = (weight / UNIT_FORCE_FACTOR, weight * UNIT_FORCE_FACTOR);
    if !(unit_force >= lo && unit_force <= hi) {
        return Err(bad(
            s,
            "analysis.unit_energy",
            format!(
                "the force unit E/L = {unit_force:e} N is not within a factor {UNIT_FORCE_FACTOR:e} of a mean particle's weight {weight:.3e} N (allowed {lo:.3e} to {hi:.3e} N): every force of the bed is divided by it"
            ),
        ));
    }
    if a.contact_factor > MAX_CONTACT_FACTOR {
        return Err(bad(
            s,
            "analysis.contact_factor",
            format!(
                "{} is above {MAX_CONTACT_FACTOR}: a contact is a centre distance below factor·(d1+d2)/2",
                crate::error::num(a.contact_factor)
            ),
        ));
    }
    Ok(())
}

/// The run settings that have no meaning outside their ranges.
fn run_settings(s: &Scene) -> Result<()> {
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
    let floor = min_checkpoint_timeout(s);
    if r.checkpoint_timeout > 0.0 && r.checkpoint_timeout < floor {
        return Err(bad(
            s,
            "run.checkpoint_timeout",
            format!(
                "{} s is less than a checkpoint of this scene (about {}) can be trusted to take: the first checkpoint would time out after every step before it (allowed: 0 for no limit, or at least {floor:.3} s)",
                crate::error::num(r.checkpoint_timeout),
                crate::files::space::human(checkpoint_bytes(s))
            ),
        ));
    }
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
    if let Some(id) = s
        .run
        .trace_ids
        .iter()
        .find(|&&id| id >= s.particles.count as u64)
    {
        return Err(bad(
            s,
            "run.trace_ids",
            format!(
                "no particle has id {id}: ids run from 0 to {} (particles.count - 1)",
                s.particles.count - 1
            ),
        ));
    }
    Ok(())
}

/// Size of a checkpoint of the scene with about three pair histories per particle (a
/// settled bed's contacts).
pub fn checkpoint_bytes(s: &Scene) -> u64 {
    let n = s.particles.count as u64;
    crate::state::snapshot::checkpoint_file_bytes(n, 3 * n, s.history_width(), s.config_text.len())
}

/// The shortest `run.checkpoint_timeout` the scene allows (0, no limit, aside).
pub fn min_checkpoint_timeout(s: &Scene) -> f64 {
    MIN_CHECKPOINT_TIMEOUT_S.max(checkpoint_bytes(s) as f64 / SLOW_WRITE_BYTES_PER_S)
}

/// The largest contact overlap a scene can know before it starts, and its cause: the
/// weight of the settled bed and the vdW pull at contact (the load of a bottom contact),
/// or the impact of a sphere falling from the top of the box at the speed of the fastest
/// explicit row, on the floor (walls on) or on another sphere. Returns (overlap, mean
/// radius, what presses the contact: "an impact at ... presses a mean sphere into the
/// floor").
pub fn largest_overlap(s: &Scene) -> (f64, f64, String) {
    let r = s.particles.mean_diameter / 2.0;
    let m = s.material().mass(r);
    let normal = s.law.normal_info();
    let (weight, vdw) = s.bottom_bed_load(s.expected_bed_height());
    let row_speed = s.particles.fastest_listed();
    let g = s.gravity_magnitude();
    let fall = 2.0 * (g * s.box_size.z);
    let speed = row_speed.hypot(fall.sqrt());
    // The floor (a wall of the same material: R* = R, m* = m) takes a harder impact than
    // another sphere (R/2, m/2).
    let (m_eff, r_eff, target) = if s.law.walls {
        (m, r, "into the floor")
    } else {
        (0.5 * m, 0.5 * r, "into another sphere")
    };
    let impact = normal.impact_overlap(m_eff, speed, r_eff);
    let resting = normal.overlap_under(weight + vdw, 0.5 * r);
    if impact >= resting {
        let source = match (row_speed > 0.0, fall > 0.0) {
            (true, true) => "the fastest listed sphere falling from the top of the box",
            (true, false) => "the fastest listed sphere",
            _ => "free fall from the top of the box",
        };
        let cause =
            format!("an impact at {speed:.3e} m/s ({source}) presses a mean sphere {target}");
        (impact, r, cause)
    } else {
        let what = if vdw > weight {
            s.law.cohesion_info().pull_cause(vdw)
        } else {
            format!("the weight of the settled bed ({weight:.3e} N on a bottom contact)")
        };
        (
            resting,
            r,
            format!("{what} presses two mean spheres together"),
        )
    }
}

/// An overlap as a share of the radius: "26% of its radius", "1.6e199 times its radius".
pub fn overlap_share(overlap: f64, r: f64) -> String {
    let ratio = overlap / r;
    if ratio < 10.0 {
        format!("{:.0}% of its radius", 100.0 * ratio)
    } else {
        format!("{ratio:.1e} times its radius")
    }
}

/// The contact loads a scene can know before it starts must leave a mean sphere's
/// overlaps below [`MAX_OVERLAP_FRACTION`] of its radius ([`largest_overlap`]). Too soft
/// a material, or too large a density, gravity or Hamaker constant, is named here
/// instead of failing later as an unstable run.
fn contact_loads(s: &Scene) -> Result<()> {
    let (overlap, r, cause) = largest_overlap(s);
    // An estimate that is not a number (from sizes that other checks refuse) says nothing.
    if overlap.is_nan() || overlap <= MAX_OVERLAP_FRACTION * r {
        return Ok(());
    }
    Err(bad(
        s,
        "material.youngs_modulus",
        format!(
            "{:e} Pa is too soft for this scene's contact loads: {cause} by {overlap:.3e} m, {} (at most {:.0}%: the contact law holds for overlaps small against the radius, and beyond half of it spheres pass through each other and the walls); use a stiffer material or smaller loads (particles.density, run.gravity, material.hamaker, particle speeds)",
            s.material().youngs,
            overlap_share(overlap, r),
            100.0 * MAX_OVERLAP_FRACTION
        ),
    ))
}
