//! Initial state: particle sizes from the scene's distribution and random placement.
//!
//! Both are pure functions of (seed, particle id) through [`KeyedRng`], so every rank can
//! generate the same global initial state and keep its own part.

use super::rng::{KeyedRng, Purpose};
use crate::config::scene::Distribution;
use crate::error::{Error, Result};
use crate::physics::Vec3;
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};

/// Diameters of particles 0..n.
///
/// - monosized: all `mean`;
/// - uniform: size classes mean-k·step ... mean+k·step (k = floor(half/step)), particle i
///   in class i mod (2k+1), so class counts differ by at most one;
/// - gaussian: N(mean, σ²) redrawn outside mean ± trunc·σ (a truncated normal).
pub fn diameters(dist: Distribution, mean: f64, n: usize, seed: u64) -> Vec<f64> {
    match dist {
        Distribution::Monosized => vec![mean; n],
        Distribution::Uniform { half, step } => {
            let k = (half / step + 1e-9).floor() as i64;
            let classes = (2 * k + 1) as usize;
            (0..n)
                .map(|i| mean + ((i % classes) as i64 - k) as f64 * step)
                .collect()
        }
        Distribution::Gaussian { sigma, trunc } => (0..n)
            .map(|i| {
                let mut rng = KeyedRng::new(seed, Purpose::Size, i as u64);
                loop {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    if z.abs() <= trunc {
                        break mean + sigma * z;
                    }
                }
            })
            .collect(),
        Distribution::Explicit => unreachable!("explicit sizes come with their rows"),
    }
}

/// Mean and population standard deviation of a set of diameters.
pub fn mean_std(d: &[f64]) -> (f64, f64) {
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let var = d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Attempts per particle before placement gives up.
pub const MAX_ATTEMPTS: u64 = 20_000;

/// Random sequential placement in the box: no sphere touches another or a wall.
/// Larger spheres are placed first (ties by id), each at uniformly random positions until
/// one is free; attempt k of particle i uses draw k of stream (seed, Placement, i).
pub fn place(radii: &[f64], box_size: Vec3, seed: u64) -> Result<Vec<Vec3>> {
    let n = radii.len();
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let cell = 2.0 * r_max;
    let dims: [usize; 3] = std::array::from_fn(|k| ((box_size[k] / cell).floor() as usize).max(1));
    let cell_of = |p: &Vec3| -> [usize; 3] {
        std::array::from_fn(|k| ((p[k] / box_size[k] * dims[k] as f64) as usize).min(dims[k] - 1))
    };
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
    let mut pos = vec![Vec3::zeros(); n];
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| radii[b].total_cmp(&radii[a]).then(a.cmp(&b)));
    for &i in &order {
        let r = radii[i];
        let mut rng = KeyedRng::new(seed, Purpose::Placement, i as u64);
        let mut placed = false;
        for _ in 0..MAX_ATTEMPTS {
            let p = Vec3::new(
                rng.gen_range(r..box_size.x - r),
                rng.gen_range(r..box_size.y - r),
                rng.gen_range(r..box_size.z - r),
            );
            if !(0..3).all(|k| p[k] - r > 0.0 && box_size[k] - p[k] - r > 0.0) {
                continue;
            }
            let c = cell_of(&p);
            let mut free = true;
            'search: for dx in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dz in -1i64..=1 {
                        let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                        if (0..3).any(|k| q[k] < 0 || q[k] >= dims[k] as i64) {
                            continue;
                        }
                        let idx =
                            (q[0] as usize * dims[1] + q[1] as usize) * dims[2] + q[2] as usize;
                        for &j in &grid[idx] {
                            let j = j as usize;
                            let lim = r + radii[j];
                            if (p - pos[j]).norm_squared() <= lim * lim {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free {
                pos[i] = p;
                grid[(c[0] * dims[1] + c[1]) * dims[2] + c[2]].push(i as u32);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(Error::input(format!(
                "particles.count: could not place particle {i} (d = {:.3e} m) without contact after {MAX_ATTEMPTS} attempts; the box is too full for random placement (fewer particles or a larger box.size)",
                2.0 * r
            )));
        }
    }
    Ok(pos)
}
