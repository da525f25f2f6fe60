//! A validated scene: typed settings and the derived quantities computed once.
//!
//! [`Scene::new`] is the only way from a [`Config`] to something the engine runs, so
//! every check on user input lives here and produces one line naming the key.

use super::{Config, Loaded};
use crate::error::{num, Error, Result};
use crate::physics::material::{Constants, Material};
use crate::physics::part::BedFigures;
use crate::physics::registry::{Cohesion, LawSpec};
use crate::physics::{PartContext, Vec3};
use std::f64::consts::PI;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    Monosized,
    /// Diameters mean-half ... mean+half in steps of `step`, equal counts.
    Uniform {
        half: f64,
        step: f64,
    },
    /// Normal with σ, redrawn outside mean ± trunc·σ.
    Gaussian {
        sigma: f64,
        trunc: f64,
    },
    /// Sizes, positions and velocities listed in `particles.explicit`.
    Explicit,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DampingIntegration {
    /// Dashpot scaled so that the explicit update cannot overshoot (docs/model.md).
    Stabilised,
    /// The dashpot as printed, explicit; the run stops if its stability number exceeds 2.
    Explicit,
}

/// Which force components outside the contact law a scene switches on. An off
/// component is compiled out or skipped, so it costs nothing; the contact law's own
/// parts are in [`Scene::law`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Components {
    pub normal_damping: bool,
    pub walls: bool,
    pub gravity: bool,
    /// The normal contact force is clipped at zero (no tensile dashpot).
    pub clip_normal: bool,
}

#[derive(Debug, Clone)]
pub struct Scene {
    pub config: Config,
    pub config_text: String,
    pub source: String,
    pub dt: f64,
    pub max_steps: u64,
    pub seed: u64,
    pub log_every: u64,
    pub stop_at_equilibrium: bool,
    pub gravity: Vec3,
    pub count: usize,
    pub distribution: Distribution,
    pub mean_diameter: f64,
    pub min_diameter: f64,
    pub max_diameter: f64,
    pub density: f64,
    pub box_size: Vec3,
    /// The parts of the contact law.
    pub law: LawSpec,
    /// What the parts are built from (material, dt, the contact settings).
    pub parts: PartContext,
    /// The law's name in outputs: the preset, or the four part names.
    pub model_name: String,
    pub components: Components,
    pub damping: DampingIntegration,
    /// Lever arm of the contact point R_i - δ/2 (LIGGGHTS 3.8) instead of R_i.
    pub half_overlap_lever: bool,
    pub material: Material,
    pub skin: f64,
    pub eq_max_speed: f64,
    /// Particles allowed above eq_max_speed at equilibrium (floor of moving_fraction · count).
    pub eq_moving_allowed: u64,
    pub eq_hold_steps: u64,
    pub eq_min_time: f64,
    /// Rows of `particles.explicit` ([d, x, v, ω]).
    pub explicit: Vec<[f64; 10]>,
    /// `particles.numbering = "spatial"`: placed spheres are numbered along a Z-order
    /// curve through the box (see `engine::init::number_spatially`).
    pub spatial_ids: bool,
    pub trace_ids: Vec<u64>,
    /// Slab axis (0, 1, 2).
    pub slab_axis: usize,
    pub rebalance_tolerance: f64,
}

/// Largest volume fraction random sequential placement is asked to reach.
pub const MAX_PLACEMENT_FRACTION: f64 = 0.35;

fn bad(source: &str, key: &str, what: impl std::fmt::Display) -> Error {
    Error::input(format!("{source}: {key}: {what}"))
}

fn positive(source: &str, key: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(bad(source, key, format!("must be > 0, got {}", num(v))))
    }
}

fn non_negative(source: &str, key: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(source, key, format!("must be >= 0, got {}", num(v))))
    }
}

/// Sizes of a scene's particles as its config describes them.
struct Sizes {
    count: usize,
    distribution: Distribution,
    explicit: Vec<[f64; 10]>,
    mean_d: f64,
    min_d: f64,
    max_d: f64,
    density: f64,
}

impl Scene {
    /// Validate a config into a scene, step by step; every error names its key.
    pub fn new(loaded: &Loaded) -> Result<Scene> {
        let c = &loaded.config;
        let s = loaded.source.as_str();
        let sizes = particle_sizes(s, &c.particles)?;
        let material = material(s, &c.material, sizes.density)?;
        explicit_energies(s, &sizes.explicit, &material)?;
        let dt = positive(s, "run.dt", c.run.dt)?;
        let parts = PartContext {
            material,
            dt,
            damping: c.contact.normal_damping,
            clip: c.contact.clip_normal_force,
            settings: super::contact::settings(&c.contact),
        };
        let (law, model_name) = super::contact::law(s, &c.contact, &parts)?;
        let damping = damping_integration(s, &c.contact.damping_integration)?;
        let gravity = Vec3::from(c.run.gravity);
        if !gravity.iter().all(|g| g.is_finite()) {
            return Err(bad(s, "run.gravity", "must be finite"));
        }
        let components = Components {
            normal_damping: c.contact.normal_damping,
            walls: c.contact.walls,
            gravity: gravity.norm() > 0.0,
            clip_normal: c.contact.clip_normal_force,
        };
        let half_overlap_lever = lever_arm(s, &c.contact.lever_arm)?;
        let r_min = sizes.min_d / 2.0;
        if let Some(why) = law
            .normal_info(&parts)
            .time_step_error(dt, r_min, material.mass(r_min))
        {
            return Err(bad(s, "run.dt", why));
        }
        let box_size = box_size(s, c, &sizes)?;
        let skin = positive(s, "neighbor.skin", c.neighbor.skin)?;
        force_loop_blocks(s, &c.neighbor)?;
        analysis_and_output_checks(s, c)?;
        let eq = &c.equilibrium;
        let eq_min_time = if eq.min_time > 0.0 {
            eq.min_time
        } else if gravity.norm() > 0.0 {
            (2.0 * box_size.z / gravity.norm()).sqrt()
        } else {
            0.0
        };
        let f = eq.moving_fraction;
        if !(0.0..1.0).contains(&f) {
            return Err(bad(
                s,
                "equilibrium.moving_fraction",
                format!("must be in [0, 1), got {}", num(f)),
            ));
        }
        let spatial_ids = match c.particles.numbering.as_str() {
            "placement" => false,
            "spatial" if !sizes.explicit.is_empty() => {
                return Err(bad(
                    s,
                    "particles.numbering",
                    "`spatial` renumbers placed spheres; explicit rows keep their order as ids (use placement)",
                ))
            }
            "spatial" => true,
            other => {
                return Err(bad(
                    s,
                    "particles.numbering",
                    format!("unknown numbering `{other}` (allowed: placement, spatial)"),
                ))
            }
        };
        let scene = Scene {
            trace_ids: c.run.trace_ids.clone(),
            slab_axis: slab_axis(s, &c.parallel.slab_axis, box_size)?,
            rebalance_tolerance: positive(
                s,
                "parallel.rebalance_tolerance",
                c.parallel.rebalance_tolerance,
            )?,
            config: c.clone(),
            config_text: loaded.text.clone(),
            source: loaded.source.clone(),
            dt,
            max_steps: c.run.max_steps,
            seed: c.run.seed,
            log_every: c.run.log_every,
            stop_at_equilibrium: c.run.stop_at_equilibrium,
            gravity,
            count: sizes.count,
            distribution: sizes.distribution,
            mean_diameter: sizes.mean_d,
            min_diameter: sizes.min_d,
            max_diameter: sizes.max_d,
            density: sizes.density,
            explicit: sizes.explicit,
            spatial_ids,
            box_size,
            law,
            parts,
            model_name,
            components,
            damping,
            half_overlap_lever,
            material,
            skin,
            eq_max_speed: positive(s, "equilibrium.max_speed", eq.max_speed)?,
            eq_moving_allowed: (f * sizes.count as f64).floor() as u64,
            eq_hold_steps: eq.hold_steps,
            eq_min_time,
        };
        super::limits::check(&scene)?;
        Ok(scene)
    }

    /// History values per contact of the scene's law.
    pub fn history_width(&self) -> usize {
        self.law.history_width()
    }

    /// Surface gap beyond which the contact law gives no force (its cohesion range).
    pub fn gap_cutoff(&self) -> f64 {
        self.law.gap_cutoff(&self.parts)
    }

    /// Most ranks the box can be cut into along the slab axis: one mean diameter of slab
    /// per rank on average.
    pub fn max_ranks(&self) -> usize {
        ((self.box_size[self.slab_axis] / self.mean_diameter).floor() as usize).max(1)
    }

    /// Width of the ghost layer: largest interaction range plus the skin.
    pub fn ghost_width(&self) -> f64 {
        self.interaction_range() + self.skin
    }

    /// Largest centre distance at which two particles interact (without skin).
    pub fn interaction_range(&self) -> f64 {
        self.max_diameter + self.gap_cutoff()
    }

    /// Whether the law has a cohesion part.
    pub fn has_cohesion(&self) -> bool {
        self.law.cohesion != Cohesion::None
    }

    /// A mean particle at the bottom of the bed of height `bed_height`: what the parts'
    /// `granpack check` rows are computed from.
    pub fn bed_figures(&self, bed_height: f64) -> BedFigures {
        let r = 0.5 * self.mean_diameter;
        let m = self.material.mass(r);
        let g = self.gravity.norm();
        let weight = m * g;
        let layers = (bed_height / self.mean_diameter).max(1.0);
        BedFigures {
            r,
            m,
            g,
            weight,
            // The column's weight over 3 supports.
            load: weight * layers / 3.0,
            overlap: self.dense_bed_stability_number(bed_height).1,
            settle_speed: self.eq_max_speed,
        }
    }

    /// The physics of the scene as `name = value` lines (numbers exact, shortest
    /// round-trip): material, derived moduli, the contact law's parts and settings,
    /// gravity, box, time step. A checkpoint keeps them, so that a restart can tell that
    /// its stored config still gives the run it continues.
    pub fn physics_figures(&self) -> String {
        let m = &self.material;
        let c = &self.parts;
        let number = |name: &str, v: f64| format!("{name} = {v:e}\n");
        let mut out = String::new();
        for (name, v) in [
            ("density", m.density),
            ("youngs_modulus", m.youngs),
            ("poisson_ratio", m.poisson),
            ("restitution", m.restitution),
            ("sliding_friction", m.mu_s),
            ("rolling_friction", m.mu_r),
            ("damping_time", m.gamma),
            ("hamaker", m.hamaker),
            ("effective_youngs_modulus", m.y_eff),
            ("effective_shear_modulus", m.g_eff),
            ("restitution_beta", m.beta),
            ("xi_max_per_overlap", m.xi_max_per_overlap),
            ("shear_modulus", m.shear),
            ("dt", c.dt),
        ] {
            out += &number(name, v);
        }
        // The coefficients of the law's parts, as each part lists them.
        for key in self.law.coefficients() {
            out += &number(key, c.settings.number(key));
        }
        for (name, v) in [
            ("gravity_x", self.gravity.x),
            ("gravity_y", self.gravity.y),
            ("gravity_z", self.gravity.z),
            ("box_x", self.box_size.x),
            ("box_y", self.box_size.y),
            ("box_z", self.box_size.z),
        ] {
            out += &number(name, v);
        }
        for (name, v) in [
            ("normal_part", self.law.normal.name()),
            ("tangential_part", self.law.tangential.name()),
            ("cohesion_part", self.law.cohesion.name()),
            ("rolling_part", self.law.rolling.name()),
        ] {
            out += &format!("{name} = {v}\n");
        }
        for (name, v) in [
            ("normal_damping", c.damping),
            ("clip_normal_force", c.clip),
            ("walls", self.components.walls),
            ("gravity_on", self.components.gravity),
            (
                "stabilised_dashpot",
                self.damping == DampingIntegration::Stabilised,
            ),
            ("half_overlap_lever", self.half_overlap_lever),
        ] {
            out += &format!("{name} = {v}\n");
        }
        out
    }

    /// Derived quantities a user wants to see before a long run, as (label, value) lines.
    pub fn derived_report(&self) -> Vec<(String, String)> {
        let mat = &self.material;
        let r_mean = self.mean_diameter / 2.0;
        let m_mean = mat.mass(r_mean);
        let m_min = mat.mass(self.min_diameter / 2.0);
        let m_max = mat.mass(self.max_diameter / 2.0);
        let g = self.gravity.norm();
        let weight = m_mean * g;
        let bed_area = self.box_size.x * self.box_size.y;
        let solid = self.count as f64 * mean_particle_volume(self.distribution, self.mean_diameter);
        let bed_height = self.expected_bed_height();
        let mut out = vec![
            ("model".into(), self.model_name.clone()),
            (
                "contact parts".into(),
                format!(
                    "normal {}, tangential {}, cohesion {}, rolling {}",
                    self.law.normal.name(),
                    self.law.tangential.name(),
                    self.law.cohesion.name(),
                    self.law.rolling.name()
                ),
            ),
            (
                "particles".into(),
                format!("{} ({:?})", self.count, self.distribution),
            ),
            (
                "diameter range".into(),
                format!(
                    "{:.3e} .. {:.3e} m (mean {:.3e} m)",
                    self.min_diameter, self.max_diameter, self.mean_diameter
                ),
            ),
            (
                "particle mass".into(),
                format!("mean {m_mean:.4e} kg (min {m_min:.4e}, max {m_max:.4e})"),
            ),
            (
                "weight of a mean particle".into(),
                format!("{weight:.4e} N"),
            ),
            (
                "box".into(),
                format!(
                    "{:.4e} x {:.4e} x {:.4e} m",
                    self.box_size.x, self.box_size.y, self.box_size.z
                ),
            ),
            (
                "initial volume fraction".into(),
                format!("{:.4}", solid / (bed_area * self.box_size.z)),
            ),
            (
                "expected bed height".into(),
                format!(
                    "{bed_height:.4e} m at porosity 0.4 ({:.1} mean diameters)",
                    bed_height / self.mean_diameter
                ),
            ),
        ];
        out.extend(self.law.normal_info(&self.parts).time_step_rows(
            self.dt,
            self.min_diameter / 2.0,
            m_min,
        ));
        let bed = self.bed_figures(bed_height);
        out.extend(self.law.rows(&self.parts, &bed));
        let (largest, r, cause) = super::limits::largest_overlap(self);
        out.push((
            "largest contact overlap (estimate)".into(),
            format!(
                "{largest:.3e} m, {} (refused above {:.0}%): {cause}",
                super::limits::overlap_share(largest, r),
                100.0 * super::limits::MAX_OVERLAP_FRACTION
            ),
        ));
        let (number, overlap) = self.dense_bed_stability_number(bed_height);
        out.push((
            "damping stability number dt·Σc/m (dense bed, 6 contacts)".into(),
            format!(
                "{number:.3} at overlap {overlap:.3e} m (explicit limit 2; integration: {:?})",
                self.damping
            ),
        ));
        let c = self.components;
        let on = |b: bool| if b { "on" } else { "off" };
        let part = |p: bool| if p { "on" } else { "off" };
        out.push((
            "force components".into(),
            format!(
                "normal on, damping {}, tangential {}, rolling {}, vdW {}, walls {}, gravity {}",
                on(c.normal_damping),
                part(self.law.tangential != crate::physics::registry::Tangential::None),
                part(self.law.rolling != crate::physics::registry::Rolling::None),
                part(self.has_cohesion()),
                on(c.walls),
                on(c.gravity)
            ),
        ));
        out.extend(self.law.matters(&self.parts, &bed));
        out
    }

    /// Height of the settled bed at porosity 0.4.
    pub fn expected_bed_height(&self) -> f64 {
        let solid = self.count as f64 * mean_particle_volume(self.distribution, self.mean_diameter);
        solid / (self.box_size.x * self.box_size.y * (1.0 - 0.4))
    }

    /// |g|, without overflow (a gravity of 1e308 gives a weight to name in a message).
    pub fn gravity_magnitude(&self) -> f64 {
        length(self.gravity.x, self.gravity.y, self.gravity.z)
    }

    /// The load on one contact of a mean particle at the bottom of the settled bed: the
    /// weight of the column above it shared over 3 lower contacts (`weight`), and the vdW
    /// pull at h_min (`vdw`, 0 without vdW).
    pub fn bottom_bed_load(&self, bed_height: f64) -> (f64, f64) {
        let mat = &self.material;
        let r = self.mean_diameter / 2.0;
        let layers = (bed_height / self.mean_diameter).max(1.0);
        let g = self.gravity_magnitude();
        let weight = mat.mass(r) * g * layers / 3.0;
        let vdw = self.law.cohesion_info(&self.parts).contact_pull(r, r);
        (weight, vdw)
    }

    /// Estimate of the explicit damping stability number `dt Σ c_k / m` for a particle at the
    /// bottom of the settled bed with 6 contacts, each loaded by [`Scene::bottom_bed_load`].
    /// Returns (number, overlap).
    pub fn dense_bed_stability_number(&self, bed_height: f64) -> (f64, f64) {
        let mat = &self.material;
        let r = self.mean_diameter / 2.0;
        let m = mat.mass(r);
        let (weight, vdw) = self.bottom_bed_load(bed_height);
        let load = weight + vdw;
        let r_eff = r / 2.0;
        let normal = self.law.normal_info(&self.parts);
        let overlap = normal.overlap_under(load, r_eff);
        let c = normal.damping_at(r_eff, m / 2.0, overlap);
        (self.dt * 6.0 * c / m, overlap)
    }
}

/// `[particles]`: count, distribution and the diameter range it gives.
fn particle_sizes(s: &str, p: &super::ParticlesCfg) -> Result<Sizes> {
    let count = p.count as usize;
    if count == 0 {
        return Err(bad(s, "particles.count", "must be >= 1, got 0"));
    }
    let mean_d = positive(s, "particles.mean_diameter", p.mean_diameter)?;
    let density = positive(s, "particles.density", p.density)?;
    let distribution = distribution(s, p, mean_d)?;
    if distribution != Distribution::Explicit && !p.explicit.is_empty() {
        return Err(bad(
            s,
            "particles.explicit",
            format!(
                "{} rows are given but particles.distribution = \"{}\" places its own spheres; set particles.distribution = \"explicit\" to use the rows, or remove them",
                p.explicit.len(),
                p.distribution
            ),
        ));
    }
    let explicit: Vec<[f64; 10]> = if distribution == Distribution::Explicit {
        p.explicit
            .iter()
            .map(|r| std::array::from_fn(|k| r[k]))
            .collect()
    } else {
        Vec::new()
    };
    let (count, mean_d) = if explicit.is_empty() {
        (count, mean_d)
    } else {
        let n = explicit.len();
        (n, explicit.iter().map(|r| r[0]).sum::<f64>() / n as f64)
    };
    let (min_d, max_d) = match distribution {
        Distribution::Monosized => (mean_d, mean_d),
        Distribution::Uniform { half, step } => {
            let k = (half / step + 1e-9).floor();
            (mean_d - k * step, mean_d + k * step)
        }
        Distribution::Gaussian { sigma, trunc } => (mean_d - trunc * sigma, mean_d + trunc * sigma),
        Distribution::Explicit => explicit
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
                (lo.min(r[0]), hi.max(r[0]))
            }),
    };
    Ok(Sizes {
        count,
        distribution,
        explicit,
        mean_d,
        min_d,
        max_d,
        density,
    })
}

/// Every explicit row's kinetic energy, and their sum, must be finite: a row spinning at
/// 1e300 rad/s would make the bed's kinetic energy infinite from the first step.
fn explicit_energies(s: &str, rows: &[[f64; 10]], material: &Material) -> Result<()> {
    let mut total = 0.0;
    for (i, r) in rows.iter().enumerate() {
        let radius = 0.5 * r[0];
        let m = material.mass(radius);
        let inertia = crate::physics::material::sphere_inertia(m, radius);
        let (v, w) = (length(r[4], r[5], r[6]), length(r[7], r[8], r[9]));
        let ke = 0.5 * m * v * v + 0.5 * inertia * w * w;
        total += ke;
        if !ke.is_finite() || !total.is_finite() {
            return Err(bad(
                s,
                "particles.explicit",
                format!(
                    "row {i}: a kinetic energy that is not a finite number (speed {} m/s, spin {} rad/s, mass {} kg){}",
                    num(v),
                    num(w),
                    num(m),
                    if ke.is_finite() { " summed with the rows before it" } else { "" }
                ),
            ));
        }
    }
    Ok(())
}

/// `particles.distribution` and the keys it uses.
fn distribution(s: &str, p: &super::ParticlesCfg, mean_d: f64) -> Result<Distribution> {
    Ok(match p.distribution.as_str() {
        "monosized" => Distribution::Monosized,
        "uniform" => {
            let half = non_negative(s, "particles.spread", p.spread)?;
            let step = positive(s, "particles.diameter_step", p.diameter_step)?;
            if mean_d - half <= 0.0 {
                return Err(bad(
                    s,
                    "particles.spread",
                    format!(
                        "uniform sizes need spread < mean_diameter ({} >= {})",
                        num(half),
                        num(mean_d)
                    ),
                ));
            }
            if half > 0.0 && step > half {
                return Err(bad(
                    s,
                    "particles.diameter_step",
                    format!(
                        "{} m is larger than particles.spread = {} m: the uniform sizes mean ± k·step would be the mean alone; use diameter_step <= spread (or spread = 0 for one size)",
                        num(step),
                        num(half)
                    ),
                ));
            }
            super::limits::size_classes(s, half, step)?;
            Distribution::Uniform { half, step }
        }
        "gaussian" => {
            let sigma = non_negative(s, "particles.spread", p.spread)?;
            let trunc = positive(s, "particles.truncation_sigmas", p.truncation_sigmas)?;
            if mean_d - trunc * sigma <= 0.0 {
                return Err(bad(
                    s,
                    "particles.truncation_sigmas",
                    format!(
                        "mean - {}·sigma = {:.3e} m must be > 0 (diameters must stay positive)",
                        num(trunc),
                        mean_d - trunc * sigma
                    ),
                ));
            }
            Distribution::Gaussian { sigma, trunc }
        }
        "explicit" => {
            if p.explicit.is_empty() {
                return Err(bad(
                    s,
                    "particles.explicit",
                    "distribution = \"explicit\" needs rows [d, x, y, z, vx, vy, vz, wx, wy, wz]",
                ));
            }
            for (i, row) in p.explicit.iter().enumerate() {
                if row.len() != 10
                    || row[0].is_nan()
                    || row[0] <= 0.0
                    || !row.iter().all(|x| x.is_finite())
                {
                    return Err(bad(
                        s,
                        "particles.explicit",
                        format!("row {i}: expected [d > 0, x, y, z, vx, vy, vz, wx, wy, wz], got {row:?}"),
                    ));
                }
            }
            Distribution::Explicit
        }
        other => {
            return Err(bad(
                s,
                "particles.distribution",
                format!(
                "unknown distribution `{other}` (allowed: monosized, uniform, gaussian, explicit)"
            ),
            ))
        }
    })
}

/// `[material]` and the quantities derived from it.
fn material(s: &str, m: &super::MaterialCfg, density: f64) -> Result<Material> {
    let y = positive(s, "material.youngs_modulus", m.youngs_modulus)?;
    let nu = m.poisson_ratio;
    if !(0.0..0.5).contains(&nu) {
        return Err(bad(
            s,
            "material.poisson_ratio",
            format!("must be in [0, 0.5), got {}", num(nu)),
        ));
    }
    let e = m.restitution;
    if !(e > 0.0 && e <= 1.0) {
        return Err(bad(
            s,
            "material.restitution",
            format!("must be in (0, 1], got {}", num(e)),
        ));
    }
    Ok(Material::new(Constants {
        density,
        youngs: y,
        poisson: nu,
        restitution: e,
        mu_s: non_negative(s, "material.sliding_friction", m.sliding_friction)?,
        mu_r: non_negative(s, "material.rolling_friction", m.rolling_friction)?,
        gamma: non_negative(s, "material.damping_time", m.damping_time)?,
        hamaker: non_negative(s, "material.hamaker", m.hamaker)?,
    }))
}

/// Largest sum window: 2^22 sums of 64 bytes (256 MB).
const MAX_SUM_WINDOW: u64 = 1 << 22;

/// `neighbor.block_size` and `neighbor.sum_window`: powers of two, the window at least a
/// block and at most [`MAX_SUM_WINDOW`].
fn force_loop_blocks(s: &str, n: &super::NeighborCfg) -> Result<()> {
    let (block, window) = (n.block_size, n.sum_window);
    if !block.is_power_of_two() || block > MAX_SUM_WINDOW {
        return Err(bad(
            s,
            "neighbor.block_size",
            format!("must be a power of two from 1 to {MAX_SUM_WINDOW}, got {block}"),
        ));
    }
    if !window.is_power_of_two() || window < block || window > MAX_SUM_WINDOW {
        return Err(bad(
            s,
            "neighbor.sum_window",
            format!(
                "must be a power of two from neighbor.block_size ({block}) to {MAX_SUM_WINDOW}, got {window}"
            ),
        ));
    }
    Ok(())
}

fn damping_integration(s: &str, v: &str) -> Result<DampingIntegration> {
    match v {
        "stabilised" => Ok(DampingIntegration::Stabilised),
        "explicit" => Ok(DampingIntegration::Explicit),
        other => Err(bad(
            s,
            "contact.damping_integration",
            format!("unknown value `{other}` (allowed: stabilised, explicit)"),
        )),
    }
}

/// `contact.lever_arm`: true for R - δ/2.
fn lever_arm(s: &str, v: &str) -> Result<bool> {
    match v {
        "radius" => Ok(false),
        "r_minus_half_overlap" => Ok(true),
        other => Err(bad(
            s,
            "contact.lever_arm",
            format!("unknown value `{other}` (allowed: radius, r_minus_half_overlap)"),
        )),
    }
}

/// The box (scaled with the mean diameter unless the particles are listed), wide enough
/// for the largest particle, holding every listed centre, and not filled beyond what
/// random placement reaches.
fn box_size(s: &str, c: &Config, z: &Sizes) -> Result<Vec3> {
    let ref_d = positive(s, "box.reference_diameter", c.domain.reference_diameter)?;
    let mut box_size = Vec3::zeros();
    let scale = if z.explicit.is_empty() {
        z.mean_d / ref_d
    } else {
        1.0
    };
    for k in 0..3 {
        box_size[k] = positive(s, "box.size", c.domain.size[k])? * scale;
    }
    if z.max_d >= box_size.min() {
        return Err(bad(
            s,
            "box.size",
            format!(
                "the box ({:.3e} m) is narrower than the largest particle ({:.3e} m)",
                box_size.min(),
                z.max_d
            ),
        ));
    }
    for (i, r) in z.explicit.iter().enumerate() {
        if !(0..3).all(|k| r[1 + k] > 0.0 && r[1 + k] < box_size[k]) {
            return Err(bad(
                s,
                "particles.explicit",
                format!("row {i}: centre outside the box"),
            ));
        }
    }
    let solid = if z.explicit.is_empty() {
        z.count as f64 * mean_particle_volume(z.distribution, z.mean_d)
    } else {
        z.explicit.iter().map(|r| PI / 6.0 * r[0].powi(3)).sum()
    };
    let fraction = solid / (box_size.x * box_size.y * box_size.z);
    if fraction > MAX_PLACEMENT_FRACTION {
        return Err(bad(
            s,
            "particles.count",
            format!(
                "{} particles do not fit the box: volume fraction {fraction:.3} exceeds the random-placement limit {MAX_PLACEMENT_FRACTION} (fewer particles or a larger box.size)",
                z.count
            ),
        ));
    }
    Ok(box_size)
}

/// `[analysis]` and `run.checkpoint_keep`.
fn analysis_and_output_checks(s: &str, c: &Config) -> Result<()> {
    let a = &c.analysis;
    positive(s, "analysis.contact_factor", a.contact_factor)?;
    non_negative(s, "analysis.core_margin", a.core_margin)?;
    positive(s, "analysis.rdf_bin", a.rdf_bin)?;
    positive(s, "analysis.rdf_max", a.rdf_max)?;
    positive(s, "analysis.unit_length", a.unit_length)?;
    positive(s, "analysis.unit_mass", a.unit_mass)?;
    positive(s, "analysis.unit_energy", a.unit_energy)?;
    if a.force_bins == 0 {
        return Err(bad(s, "analysis.force_bins", "must be >= 1, got 0"));
    }
    if c.run.checkpoint_keep == 0 {
        return Err(bad(
            s,
            "run.checkpoint_keep",
            "must be >= 1, got 0 (the newest checkpoint is always kept)",
        ));
    }
    Ok(())
}

/// `parallel.slab_axis` (auto: the longer horizontal axis).
fn slab_axis(s: &str, v: &str, box_size: Vec3) -> Result<usize> {
    match v {
        "auto" => Ok(if box_size.y > box_size.x { 1 } else { 0 }),
        "x" => Ok(0),
        "y" => Ok(1),
        "z" => Ok(2),
        other => Err(bad(
            s,
            "parallel.slab_axis",
            format!("unknown axis `{other}` (allowed: auto, x, y, z)"),
        )),
    }
}

/// The length of (x, y, z) by `hypot`, which does not overflow where the squares would:
/// values of 1e300 in a config still give a finite number to name in a message.
pub fn length(x: f64, y: f64, z: f64) -> f64 {
    x.hypot(y).hypot(z)
}

/// Whether a sphere of radius `r` centred at `x` is still in the box: the engine's
/// lost-particle test, which a checkpoint's and an analysed bed's particles meet too. A
/// centre may lie up to a radius beyond a wall (the sphere overlapping it).
pub fn in_box(x: Vec3, r: f64, box_size: Vec3) -> bool {
    (0..3).all(|k| x[k].is_finite() && x[k] > -r && x[k] < box_size[k] + r)
}

/// Expected volume of one particle of the distribution (exact for monosized and uniform,
/// untruncated for Gaussian: used only for fill checks and estimates).
pub fn mean_particle_volume(d: Distribution, mean_d: f64) -> f64 {
    let v = |dd: f64| PI / 6.0 * dd * dd * dd;
    match d {
        Distribution::Monosized => v(mean_d),
        Distribution::Uniform { half, step } => {
            let k = (half / step + 1e-9).floor() as i64;
            let n = (2 * k + 1) as f64;
            (-k..=k).map(|i| v(mean_d + i as f64 * step)).sum::<f64>() / n
        }
        // E[d^3] = μ^3 + 3 μ σ^2 for a normal distribution.
        Distribution::Gaussian { sigma, .. } => {
            PI / 6.0 * (mean_d.powi(3) + 3.0 * mean_d * sigma * sigma)
        }
        Distribution::Explicit => v(mean_d),
    }
}
