//! Coordination numbers: particle–particle contacts by the paper's distance criterion.
//!
//! Two particles are in contact when their centre distance is below
//! `contact_factor · (R_i + R_j)` (the paper uses 1.01 (d_1 + d_2)/2, after ref. 23), a
//! geometric criterion that does not depend on the force model. Wall contacts are not
//! counted: the paper's coordination number is a particle–particle statistic, and the core
//! value is kept away from the walls anyway.

use super::grid::CellGrid;
use super::Window;
use crate::physics::Vec3;

/// Contacts of every particle.
#[derive(Debug, Clone, PartialEq)]
pub struct Contacts {
    /// Number of contact partners of each particle (same order as the input).
    pub per_particle: Vec<u32>,
    /// Number of distinct contacting pairs.
    pub pairs: usize,
}

/// Finds all contacting pairs with a cell grid (O(N)). Particles with non-finite position
/// or radius have no contacts.
pub fn contacts(positions: &[Vec3], radii: &[f64], contact_factor: f64) -> Contacts {
    let n = positions.len().min(radii.len());
    let positions = &positions[..n];
    let mut per_particle = vec![0u32; n];
    let r_max = radii[..n]
        .iter()
        .copied()
        .filter(|r| r.is_finite())
        .fold(0.0f64, f64::max);
    let cutoff = contact_factor * 2.0 * r_max;
    let grid = CellGrid::new(positions, cutoff, 1);
    let mut pairs = 0usize;
    grid.for_each_pair(|i, j, d2| {
        let c = contact_factor * (radii[i] + radii[j]);
        if d2 < c * c {
            per_particle[i] += 1;
            per_particle[j] += 1;
            pairs += 1;
        }
    });
    Contacts {
        per_particle,
        pairs,
    }
}

/// Mean coordination number over all particles, `2 · pairs / N`; NaN when `N = 0`.
pub fn coordination_number(c: &Contacts) -> f64 {
    if c.per_particle.is_empty() {
        f64::NAN
    } else {
        2.0 * c.pairs as f64 / c.per_particle.len() as f64
    }
}

/// Mean contact count of the particles whose centre lies in `window` (all their partners
/// count, inside the window or not), and how many such particles there are. NaN when none.
pub fn coordination_number_in(positions: &[Vec3], c: &Contacts, window: &Window) -> (f64, usize) {
    let (sum, n) = positions
        .iter()
        .zip(&c.per_particle)
        .filter(|(p, _)| window.contains(p))
        .fold((0u64, 0usize), |(s, n), (_, &k)| (s + k as u64, n + 1));
    if n == 0 {
        (f64::NAN, 0)
    } else {
        (sum as f64 / n as f64, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::test_util::{fcc_lattice, Rng};

    #[test]
    fn simple_cubic_interior_has_six() {
        let (a, n) = (1.0, 6);
        let mut p = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    p.push(Vec3::new(i as f64, j as f64, k as f64) * a);
                }
            }
        }
        let c = contacts(&p, &vec![a / 2.0; p.len()], 1.01);
        // Pairs in an n³ SC block: 3 n² (n - 1).
        assert_eq!(c.pairs, 3 * n * n * (n - 1));
        let w = Window {
            lo: [0.5; 3],
            hi: [n as f64 - 1.5; 3],
        };
        let (cn, k) = coordination_number_in(&p, &c, &w);
        assert_eq!(k, (n - 2).pow(3));
        assert_eq!(cn, 6.0);
    }

    #[test]
    fn fcc_interior_has_twelve() {
        let a = 1.0;
        let (p, rad) = fcc_lattice(a, [0, 0, 0], [5, 5, 5]);
        let c = contacts(&p, &rad, 1.01);
        let w = Window {
            lo: [0.9; 3],
            hi: [4.1; 3],
        };
        let (cn, k) = coordination_number_in(&p, &c, &w);
        assert!(k > 100);
        assert_eq!(cn, 12.0);
        // Whole-block CN is lower (surface particles).
        assert!(coordination_number(&c) < 12.0);
    }

    #[test]
    fn contact_criterion_and_polydispersity() {
        // Radii 1 and 2: threshold 1.01 · 3 = 3.03.
        let p = vec![
            Vec3::zeros(),
            Vec3::new(3.02, 0.0, 0.0),
            Vec3::new(-3.04, 0.0, 0.0),
        ];
        let c = contacts(&p, &[1.0, 2.0, 2.0], 1.01);
        assert_eq!(c.per_particle, vec![1, 1, 0]);
        assert_eq!(c.pairs, 1);
        assert!((coordination_number(&c) - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn matches_brute_force_on_random_polydisperse_cloud() {
        let mut rng = Rng::new(11);
        let n = 800;
        let p: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 0.5)
            .collect();
        let rad: Vec<f64> = (0..n).map(|_| 0.01 + 0.03 * rng.uniform()).collect();
        let c = contacts(&p, &rad, 1.01);
        let mut want = vec![0u32; n];
        for i in 0..n {
            for j in i + 1..n {
                if (p[i] - p[j]).norm() < 1.01 * (rad[i] + rad[j]) {
                    want[i] += 1;
                    want[j] += 1;
                }
            }
        }
        assert_eq!(c.per_particle, want);
    }

    #[test]
    fn empty_input() {
        let c = contacts(&[], &[], 1.01);
        assert!(coordination_number(&c).is_nan());
        let w = Window {
            lo: [0.0; 3],
            hi: [1.0; 3],
        };
        assert_eq!(coordination_number_in(&[], &c, &w).1, 0);
    }
}
