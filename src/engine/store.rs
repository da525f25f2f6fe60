//! The particle store: structure-of-arrays state of the particles a rank holds.
//!
//! Owned particles occupy `0..n_owned`, ghost copies of other ranks' particles follow
//! (`n_owned..len()`), so one force loop serves every rank count. Only owned particles
//! are integrated; ghosts are overwritten by communication. Everything that a migrating
//! particle or a checkpoint must carry is here, keyed by the global id `id`.

use crate::physics::Vec3;

/// Number of planar walls (x-, x+, y-, y+, z-, z+).
pub const N_WALLS: usize = 6;

#[derive(Debug, Clone, Default)]
pub struct Store {
    pub n_owned: usize,
    pub id: Vec<u64>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    /// 1 / I with I = 0.4 m R².
    pub inv_inertia: Vec<f64>,
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    pub omega: Vec<Vec3>,
    pub force: Vec<Vec3>,
    pub torque: Vec<Vec3>,
    /// dt·Σ c_k / m from the last force evaluation: the explicit damping stability number
    /// of this particle, used (lagged one step) to stabilise the dashpot.
    pub damp_rate: Vec<f64>,
    /// Tangential history of each particle–wall contact.
    pub wall_history: Vec<[Vec3; N_WALLS]>,
}

impl Store {
    pub fn len(&self) -> usize {
        self.id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Append an owned particle at rest (call before any ghost is added).
    pub fn push_owned(&mut self, id: u64, radius: f64, mass: f64, x: Vec3) {
        self.id.push(id);
        self.radius.push(radius);
        self.mass.push(mass);
        self.inv_mass.push(1.0 / mass);
        self.inv_inertia.push(1.0 / (0.4 * mass * radius * radius));
        self.x.push(x);
        self.v.push(Vec3::zeros());
        self.omega.push(Vec3::zeros());
        self.force.push(Vec3::zeros());
        self.torque.push(Vec3::zeros());
        self.damp_rate.push(0.0);
        self.wall_history.push([Vec3::zeros(); N_WALLS]);
        self.n_owned += 1;
    }

    /// Append a ghost copy of another rank's particle (state filled in by the caller).
    pub fn push_ghost(&mut self, id: u64, radius: f64, mass: f64) {
        let n_owned = self.n_owned;
        self.push_owned(id, radius, mass, Vec3::zeros());
        self.n_owned = n_owned;
    }

    /// Drop all ghosts.
    pub fn truncate_ghosts(&mut self) {
        let n = self.n_owned;
        self.id.truncate(n);
        self.radius.truncate(n);
        self.mass.truncate(n);
        self.inv_mass.truncate(n);
        self.inv_inertia.truncate(n);
        self.x.truncate(n);
        self.v.truncate(n);
        self.omega.truncate(n);
        self.force.truncate(n);
        self.torque.truncate(n);
        self.damp_rate.truncate(n);
        self.wall_history.truncate(n);
    }

    /// Keep the owned particles with `keep[k]` (no ghosts may be attached).
    pub fn retain_owned(&mut self, keep: &[bool]) {
        assert_eq!(
            self.n_owned,
            self.len(),
            "retain before ghosts are attached"
        );
        fn retain<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut i = 0;
            v.retain(|_| {
                i += 1;
                keep[i - 1]
            });
        }
        retain(&mut self.id, keep);
        retain(&mut self.radius, keep);
        retain(&mut self.mass, keep);
        retain(&mut self.inv_mass, keep);
        retain(&mut self.inv_inertia, keep);
        retain(&mut self.x, keep);
        retain(&mut self.v, keep);
        retain(&mut self.omega, keep);
        retain(&mut self.force, keep);
        retain(&mut self.torque, keep);
        retain(&mut self.damp_rate, keep);
        retain(&mut self.wall_history, keep);
        self.n_owned = self.id.len();
    }

    /// Reorder the owned particles by global id (ghosts must be absent), so that loops and
    /// sums run in an order that does not depend on how particles reached this rank.
    pub fn sort_owned_by_id(&mut self) {
        assert_eq!(self.n_owned, self.len(), "sort before ghosts are attached");
        if self.id.windows(2).all(|w| w[0] < w[1]) {
            return; // the common case between migrations
        }
        let mut perm: Vec<usize> = (0..self.n_owned).collect();
        perm.sort_unstable_by_key(|&k| self.id[k]);
        fn apply<T: Clone>(v: &mut Vec<T>, perm: &[usize]) {
            let old = std::mem::take(v);
            *v = perm.iter().map(|&k| old[k].clone()).collect();
        }
        apply(&mut self.id, &perm);
        apply(&mut self.radius, &perm);
        apply(&mut self.mass, &perm);
        apply(&mut self.inv_mass, &perm);
        apply(&mut self.inv_inertia, &perm);
        apply(&mut self.x, &perm);
        apply(&mut self.v, &perm);
        apply(&mut self.omega, &perm);
        apply(&mut self.force, &perm);
        apply(&mut self.torque, &perm);
        apply(&mut self.damp_rate, &perm);
        apply(&mut self.wall_history, &perm);
    }

    /// Kinetic energy (translational + rotational) of the owned particles.
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.n_owned)
            .map(|k| {
                let inertia = 0.4 * self.mass[k] * self.radius[k] * self.radius[k];
                0.5 * self.mass[k] * self.v[k].norm_squared()
                    + 0.5 * inertia * self.omega[k].norm_squared()
            })
            .sum()
    }
}
