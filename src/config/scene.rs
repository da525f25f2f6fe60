//! A validated scene: typed settings and the derived quantities computed once.
//!
//! [`Scene::new`] is the only way from a [`Config`] to something the engine runs, so
//! every check on user input lives here and produces one line naming the key.

use super::{Config, Loaded};
use crate::error::{Error, Result};
use crate::physics::material::Material;
use crate::physics::vdw;
use crate::physics::Vec3;
use std::f64::consts::PI;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// The paper's model: Hertz + viscoelastic damping, Mindlin–Deresiewicz, rolling, vdW.
    Present,
    /// LIGGGHTS' `gran model hertz tangential history`.
    HertzHistory,
}

impl Model {
    pub fn name(self) -> &'static str {
        match self {
            Model::Present => "present",
            Model::HertzHistory => "hertz_history",
        }
    }
}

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

/// Which force components a scene switches on. An off component is compiled out of the
/// force loop (see `engine::forces`), so it costs nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Components {
    pub normal_damping: bool,
    pub tangential: bool,
    pub rolling: bool,
    pub vdw: bool,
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
    pub model: Model,
    pub components: Components,
    pub damping: DampingIntegration,
    /// Lever arm of the contact point R_i - δ/2 (LIGGGHTS 3.8) instead of R_i.
    pub half_overlap_lever: bool,
    pub material: Material,
    pub vdw_h_min: f64,
    /// Surface-gap cutoff of vdW; 0 when vdW is off.
    pub vdw_cutoff: f64,
    pub skin: f64,
    pub eq_max_speed: f64,
    /// Particles allowed above eq_max_speed at equilibrium (floor of moving_fraction · count).
    pub eq_moving_allowed: u64,
    pub eq_hold_steps: u64,
    pub eq_min_time: f64,
    /// Rows of `particles.explicit` ([d, x, v, ω]).
    pub explicit: Vec<[f64; 10]>,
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
        Err(bad(source, key, format!("must be > 0, got {v}")))
    }
}

fn non_negative(source: &str, key: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(source, key, format!("must be >= 0, got {v}")))
    }
}

impl Scene {
    pub fn new(loaded: &Loaded) -> Result<Scene> {
        let c = &loaded.config;
        let s = loaded.source.as_str();
        let p = &c.particles;
        let m = &c.material;

        let count = p.count as usize;
        if count == 0 {
            return Err(bad(s, "particles.count", "must be >= 1, got 0"));
        }
        let mean_d = positive(s, "particles.mean_diameter", p.mean_diameter)?;
        let density = positive(s, "particles.density", p.density)?;
        let distribution = match p.distribution.as_str() {
            "monosized" => Distribution::Monosized,
            "uniform" => {
                let half = non_negative(s, "particles.spread", p.spread)?;
                let step = positive(s, "particles.diameter_step", p.diameter_step)?;
                if mean_d - half <= 0.0 {
                    return Err(bad(
                        s,
                        "particles.spread",
                        format!("uniform sizes need spread < mean_diameter ({half} >= {mean_d})"),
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
                            "mean - {trunc}·sigma = {:.3e} m must be > 0 (diameters must stay positive)",
                            mean_d - trunc * sigma
                        ),
                    ));
                }
                Distribution::Gaussian { sigma, trunc }
            }
            "explicit" => {
                if p.explicit.is_empty() {
                    return Err(bad(s, "particles.explicit", "distribution = \"explicit\" needs rows [d, x, y, z, vx, vy, vz, wx, wy, wz]"));
                }
                for (i, row) in p.explicit.iter().enumerate() {
                    if row.len() != 10 || row[0].is_nan() || row[0] <= 0.0 || !row.iter().all(|x| x.is_finite()) {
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
        };
        let explicit: Vec<[f64; 10]> = if distribution == Distribution::Explicit {
            p.explicit
                .iter()
                .map(|r| std::array::from_fn(|k| r[k]))
                .collect()
        } else {
            Vec::new()
        };
        let count = if explicit.is_empty() {
            count
        } else {
            explicit.len()
        };
        let mean_d = if explicit.is_empty() {
            mean_d
        } else {
            explicit.iter().map(|r| r[0]).sum::<f64>() / count as f64
        };
        let (min_d, max_d) = match distribution {
            Distribution::Monosized => (mean_d, mean_d),
            Distribution::Uniform { half, step } => {
                let k = (half / step + 1e-9).floor();
                (mean_d - k * step, mean_d + k * step)
            }
            Distribution::Gaussian { sigma, trunc } => {
                (mean_d - trunc * sigma, mean_d + trunc * sigma)
            }
            Distribution::Explicit => explicit
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
                    (lo.min(r[0]), hi.max(r[0]))
                }),
        };

        let y = positive(s, "material.youngs_modulus", m.youngs_modulus)?;
        let nu = m.poisson_ratio;
        if !(0.0..0.5).contains(&nu) {
            return Err(bad(
                s,
                "material.poisson_ratio",
                format!("must be in [0, 0.5), got {nu}"),
            ));
        }
        let e = m.restitution;
        if !(e > 0.0 && e <= 1.0) {
            return Err(bad(
                s,
                "material.restitution",
                format!("must be in (0, 1], got {e}"),
            ));
        }
        let material = Material::new(
            density,
            y,
            nu,
            e,
            non_negative(s, "material.sliding_friction", m.sliding_friction)?,
            non_negative(s, "material.rolling_friction", m.rolling_friction)?,
            non_negative(s, "material.damping_time", m.damping_time)?,
            non_negative(s, "material.hamaker", m.hamaker)?,
        );

        let model = match c.contact.model.as_str() {
            "present" => Model::Present,
            "hertz_history" => Model::HertzHistory,
            other => {
                return Err(bad(
                    s,
                    "contact.model",
                    format!("unknown model `{other}` (allowed: present, hertz_history)"),
                ))
            }
        };
        let damping = match c.contact.damping_integration.as_str() {
            "stabilised" => DampingIntegration::Stabilised,
            "explicit" => DampingIntegration::Explicit,
            other => {
                return Err(bad(
                    s,
                    "contact.damping_integration",
                    format!("unknown value `{other}` (allowed: stabilised, explicit)"),
                ))
            }
        };
        let gravity = Vec3::from(c.run.gravity);
        if !gravity.iter().all(|g| g.is_finite()) {
            return Err(bad(s, "run.gravity", "must be finite"));
        }
        let present = model == Model::Present;
        let components = Components {
            normal_damping: c.contact.normal_damping,
            tangential: c.contact.tangential,
            rolling: present && c.contact.rolling_friction && material.mu_r > 0.0,
            vdw: present && c.contact.van_der_waals && material.hamaker > 0.0,
            walls: c.contact.walls,
            gravity: gravity.norm() > 0.0,
            clip_normal: c.contact.clip_normal_force,
        };
        let half_overlap_lever = match c.contact.lever_arm.as_str() {
            "radius" => false,
            "r_minus_half_overlap" => true,
            other => {
                return Err(bad(
                    s,
                    "contact.lever_arm",
                    format!("unknown value `{other}` (allowed: radius, r_minus_half_overlap)"),
                ))
            }
        };
        let vdw_h_min = positive(s, "contact.vdw_h_min", c.contact.vdw_h_min)?;
        let vdw_cutoff = positive(s, "contact.vdw_cutoff", c.contact.vdw_cutoff)?;
        if vdw_cutoff <= vdw_h_min {
            return Err(bad(
                s,
                "contact.vdw_cutoff",
                format!("must exceed contact.vdw_h_min ({vdw_cutoff} <= {vdw_h_min})"),
            ));
        }

        let dt = positive(s, "run.dt", c.run.dt)?;
        let t_r = material.rayleigh_time(min_d / 2.0);
        if dt > t_r {
            return Err(bad(
                s,
                "run.dt",
                format!(
                    "{dt:e} s is above the Rayleigh limit {t_r:.3e} s of the smallest particle (d = {min_d:.3e} m); use dt <= {:.2e} s (0.2 T_R)",
                    0.2 * t_r
                ),
            ));
        }

        let ref_d = positive(s, "box.reference_diameter", c.domain.reference_diameter)?;
        let mut box_size = Vec3::zeros();
        for k in 0..3 {
            let scale = if explicit.is_empty() {
                mean_d / ref_d
            } else {
                1.0
            };
            box_size[k] = positive(s, "box.size", c.domain.size[k])? * scale;
        }
        if max_d >= box_size.min() {
            return Err(bad(
                s,
                "box.size",
                format!(
                    "the box ({:.3e} m) is narrower than the largest particle ({max_d:.3e} m)",
                    box_size.min()
                ),
            ));
        }
        for (i, r) in explicit.iter().enumerate() {
            if !(0..3).all(|k| r[1 + k] > 0.0 && r[1 + k] < box_size[k]) {
                return Err(bad(
                    s,
                    "particles.explicit",
                    format!("row {i}: centre outside the box"),
                ));
            }
        }
        let solid = if explicit.is_empty() {
            count as f64 * mean_particle_volume(distribution, mean_d)
        } else {
            explicit.iter().map(|r| PI / 6.0 * r[0].powi(3)).sum()
        };
        let fraction = solid / (box_size.x * box_size.y * box_size.z);
        if fraction > MAX_PLACEMENT_FRACTION {
            return Err(bad(
                s,
                "particles.count",
                format!(
                    "{count} particles do not fit the box: volume fraction {fraction:.3} exceeds the random-placement limit {MAX_PLACEMENT_FRACTION} (fewer particles or a larger box.size)"
                ),
            ));
        }
        let skin = positive(s, "neighbor.skin", c.neighbor.skin)?;
        let eq = &c.equilibrium;
        let eq_min_time = if eq.min_time > 0.0 {
            eq.min_time
        } else if gravity.norm() > 0.0 {
            (2.0 * box_size.z / gravity.norm()).sqrt()
        } else {
            0.0
        };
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

        let slab_axis = match c.parallel.slab_axis.as_str() {
            "auto" => {
                if box_size.y > box_size.x {
                    1
                } else {
                    0
                }
            }
            "x" => 0,
            "y" => 1,
            "z" => 2,
            other => {
                return Err(bad(
                    s,
                    "parallel.slab_axis",
                    format!("unknown axis `{other}` (allowed: auto, x, y, z)"),
                ))
            }
        };
        let rebalance_tolerance = positive(
            s,
            "parallel.rebalance_tolerance",
            c.parallel.rebalance_tolerance,
        )?;

        let scene = Scene {
            explicit,
            trace_ids: c.run.trace_ids.clone(),
            slab_axis,
            rebalance_tolerance,
            config: c.clone(),
            config_text: loaded.text.clone(),
            source: loaded.source.clone(),
            dt,
            max_steps: c.run.max_steps,
            seed: c.run.seed,
            log_every: c.run.log_every,
            stop_at_equilibrium: c.run.stop_at_equilibrium,
            gravity,
            count,
            distribution,
            mean_diameter: mean_d,
            min_diameter: min_d,
            max_diameter: max_d,
            density,
            box_size,
            model,
            components,
            damping,
            half_overlap_lever,
            material,
            vdw_h_min,
            vdw_cutoff: if components.vdw { vdw_cutoff } else { 0.0 },
            skin,
            eq_max_speed: positive(s, "equilibrium.max_speed", eq.max_speed)?,
            eq_moving_allowed: {
                let f = eq.moving_fraction;
                if !(0.0..1.0).contains(&f) {
                    return Err(bad(
                        s,
                        "equilibrium.moving_fraction",
                        format!("must be in [0, 1), got {f}"),
                    ));
                }
                (f * count as f64).floor() as u64
            },
            eq_hold_steps: eq.hold_steps,
            eq_min_time,
        };
        super::limits::check(&scene)?;
        Ok(scene)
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
        self.max_diameter + self.vdw_cutoff
    }

    /// Derived quantities a user wants to see before a long run, as (label, value) lines.
    pub fn derived_report(&self) -> Vec<(String, String)> {
        let mat = &self.material;
        let r_mean = self.mean_diameter / 2.0;
        let m_mean = mat.mass(r_mean);
        let m_min = mat.mass(self.min_diameter / 2.0);
        let m_max = mat.mass(self.max_diameter / 2.0);
        let t_r = mat.rayleigh_time(self.min_diameter / 2.0);
        let g = self.gravity.norm();
        let weight = m_mean * g;
        let bed_area = self.box_size.x * self.box_size.y;
        let solid = self.count as f64 * mean_particle_volume(self.distribution, self.mean_diameter);
        let bed_height = solid / (bed_area * (1.0 - 0.4));
        let mut out = vec![
            ("model".into(), self.model.name().into()),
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
            (
                "Rayleigh time (smallest particle)".into(),
                format!("{t_r:.4e} s"),
            ),
            ("dt / T_R".into(), format!("{:.4}", self.dt / t_r)),
        ];
        if self.components.vdw && weight > 0.0 {
            let f = vdw::sphere_sphere(self.vdw_h_min, r_mean, r_mean, mat.hamaker);
            out.push((
                "vdW Bond number (contact vdW / weight)".into(),
                format!("{:.3} ({f:.3e} N at h_min)", f / weight),
            ));
            let f_cut = vdw::sphere_sphere(self.vdw_cutoff, r_mean, r_mean, mat.hamaker);
            out.push((
                "vdW at the outer cutoff".into(),
                format!(
                    "{f_cut:.3e} N = {:.2e} of contact vdW, {:.2e} of weight",
                    f_cut / f,
                    f_cut / weight
                ),
            ));
        }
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
        out.push((
            "force components".into(),
            format!(
                "normal on, damping {}, tangential {}, rolling {}, vdW {}, walls {}, gravity {}",
                on(c.normal_damping),
                on(c.tangential),
                if self.model == Model::Present {
                    on(c.rolling)
                } else {
                    "n/a"
                },
                if self.model == Model::Present {
                    on(c.vdw)
                } else {
                    "n/a"
                },
                on(c.walls),
                on(c.gravity)
            ),
        ));
        out.extend(self.component_report(bed_height));
        out
    }

    /// Estimate of the explicit damping stability number `dt Σ c_k / m` for a particle at the
    /// bottom of the settled bed with 6 contacts, each loaded by the vdW pull at h_min plus
    /// the weight of the column above it shared over 3 lower contacts. Returns (number, overlap).
    pub fn dense_bed_stability_number(&self, bed_height: f64) -> (f64, f64) {
        let mat = &self.material;
        let r = self.mean_diameter / 2.0;
        let m = mat.mass(r);
        let layers = (bed_height / self.mean_diameter).max(1.0);
        let mut load = m * self.gravity.norm() * layers / 3.0;
        if self.components.vdw {
            load += vdw::sphere_sphere(self.vdw_h_min, r, r, mat.hamaker);
        }
        let r_eff = r / 2.0;
        // Hertz: load = 4/3 Y* sqrt(R*) δ^{3/2}
        let overlap = (load / (4.0 / 3.0 * mat.y_eff * r_eff.sqrt())).powf(2.0 / 3.0);
        let c = match self.model {
            Model::Present => mat.present_damping(r_eff, overlap),
            Model::HertzHistory => mat.hertz_history_damping(r_eff, m / 2.0, overlap),
        };
        let c = if self.components.normal_damping {
            c
        } else {
            0.0
        };
        (self.dt * 6.0 * c / m, overlap)
    }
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
