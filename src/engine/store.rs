//! The particle store: structure-of-arrays state of the particles a rank holds.
//!
//! Owned particles occupy `0..n_owned`, ghost copies of other ranks' particles follow
//! (`n_owned..len()`), so one force loop serves every rank count. Only owned particles
//! are integrated; ghosts are overwritten by communication. Everything that a migrating
//! particle or a checkpoint must carry is here, keyed by the global id `id`.

use crate::physics::Vec3;

/// Number of planar walls (x-, x+, y-, y+, z-, z+).
pub const N_WALLS: usize = 6;

/// Run `$body` with `$c` bound to each per-particle column of `$s` in turn, so that an
/// operation on whole particles (reorder, truncate, filter) cannot forget a column.
macro_rules! each_column {
    ($s:expr, $c:ident => $body:expr) => {{
        each_column!(@ $s, $c, $body; id radius mass inv_mass inv_inertia x v omega force torque damp_rate wall_history)
    }};
    (@ $s:expr, $c:ident, $body:expr; $($field:ident)*) => {{
        $({
            let $c = &mut $s.$field;
            $body;
        })*
    }};
}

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
        each_column!(self, c => c.truncate(n));
    }

    /// Keep the owned particles with `keep[k]` (no ghosts may be attached).
    pub fn retain_owned(&mut self, keep: &[bool]) {
        assert_eq!(
            self.n_owned,
            self.len(),
            "retain before ghosts are attached"
        );
        each_column!(self, c => {
            let mut k = 0;
            c.retain(|_| {
                k += 1;
                keep[k - 1]
            })
        });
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
        each_column!(self, c => {
            let old = std::mem::take(c);
            *c = perm.iter().map(|&k| old[k]).collect();
        });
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
