//! What a scene with species checks and derives from them: the scene's sizes as the
//! species' together, the time step against every pair's law, the parts' coefficients
//! of every pair, and which parts are idle for all of them.

use super::scene::bad;
use super::sizes::Particles;
use super::species::{drawn, SpeciesSet};
use super::Config;
use crate::error::Result;
use crate::physics::material::Material;

/// The scene's particles with species: their sizes are the species' (the diameter range
/// over all, the mean by number), drawn at the start; a bed from a file or listed rows,
/// or poured spheres, take their species from elsewhere and are refused here.
pub(super) fn scene_particles(
    s: &str,
    c: &Config,
    particles: &mut Particles,
    set: &SpeciesSet,
) -> Result<()> {
    if !drawn(&c.particles.distribution) {
        return Err(bad(
            s,
            "particles.distribution",
            format!(
                "`{}` with [[species]]: species draw their sizes (allowed with species: monosized, uniform, gaussian, lognormal, table)",
                c.particles.distribution
            ),
        ));
    }
    let sp = &set.species;
    particles.min_diameter = sp
        .iter()
        .map(|x| x.sizes.min_diameter)
        .fold(f64::INFINITY, f64::min);
    particles.max_diameter = sp.iter().map(|x| x.sizes.max_diameter).fold(0.0, f64::max);
    let n: u64 = sp.iter().map(|x| x.count).sum();
    particles.mean_diameter = sp
        .iter()
        .map(|x| x.count as f64 * x.sizes.mean_diameter)
        .sum::<f64>()
        / n as f64;
    let each: Vec<String> = sp
        .iter()
        .map(|x| format!("{} {} ({})", x.name, x.count, x.sizes.describe()))
        .collect();
    particles.mixture = Some(super::sizes::Mixture {
        mean_volume: sp
            .iter()
            .map(|x| x.count as f64 * x.sizes.mean_volume())
            .sum::<f64>()
            / n as f64,
        describe: format!("{} species: {}", sp.len(), each.join("; ")),
    });
    Ok(())
}

/// The time step against each pair's law, for the smallest sphere of the pair (and of
/// each species with the walls).
pub(super) fn time_steps(s: &str, law: &super::scene::Law, set: &SpeciesSet) -> Result<()> {
    let n = set.len();
    let small = |a: usize| set.species[a].sizes.min_diameter / 2.0;
    let check = |m: &Material, r: f64, what: String| -> Result<()> {
        let ctx = crate::physics::PartContext {
            material: *m,
            ..law.parts.clone()
        };
        let mass = set
            .species
            .iter()
            .map(|x| x.material.mass(r))
            .fold(f64::INFINITY, f64::min);
        match law
            .spec
            .normal_info(&ctx)
            .time_step_error(law.parts.dt, r, mass)
        {
            Some(why) => Err(bad(s, "run.dt", format!("{what}: {why}"))),
            None => Ok(()),
        }
    };
    for a in 0..n {
        for b in a..n {
            let what = format!(
                "species {} with {}",
                set.species[a].name, set.species[b].name
            );
            check(
                &set.pairs[set.pair_index(a, b)],
                small(a).min(small(b)),
                what,
            )?;
        }
        check(
            &set.walls[a],
            small(a),
            format!("species {} with the walls", set.species[a].name),
        )?;
    }
    Ok(())
}

/// The context a part's idleness is judged on: the scene's, with each coefficient the
/// largest of any pair's (a part is off only if it would do nothing for every pair).
pub(super) fn widest_context(
    parts: &crate::physics::PartContext,
    set: &SpeciesSet,
) -> crate::physics::PartContext {
    let mut c = parts.clone();
    for m in set.pairs.iter().chain(&set.walls) {
        let w = &mut c.material;
        w.mu_s = w.mu_s.max(m.mu_s);
        w.mu_r = w.mu_r.max(m.mu_r);
        w.gamma = w.gamma.max(m.gamma);
        w.hamaker = w.hamaker.max(m.hamaker);
    }
    c
}

/// Each pair's coefficients checked by the law's parts, naming the pair.
pub(super) fn check_pairs(
    s: &str,
    spec: &crate::physics::registry::LawSpec,
    parts: &crate::physics::PartContext,
    set: &SpeciesSet,
) -> Result<()> {
    let n = set.len();
    let mut named = Vec::new();
    for a in 0..n {
        for b in a..n {
            named.push((
                set.pair_index(a, b),
                format!("{} with {}", set.species[a].name, set.species[b].name),
            ));
        }
    }
    let of_pairs = named.into_iter().map(|(k, what)| (&set.pairs[k], what));
    let of_walls = set
        .species
        .iter()
        .zip(&set.walls)
        .map(|(sp, m)| (m, format!("{} with the walls", sp.name)));
    for (m, what) in of_pairs.chain(of_walls) {
        let ctx = crate::physics::PartContext {
            material: *m,
            ..parts.clone()
        };
        spec.check(&ctx)
            .map_err(|(key, why)| bad(s, &key, format!("{why} (species {what})")))?;
    }
    Ok(())
}
