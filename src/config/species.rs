//! Several species of particles in one scene ([[species]] and [[pairs]]): what each is
//! (a name, its share of `particles.count`, its sizes and material, each inheriting
//! what it does not set from [particles] and [material]), the walls as a species of
//! their own ("wall"), and the material of every pair of species and of every species
//! with the walls ([`Material::pair`]: the pair's coefficients if given, else mixed).
//!
//! A scene without [[species]] has none of this: its one material and distribution are
//! those of [particles] and [material], and the force loop compiled for it knows of no
//! species.

use super::scene::{bad, material, non_negative};
use super::sizes::{mean_particle_volume, Distribution, Particles};
use super::{Config, ParticlesCfg};
use crate::error::{num, Error, Result};
use crate::physics::material::{Constants, Material, PairGiven};

/// The name that makes a species the walls' material.
pub const WALL: &str = "wall";

/// Largest number of particle species (the species index is a byte in the force loop).
pub const MAX_SPECIES: usize = 16;

/// One particle species.
#[derive(Debug, Clone)]
pub struct Species {
    pub name: String,
    /// Particles of this species in the scene (its share of particles.count).
    pub count: u64,
    /// Its sizes: distribution, mean and the diameter range it gives.
    pub sizes: Particles,
    pub material: Material,
}

/// The species of a scene and the material of each pair of them and of each with the
/// walls.
#[derive(Debug, Clone)]
pub struct SpeciesSet {
    pub species: Vec<Species>,
    /// The walls' own material (a "wall" species), None: each species meets the walls
    /// as its own material (as a scene without species does).
    pub wall: Option<Constants>,
    /// Material of pair (a, b), a <= b, at [`SpeciesSet::pair_index`].
    pub pairs: Vec<Material>,
    /// Material of species a with the walls, at a.
    pub walls: Vec<Material>,
}

impl SpeciesSet {
    pub fn len(&self) -> usize {
        self.species.len()
    }

    pub fn is_empty(&self) -> bool {
        self.species.is_empty()
    }

    /// Index of the pair of species a and b (either order) in [`SpeciesSet::pairs`].
    pub fn pair_index(&self, a: usize, b: usize) -> usize {
        pair_index(self.len(), a, b)
    }
}

/// Index of pair (a, b) among the n(n+1)/2 pairs of n species, row by row of a <= b.
pub fn pair_index(n: usize, a: usize, b: usize) -> usize {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    a * n - a * (a + 1) / 2 + b
}

/// `[[species]]` and `[[pairs]]` of a config (None without species).
pub(super) fn of_config(s: &str, c: &Config, box_size: [f64; 3]) -> Result<Option<SpeciesSet>> {
    if c.species.is_empty() {
        if !c.pairs.is_empty() {
            return Err(bad(s, "pairs", "[[pairs]] needs [[species]] to name"));
        }
        return Ok(None);
    }
    let mut species = Vec::new();
    let mut wall = None;
    for (k, sp) in c.species.iter().enumerate() {
        let at = |e: Error| within(s, k, &sp.name, e);
        if sp.name.is_empty() {
            return Err(bad(
                s,
                &format!("species[{k}].name"),
                "every species needs a name",
            ));
        }
        if c.species[..k].iter().any(|o| o.name == sp.name) {
            return Err(bad(
                s,
                &format!("species[{k}].name"),
                format!("`{}` names two species", sp.name),
            ));
        }
        if sp.name == WALL {
            wall = Some(wall_constants(s, k, c, sp)?);
            continue;
        }
        let sizes_cfg = merged_particles(&c.particles, &sp.particles, s, k)?;
        let (sizes, density) = Particles::new(s, &sizes_cfg, box_size, None).map_err(at)?;
        if matches!(
            sizes.distribution,
            Distribution::Explicit | Distribution::File(_)
        ) {
            return Err(bad(
                s,
                &format!("species[{k}].particles.distribution"),
                "a species draws its sizes (allowed: monosized, uniform, gaussian, lognormal, table); a listed or file bed is the scene's",
            ));
        }
        let m = merged_material(&c.material, &sp.material, s, k)?;
        let material = material(s, &m, density).map_err(at)?;
        species.push(Species {
            name: sp.name.clone(),
            count: 0,
            sizes,
            material: Material::new(constants(&material)),
        });
    }
    if species.is_empty() {
        return Err(bad(
            s,
            "species",
            "a \"wall\" species alone: name at least one particle species",
        ));
    }
    if species.len() > MAX_SPECIES {
        return Err(bad(
            s,
            "species",
            format!("{} particle species, at most {MAX_SPECIES}", species.len()),
        ));
    }
    counts(s, c, &mut species)?;
    let (pairs, walls) = pair_materials(s, c, &species, wall.as_ref())?;
    Ok(Some(SpeciesSet {
        species,
        wall,
        pairs,
        walls,
    }))
}

/// An error of a species' merged table, said as the species' key.
fn within(s: &str, k: usize, name: &str, e: Error) -> Error {
    match e {
        Error::Input(m) => match m.strip_prefix(&format!("{s}: ")) {
            Some(rest) => Error::input(format!("{s}: species[{k}] \"{name}\": {rest}")),
            None => Error::Input(m),
        },
        other => other,
    }
}

fn constants(m: &Material) -> Constants {
    Constants {
        density: m.density,
        youngs: m.youngs,
        poisson: m.poisson,
        restitution: m.restitution,
        mu_s: m.mu_s,
        mu_r: m.mu_r,
        gamma: m.gamma,
        hamaker: m.hamaker,
    }
}

/// [particles] with the species' keys over it (its count is set later).
fn merged_particles(
    base: &ParticlesCfg,
    over: &toml::Table,
    s: &str,
    k: usize,
) -> Result<ParticlesCfg> {
    let mut v = toml::Value::try_from(base).expect("the particles table serialises");
    if over.contains_key("table") {
        // A species' table is its own rows, not the scene's file.
        if let Some(t) = v.as_table_mut() {
            t.insert("table_file".into(), toml::Value::String(String::new()));
        }
    }
    for (key, value) in over {
        v.as_table_mut()
            .expect("a table")
            .insert(key.clone(), value.clone());
    }
    if let Some(t) = v.as_table_mut() {
        // A species draws its sizes, whatever the scene's bed is.
        if !over.contains_key("distribution") && !drawn(&base.distribution) {
            t.insert(
                "distribution".into(),
                toml::Value::String("monosized".into()),
            );
        }
        t.insert("count".into(), toml::Value::Integer(1));
    }
    v.try_into().map_err(|e: toml::de::Error| {
        Error::input(format!(
            "{s}: species[{k}].particles: {}",
            e.message().replace('\n', " ")
        ))
    })
}

pub(super) fn drawn(distribution: &str) -> bool {
    matches!(
        distribution,
        "monosized" | "uniform" | "gaussian" | "lognormal" | "table"
    )
}

fn merged_material(
    base: &super::MaterialCfg,
    over: &toml::Table,
    s: &str,
    k: usize,
) -> Result<super::MaterialCfg> {
    let mut v = toml::Value::try_from(base).expect("the material table serialises");
    for (key, value) in over {
        v.as_table_mut()
            .expect("a table")
            .insert(key.clone(), value.clone());
    }
    v.try_into().map_err(|e: toml::de::Error| {
        Error::input(format!(
            "{s}: species[{k}].material: {}",
            e.message().replace('\n', " ")
        ))
    })
}

/// The walls' material: [material] with the "wall" species' keys over it; a wall has no
/// share of the particles and no sizes.
fn wall_constants(s: &str, k: usize, c: &Config, sp: &super::SpeciesCfg) -> Result<Constants> {
    if sp.fraction != 0.0 || sp.mass_fraction != 0.0 || !sp.particles.is_empty() {
        return Err(bad(
            s,
            &format!("species[{k}]"),
            "the \"wall\" species is the walls' material: it takes [material] keys only (no fraction, no particles)",
        ));
    }
    let m = merged_material(&c.material, &sp.material, s, k)?;
    // Walls do not move: the density is any positive number.
    let material = material(s, &m, 1.0).map_err(|e| within(s, k, WALL, e))?;
    Ok(constants(&material))
}

/// Each species' count: its fraction of particles.count by number, or by mass through
/// its mean particle mass, rounded so that the counts sum to particles.count (largest
/// remainders first; every species at least one).
fn counts(s: &str, c: &Config, species: &mut [Species]) -> Result<()> {
    let particle_species: Vec<&super::SpeciesCfg> =
        c.species.iter().filter(|sp| sp.name != WALL).collect();
    let by_mass = particle_species.iter().any(|sp| sp.mass_fraction != 0.0);
    let key = if by_mass { "mass_fraction" } else { "fraction" };
    let mut shares = Vec::new();
    for (k, sp) in particle_species.iter().enumerate() {
        let (f, other) = if by_mass {
            (sp.mass_fraction, sp.fraction)
        } else {
            (sp.fraction, sp.mass_fraction)
        };
        if other != 0.0 {
            return Err(bad(
                s,
                &format!("species[{k}]"),
                "give every species a fraction (by number) or every species a mass_fraction, not both kinds",
            ));
        }
        let f = non_negative(s, &format!("species[{k}].{key}"), f)?;
        if f == 0.0 {
            return Err(bad(
                s,
                &format!("species[{k}].{key}"),
                format!(
                    "species `{}` has no share (every species needs {key} > 0)",
                    sp.name
                ),
            ));
        }
        shares.push(f);
    }
    let sum: f64 = shares.iter().sum();
    if (sum - 1.0).abs() > 1e-6 {
        let hint = if (sum - 100.0).abs() < 1e-4 {
            " (percent? give fractions of 1)"
        } else {
            ""
        };
        return Err(bad(
            s,
            &format!("species.{key}"),
            format!("the species' {key}s sum to {}, not 1{hint}", num(sum)),
        ));
    }
    // By mass: number share ∝ mass share / mean particle mass.
    let weights: Vec<f64> = species
        .iter()
        .zip(&shares)
        .map(|(sp, &f)| {
            if by_mass {
                f / (sp.material.density
                    * mean_particle_volume(&sp.sizes.distribution, sp.sizes.mean_diameter))
            } else {
                f
            }
        })
        .collect();
    let total = c.particles.count;
    let n = split(total, &weights);
    for (k, (sp, &n)) in species.iter_mut().zip(&n).enumerate() {
        if n == 0 {
            return Err(bad(
                s,
                &format!("species[{k}].{key}"),
                format!(
                    "species `{}` gets no particle of particles.count = {total}: raise the count or its share",
                    sp.name
                ),
            ));
        }
        sp.count = n;
        sp.sizes.count = n as usize;
    }
    Ok(())
}

/// `total` split in proportion to `weights`: floors, then one more to the largest
/// remainders (ties to the first).
fn split(total: u64, weights: &[f64]) -> Vec<u64> {
    let sum: f64 = weights.iter().sum();
    let exact: Vec<f64> = weights.iter().map(|w| w / sum * total as f64).collect();
    let mut n: Vec<u64> = exact.iter().map(|x| x.floor() as u64).collect();
    let mut order: Vec<usize> = (0..n.len()).collect();
    order.sort_by(|&a, &b| {
        (exact[b] - n[b] as f64)
            .total_cmp(&(exact[a] - n[a] as f64))
            .then(a.cmp(&b))
    });
    let short = total.saturating_sub(n.iter().sum());
    for &k in order.iter().cycle().take(short as usize) {
        n[k] += 1;
    }
    n
}

/// The material of every pair of species and of every species with the walls, with
/// what [[pairs]] gives.
fn pair_materials(
    s: &str,
    c: &Config,
    species: &[Species],
    wall: Option<&Constants>,
) -> Result<(Vec<Material>, Vec<Material>)> {
    let n = species.len();
    let index = |name: &str| species.iter().position(|sp| sp.name == name);
    let mut given = vec![None; n * (n + 1) / 2];
    let mut wall_given = vec![None; n];
    for (k, p) in c.pairs.iter().enumerate() {
        let at = format!("pairs[{k}]");
        let [a, b] = p.species.as_slice() else {
            return Err(bad(
                s,
                &format!("{at}.species"),
                "expected two species names",
            ));
        };
        let known: Vec<&str> = species
            .iter()
            .map(|sp| sp.name.as_str())
            .chain([WALL])
            .collect();
        let look = |name: &String| {
            (name == WALL)
                .then_some(usize::MAX)
                .or_else(|| index(name))
                .ok_or_else(|| {
                    bad(
                        s,
                        &format!("{at}.species"),
                        format!("no species `{name}` (known: {})", known.join(", ")),
                    )
                })
        };
        let (ia, ib) = (look(a)?, look(b)?);
        let g = pair_given(s, &at, p)?;
        let slot = match (ia, ib) {
            (usize::MAX, usize::MAX) => {
                return Err(bad(
                    s,
                    &format!("{at}.species"),
                    "a pair of walls never meets",
                ))
            }
            (usize::MAX, x) | (x, usize::MAX) => &mut wall_given[x],
            (x, y) => &mut given[pair_index(n, x, y)],
        };
        if slot.is_some() {
            return Err(bad(
                s,
                &format!("{at}.species"),
                format!("the pair {a}, {b} is given twice"),
            ));
        }
        *slot = Some(g);
    }
    let consts: Vec<Constants> = species.iter().map(|sp| constants(&sp.material)).collect();
    let mut pairs = Vec::with_capacity(given.len());
    for a in 0..n {
        for b in a..n {
            let g = given[pair_index(n, a, b)].unwrap_or_default();
            pairs.push(Material::pair(&consts[a], &consts[b], &g));
        }
    }
    let walls = (0..n)
        .map(|a| {
            let g = wall_given[a].unwrap_or_default();
            Material::pair(&consts[a], wall.unwrap_or(&consts[a]), &g)
        })
        .collect();
    Ok((pairs, walls))
}

fn pair_given(s: &str, at: &str, p: &super::PairCfg) -> Result<PairGiven> {
    let check = |key: &str, v: Option<f64>| -> Result<Option<f64>> {
        v.map(|x| non_negative(s, &format!("{at}.{key}"), x))
            .transpose()
    };
    if let Some(e) = p.restitution {
        if !(e > 0.0 && e <= 1.0) {
            return Err(bad(
                s,
                &format!("{at}.restitution"),
                format!("must be in (0, 1], got {}", num(e)),
            ));
        }
    }
    Ok(PairGiven {
        restitution: p.restitution,
        mu_s: check("sliding_friction", p.sliding_friction)?,
        mu_r: check("rolling_friction", p.rolling_friction)?,
        gamma: check("damping_time", p.damping_time)?,
        hamaker: check("hamaker", p.hamaker)?,
    })
}

impl SpeciesSet {
    /// `granpack check` rows: each species (count, share, sizes, material) and the
    /// material of each pair and of each species with the walls.
    pub fn rows(&self) -> Vec<(String, String)> {
        let total: u64 = self.species.iter().map(|s| s.count).sum();
        let mut out = Vec::new();
        for sp in &self.species {
            let m = &sp.material;
            let mass = m.density * sp.sizes.mean_volume();
            out.push((
                format!("species {}", sp.name),
                format!(
                    "{} particles ({:.4} by number), {}; density {} kg/m^3, Y {:e} Pa, ν {}, e {}, μ_s {}, μ_r {}, γ {:e} s, A {:e} J; mean mass {mass:.4e} kg",
                    sp.count,
                    sp.count as f64 / total as f64,
                    sp.sizes.describe(),
                    m.density, m.youngs, m.poisson, m.restitution, m.mu_s, m.mu_r, m.gamma, m.hamaker
                ),
            ));
        }
        if let Some(w) = &self.wall {
            out.push((
                "species wall".into(),
                format!(
                    "Y {:e} Pa, ν {}, e {}, μ_s {}, μ_r {}, A {:e} J",
                    w.youngs, w.poisson, w.restitution, w.mu_s, w.mu_r, w.hamaker
                ),
            ));
        }
        for (what, m) in self.named_pairs() {
            out.push((
                format!("pair {what}"),
                format!(
                    "Y* {:.4e} Pa, G* {:.4e} Pa, e {:.4}, μ_s {:.4}, μ_r {:.4e}, γ {:.4e} s, A {:.4e} J",
                    m.y_eff, m.g_eff, m.restitution, m.mu_s, m.mu_r, m.gamma, m.hamaker
                ),
            ));
        }
        out
    }

    /// Every pair's material with its name ("a–b", then "a–wall"), in pair order.
    pub fn named_pairs(&self) -> Vec<(String, &Material)> {
        let n = self.len();
        let name = |a: usize| self.species[a].name.as_str();
        let mut out = Vec::new();
        for a in 0..n {
            for b in a..n {
                out.push((
                    format!("{}–{}", name(a), name(b)),
                    &self.pairs[self.pair_index(a, b)],
                ));
            }
        }
        for a in 0..n {
            out.push((format!("{}–wall", name(a)), &self.walls[a]));
        }
        out
    }

    /// The species' physics as `name = value` lines for a checkpoint's figures (a
    /// restart compares them): each species' count and material, each pair's material.
    pub fn figures(&self) -> String {
        let mut out = String::new();
        for sp in &self.species {
            let m = &sp.material;
            out += &format!(
                "species.{}: count = {}, density = {:e}, youngs_modulus = {:e}, poisson_ratio = {:e}\n",
                sp.name, sp.count, m.density, m.youngs, m.poisson
            );
        }
        for (what, m) in self.named_pairs() {
            out += &format!(
                "pair.{what}: y_eff = {:e}, g_eff = {:e}, beta = {:e}, mu_s = {:e}, mu_r = {:e}, gamma = {:e}, hamaker = {:e}, xi_max_per_overlap = {:e}\n",
                m.y_eff, m.g_eff, m.beta, m.mu_s, m.mu_r, m.gamma, m.hamaker, m.xi_max_per_overlap
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_are_numbered_row_by_row_either_way_round() {
        let n = 3;
        let mut seen = Vec::new();
        for a in 0..n {
            for b in a..n {
                assert_eq!(pair_index(n, a, b), pair_index(n, b, a));
                seen.push(pair_index(n, a, b));
            }
        }
        assert_eq!(seen, (0..6).collect::<Vec<_>>());
    }

    #[test]
    fn a_split_sums_to_the_total_with_the_largest_remainders_rounded_up() {
        assert_eq!(split(10, &[1.0, 1.0, 1.0]), vec![4, 3, 3]);
        assert_eq!(split(4500, &[0.2, 0.8]), vec![900, 3600]);
        // 3.5, 1.75, 1.75: the two remainders of 0.75 get the two left over.
        assert_eq!(split(7, &[0.5, 0.25, 0.25]), vec![3, 2, 2]);
        for total in [1u64, 2, 99, 4500] {
            assert_eq!(split(total, &[0.3, 0.3, 0.4]).iter().sum::<u64>(), total);
        }
    }
}
