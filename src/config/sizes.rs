//! `[particles]` validated: how many spheres, their size distribution and the diameter
//! range it gives, listed rows, and how the placed spheres are numbered.

use super::bed_file::{BedFile, Summary};
use super::lognormal::Lognormal;
use super::scene::{bad, length, non_negative, positive};
use super::size_law::SizeLaw;
use super::size_table::{check_rows, SizeTable};
use crate::error::{num, Result};
use crate::physics::material::Material;
use std::f64::consts::PI;

#[derive(Debug, Clone, PartialEq)]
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
    /// ln d normal by number, truncated (see [`super::lognormal`]).
    Lognormal(Lognormal),
    /// Classes of a table, by number (see [`super::size_table`]).
    Table(std::sync::Arc<SizeTable>),
    /// Sizes, positions and velocities listed in `particles.explicit`.
    Explicit,
    /// Sizes, positions and velocities read from a file (see [`super::bed_file`]).
    File(std::sync::Arc<BedFile>),
}

/// The particles of a scene.
#[derive(Debug, Clone)]
pub struct Particles {
    pub count: usize,
    pub distribution: Distribution,
    pub mean_diameter: f64,
    pub min_diameter: f64,
    pub max_diameter: f64,
    /// Rows of `particles.explicit` ([d, x, v, ω]).
    pub explicit: Vec<[f64; 10]>,
    /// `particles.numbering = "spatial"`: placed spheres are numbered along a Z-order
    /// curve through the box (see `engine::init::number_spatially`).
    pub spatial_ids: bool,
    /// With species: their sizes together (the distribution above is [particles]',
    /// which the species inherit from).
    pub mixture: Option<Mixture>,
}

/// The sizes of several species together.
#[derive(Debug, Clone)]
pub struct Mixture {
    /// Expected volume of one particle, over the species by number.
    pub mean_volume: f64,
    /// "2 species: coarse 900 (Monosized), fine 3600 (Monosized)".
    pub describe: String,
}

impl Particles {
    /// `[particles]`: count, distribution, the diameter range it gives and the numbering;
    /// also the density, which the material takes. A bed from a file is read once here
    /// (in `box_size`, unscaled), unless its `bed` summary is known (a restart's).
    pub(super) fn new(
        s: &str,
        p: &super::ParticlesCfg,
        box_size: [f64; 3],
        bed: Option<Summary>,
    ) -> Result<(Particles, f64)> {
        let count = p.count as usize;
        if count == 0 {
            return Err(bad(s, "particles.count", "must be >= 1, got 0"));
        }
        let mean_d = positive(s, "particles.mean_diameter", p.mean_diameter)?;
        let density = positive(s, "particles.density", p.density)?;
        let distribution = distribution(s, p, mean_d, (box_size, bed))?;
        only_for_table(s, p, &distribution)?;
        only_for_file(s, p, &distribution)?;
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
        let (count, mean_d) = if let Some(law) = distribution.law() {
            (count, law.moment(1))
        } else if let Distribution::File(f) = &distribution {
            (f.summary.count as usize, f.summary.mean_d())
        } else if explicit.is_empty() {
            (count, mean_d)
        } else {
            let n = explicit.len();
            (n, explicit.iter().map(|r| r[0]).sum::<f64>() / n as f64)
        };
        let (min_d, max_d) = match &distribution {
            Distribution::Monosized => (mean_d, mean_d),
            &Distribution::Uniform { half, step } => {
                let k = (half / step + 1e-9).floor();
                (mean_d - k * step, mean_d + k * step)
            }
            &Distribution::Gaussian { sigma, trunc } => {
                (mean_d - trunc * sigma, mean_d + trunc * sigma)
            }
            Distribution::Lognormal(ln) => ln.bounds(),
            Distribution::Table(t) => t.bounds(),
            Distribution::File(f) => (f.summary.min_d, f.summary.max_d),
            Distribution::Explicit => explicit
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
                    (lo.min(r[0]), hi.max(r[0]))
                }),
        };
        let listed = !explicit.is_empty() || matches!(distribution, Distribution::File(_));
        let spatial_ids = numbering(s, &p.numbering, listed)?;
        let particles = Particles {
            count,
            distribution,
            mean_diameter: mean_d,
            min_diameter: min_d,
            max_diameter: max_d,
            explicit,
            spatial_ids,
            mixture: None,
        };
        Ok((particles, density))
    }

    /// The distribution as `granpack check` names it.
    pub fn describe(&self) -> String {
        if let Some(m) = &self.mixture {
            return m.describe.clone();
        }
        match &self.distribution {
            Distribution::Lognormal(ln) => format!(
                "lognormal: by number median {:.4e} m, by volume median {:.4e} m, σ_g {:.4}, truncated to {:.4e} .. {:.4e} m",
                ln.mu.exp(),
                (ln.mu + 3.0 * ln.sigma * ln.sigma).exp(),
                ln.sigma.exp(),
                ln.lo,
                ln.hi
            ),
            Distribution::File(f) => format!(
                "file: {} spheres of {:.4e} .. {:.4e} m from {} ({:?})",
                f.summary.count,
                f.summary.min_d,
                f.summary.max_d,
                f.path.display(),
                f.format
            ),
            Distribution::Table(t) => {
                let (lo, hi) = t.bounds();
                format!(
                    "table: {} classes, {lo:.4e} .. {hi:.4e} m, by number mean {:.4e} m",
                    t.classes(),
                    t.moment(1)
                )
            }
            d => format!("{d:?}"),
        }
    }

    /// The speed of the fastest sphere listed (explicit rows, a bed file), 0 for placed
    /// spheres, which start at rest.
    pub fn fastest_listed(&self) -> f64 {
        match &self.distribution {
            Distribution::File(f) => f.summary.fastest,
            _ => self
                .explicit
                .iter()
                .map(|row| length(row[4], row[5], row[6]))
                .fold(0.0, f64::max),
        }
    }

    /// Expected volume of one particle (see [`mean_particle_volume`]).
    pub fn mean_volume(&self) -> f64 {
        if let Some(m) = &self.mixture {
            return m.mean_volume;
        }
        mean_particle_volume(&self.distribution, self.mean_diameter)
    }
}

impl Distribution {
    /// The closed form of a distribution given by its law (lognormal, table).
    pub fn law(&self) -> Option<&dyn SizeLaw> {
        match self {
            Distribution::Lognormal(ln) => Some(ln),
            Distribution::Table(t) => Some(t.as_ref()),
            _ => None,
        }
    }
}

/// `particles.numbering`: whether placed spheres are numbered spatially.
fn numbering(s: &str, v: &str, explicit: bool) -> Result<bool> {
    match v {
        "placement" => Ok(false),
        "spatial" if explicit => Err(bad(
            s,
            "particles.numbering",
            "`spatial` renumbers placed spheres; explicit rows and a bed file keep their ids (use placement)",
        )),
        "spatial" => Ok(true),
        other => Err(bad(
            s,
            "particles.numbering",
            format!("unknown numbering `{other}` (allowed: placement, spatial)"),
        )),
    }
}

/// Every explicit row's kinetic energy, and their sum, must be finite: a row spinning at
/// 1e300 rad/s would make the bed's kinetic energy infinite from the first step.
pub(super) fn explicit_energies(s: &str, rows: &[[f64; 10]], material: &Material) -> Result<()> {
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

/// `particles.distribution` and the keys it uses; a bed file's box and, when a restart
/// knows it, its summary.
fn distribution(
    s: &str,
    p: &super::ParticlesCfg,
    mean_d: f64,
    bed: ([f64; 3], Option<Summary>),
) -> Result<Distribution> {
    Ok(match p.distribution.as_str() {
        "monosized" => Distribution::Monosized,
        "uniform" => uniform(s, p, mean_d)?,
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
        "lognormal" => Distribution::Lognormal(lognormal(s, p)?),
        "table" => Distribution::Table(std::sync::Arc::new(table(s, p)?)),
        "file" => Distribution::File(std::sync::Arc::new(super::bed_file::bed_file(
            s, p, bed.0, bed.1,
        )?)),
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
                "unknown distribution `{other}` (allowed: monosized, uniform, gaussian, lognormal, table, explicit, file)"
            ),
            ))
        }
    })
}

/// `particles.distribution = "uniform"`: the spread and the step of the sizes.
fn uniform(s: &str, p: &super::ParticlesCfg, mean_d: f64) -> Result<Distribution> {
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
    Ok(Distribution::Uniform { half, step })
}

/// Expected volume of one particle of the distribution (exact for monosized and uniform,
/// untruncated for Gaussian: used only for fill checks and estimates).
pub fn mean_particle_volume(d: &Distribution, mean_d: f64) -> f64 {
    let v = |dd: f64| PI / 6.0 * dd * dd * dd;
    match *d {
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
        Distribution::Lognormal(ln) => PI / 6.0 * ln.moment(3),
        Distribution::Table(ref t) => PI / 6.0 * t.moment(3),
        Distribution::File(ref f) => f.summary.mean_volume(),
        Distribution::Explicit => v(mean_d),
    }
}

/// The standard normal's 90% quantile: d90 / d50 = σ_g^Z90 for a lognormal.
const Z90: f64 = 1.2815515655446004;

/// The least fraction of normal draws the truncation may keep: below it, drawing a
/// volume-weighted powder of a wide spread one sphere at a time would take thousands of
/// draws a sphere.
const MIN_ACCEPTANCE: f64 = 1e-3;

/// `particles.distribution = "lognormal"`: the median and σ_g (or d10/d50/d90) of the
/// weighting given, as the number-weighted lognormal the spheres are drawn from, truncated
/// at median·σ_g^(± truncation_sigmas) of the weighting given.
fn lognormal(s: &str, p: &super::ParticlesCfg) -> Result<Lognormal> {
    let volume = by_volume(s, p)?;
    let quantiles = [p.d10, p.d50, p.d90].iter().any(|&d| d != 0.0);
    let median = p.median_diameter != 0.0 || p.geometric_std != 0.0;
    let (mu_given, sigma) = match (median, quantiles) {
        (true, true) => {
            return Err(bad(
                s,
                "particles.d50",
                "give a lognormal either by median_diameter and geometric_std or by d10, d50 and d90, not both",
            ))
        }
        (false, false) => {
            return Err(bad(
                s,
                "particles.median_diameter",
                "distribution = \"lognormal\" needs median_diameter and geometric_std (> 1), or d10, d50 and d90 (m)",
            ))
        }
        (true, false) => {
            let d = positive(s, "particles.median_diameter", p.median_diameter)?;
            let g = p.geometric_std;
            if g.is_nan() || g <= 1.0 || !g.is_finite() {
                return Err(bad(
                    s,
                    "particles.geometric_std",
                    format!("must be a finite number > 1 (1 is one size: use monosized), got {}", num(g)),
                ));
            }
            (d.ln(), g.ln())
        }
        (false, true) => from_quantiles(s, p)?,
    };
    let t = positive(s, "particles.truncation_sigmas", p.truncation_sigmas)?;
    let ln = Lognormal {
        mu: if volume {
            mu_given - 3.0 * sigma * sigma
        } else {
            mu_given
        },
        sigma,
        lo: (mu_given - t * sigma).exp(),
        hi: (mu_given + t * sigma).exp(),
    };
    if !(ln.lo > 0.0 && ln.hi.is_finite()) {
        return Err(bad(
            s,
            "particles.truncation_sigmas",
            format!(
                "median·σ_g^(±{}) leaves the finite positive diameters",
                num(t)
            ),
        ));
    }
    let kept = ln.acceptance();
    if kept < MIN_ACCEPTANCE {
        return Err(bad(
            s,
            "particles.truncation_sigmas",
            format!(
                "a volume-weighted σ_g of {} truncated at ±{}: only {kept:.1e} of the number draws fall inside (at least {MIN_ACCEPTANCE:e}); raise truncation_sigmas",
                num(sigma.exp()),
                num(t)
            ),
        ));
    }
    Ok(ln)
}

/// ln d50 and σ of the lognormal through d10, d50 and d90, by least squares on
/// ln d_p = μ + σ z_p (z = -Z90, 0, Z90): μ the mean of the three logs, σ from d10 and d90.
fn from_quantiles(s: &str, p: &super::ParticlesCfg) -> Result<(f64, f64)> {
    let d10 = positive(s, "particles.d10", p.d10)?;
    let d50 = positive(s, "particles.d50", p.d50)?;
    let d90 = positive(s, "particles.d90", p.d90)?;
    if !(d10 < d50 && d50 < d90) {
        return Err(bad(
            s,
            "particles.d50",
            format!(
                "d10 < d50 < d90 is needed, got {}, {}, {} m",
                num(d10),
                num(d50),
                num(d90)
            ),
        ));
    }
    let mu = (d10.ln() + d50.ln() + d90.ln()) / 3.0;
    let sigma = (d90.ln() - d10.ln()) / (2.0 * Z90);
    // A d50 far from the geometric mean of d10 and d90 is not a lognormal: refuse a fit
    // that would miss it by more than a tenth of σ in ln d.
    let miss = (d50.ln() - mu).abs();
    if miss > 0.1 * sigma {
        return Err(bad(
            s,
            "particles.d50",
            format!(
                "{} m is not near √(d10·d90) = {:.4e} m: no lognormal passes near d10, d50 and d90 (its d50 would be off by {:.1}%)",
                num(d50),
                (d10 * d90).sqrt(),
                100.0 * (miss.exp() - 1.0)
            ),
        ));
    }
    Ok((mu, sigma))
}

/// `particles.weighting`: whether the distribution given is by volume.
fn by_volume(s: &str, p: &super::ParticlesCfg) -> Result<bool> {
    match p.weighting.as_str() {
        "number" => Ok(false),
        "volume" => Ok(true),
        other => Err(bad(
            s,
            "particles.weighting",
            format!("unknown weighting `{other}` (allowed: number, volume)"),
        )),
    }
}

/// `particles.distribution = "table"`: the rows (inline, or read from `table_file` when
/// the config was loaded), what their fractions are, and the truncation.
fn table(s: &str, p: &super::ParticlesCfg) -> Result<SizeTable> {
    if p.table.is_empty() {
        return Err(bad(
            s,
            "particles.table",
            "distribution = \"table\" needs rows [diameter (m), fraction] in particles.table, or a CSV of them in particles.table_file",
        ));
    }
    let mut rows = Vec::with_capacity(p.table.len());
    for (k, r) in p.table.iter().enumerate() {
        let &[d, f] = r.as_slice() else {
            return Err(bad(
                s,
                "particles.table",
                format!("row {k}: expected [diameter (m), fraction], got {r:?}"),
            ));
        };
        rows.push([d, f]);
    }
    let cumulative = super::table_csv::cumulative(s, &p.table_fraction)?;
    let volume = by_volume(s, p)?;
    check_rows(&rows, cumulative)
        .map_err(|(k, msg)| bad(s, "particles.table", format!("row {k}: {msg}")))?;
    let lo = non_negative(s, "particles.min_diameter", p.min_diameter)?;
    let hi = match non_negative(s, "particles.max_diameter", p.max_diameter)? {
        0.0 => f64::INFINITY,
        hi => hi,
    };
    if hi <= lo {
        return Err(bad(
            s,
            "particles.max_diameter",
            format!(
                "{} m must be above min_diameter = {} m (0: not cut)",
                num(hi),
                num(lo)
            ),
        ));
    }
    SizeTable::new(&rows, cumulative, volume, lo, hi)
        .map_err(|msg| bad(s, "particles.min_diameter", msg))
}

/// The table's keys are refused, not ignored, when the distribution is not a table.
fn only_for_table(s: &str, p: &super::ParticlesCfg, d: &Distribution) -> Result<()> {
    if matches!(d, Distribution::Table(_)) {
        return Ok(());
    }
    let given = [
        ("particles.table", !p.table.is_empty()),
        ("particles.table_file", !p.table_file.is_empty()),
        ("particles.min_diameter", p.min_diameter != 0.0),
        ("particles.max_diameter", p.max_diameter != 0.0),
    ];
    match given.iter().find(|g| g.1) {
        Some((key, _)) => Err(bad(
            s,
            key,
            format!(
                "is for distribution = \"table\", not \"{}\" (a lognormal is cut by truncation_sigmas)",
                p.distribution
            ),
        )),
        None => Ok(()),
    }
}

/// The bed file's keys are refused, not ignored, when the distribution is not a file.
fn only_for_file(s: &str, p: &super::ParticlesCfg, d: &Distribution) -> Result<()> {
    if matches!(d, Distribution::File(_)) || p.file.is_empty() {
        return Ok(());
    }
    Err(bad(
        s,
        "particles.file",
        format!(
            "is for distribution = \"file\", not \"{}\" (set particles.distribution = \"file\" to start from it)",
            p.distribution
        ),
    ))
}
