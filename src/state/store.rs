//! The particle store: structure-of-arrays state of the particles a rank holds, and the
//! one table of its columns.
//!
//! Owned particles occupy `0..n_owned`, ghost copies of other ranks' particles follow
//! (`n_owned..len()`), so one force loop serves every rank count. Only owned particles
//! are integrated; ghosts are overwritten by communication.
//!
//! Every column is declared once, in the `columns!` list below: its field, dataset name,
//! unit and where it goes (with a migrating particle, into a ghost when it is made or
//! every step, into checkpoints). Migration rows, ghost rows and the checkpoint datasets are
//! all generated from [`COLUMNS`], so a new per-particle field is one line there (final.h5
//! lists its own datasets, `io::hdf5_out`).

use super::column::{Column, Flat};
use crate::physics::material::{sphere_inertia, sphere_kinetic_energy};
use crate::physics::Vec3;

/// Number of planar walls (x-, x+, y-, y+, z-, z+).
pub const N_WALLS: usize = 6;

/// When a ghost copy carries a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ghost {
    /// Never (ghost rows hold zeros).
    No,
    /// When the ghost is made, at a neighbor-list rebuild.
    Build,
    /// When it is made and refreshed every step.
    Step,
}

/// How a column's values are stored in files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// u64 global ids.
    Id,
    Real,
}

/// One per-particle column: what it is and where it goes.
pub struct ColumnInfo {
    /// Its dataset name in checkpoints.
    pub name: &'static str,
    pub unit: &'static str,
    pub kind: Kind,
    /// Travels with a particle that moves to another rank.
    pub migrates: bool,
    pub ghost: Ghost,
    /// Written to and read from checkpoints (otherwise derived on reading).
    pub checkpoint: bool,
    pub get: fn(&Store) -> &dyn Column,
    pub get_mut: fn(&mut Store) -> &mut dyn Column,
}

macro_rules! columns {
    ($( $(#[doc = $doc:literal])* $field:ident : $ty:ty => $name:literal, $unit:literal, $kind:ident,
        migrates $mig:literal, ghost $ghost:ident, checkpoint $ck:literal; )*) => {
        #[derive(Debug, Clone, Default)]
        pub struct Store {
            /// Rows `0..n_owned` are this rank's particles, the rest ghosts.
            pub n_owned: usize,
            $( $(#[doc = $doc])* pub $field: $ty, )*
        }

        /// Every per-particle column of [`Store`], in dataset order.
        pub const COLUMNS: &[ColumnInfo] = &[ $( ColumnInfo {
            name: $name,
            unit: $unit,
            kind: Kind::$kind,
            migrates: $mig,
            ghost: Ghost::$ghost,
            checkpoint: $ck,
            get: |s: &Store| -> &dyn Column { &s.$field },
            get_mut: |s: &mut Store| -> &mut dyn Column { &mut s.$field },
        }, )* ];
    };
}

columns! {
    /// Global id, 0..count.
    id: Vec<u64> => "id", "", Id, migrates true, ghost Build, checkpoint true;
    radius: Vec<f64> => "radius", "m", Real, migrates true, ghost Build, checkpoint true;
    mass: Vec<f64> => "mass", "kg", Real, migrates true, ghost Build, checkpoint true;
    /// 1 / mass.
    inv_mass: Vec<f64> => "inv_mass", "1/kg", Real, migrates true, ghost Build, checkpoint false;
    /// 1 / I with I = 0.4 m R².
    inv_inertia: Vec<f64> => "inv_inertia", "1/(kg m^2)", Real, migrates true, ghost Build, checkpoint false;
    x: Vec<Vec3> => "position", "m", Real, migrates true, ghost Step, checkpoint true;
    v: Vec<Vec3> => "velocity", "m/s", Real, migrates true, ghost Step, checkpoint true;
    omega: Vec<Vec3> => "angular_velocity", "rad/s", Real, migrates true, ghost Step, checkpoint true;
    force: Vec<Vec3> => "force", "N", Real, migrates true, ghost No, checkpoint true;
    torque: Vec<Vec3> => "torque", "N m", Real, migrates true, ghost No, checkpoint true;
    /// dt·Σ c_k / m from the last force evaluation: the explicit damping stability number
    /// of this particle, used (lagged one step) to stabilise the dashpot.
    damp_rate: Vec<f64> => "damp_rate", "", Real, migrates true, ghost Step, checkpoint true;
    /// History of each particle–wall contact, N_WALLS × the contact law's history width.
    wall_history: Flat => "wall_history", "law", Real, migrates true, ghost No, checkpoint true;
    /// Species index (0, 1, ...) of each particle in a scene with species: one value per
    /// particle there, none (width 0, nothing stored, sent or written) without.
    species: Flat => "species", "", Real, migrates true, ghost Build, checkpoint true;
}

impl Store {
    /// An empty store whose wall history holds `history_width` values per wall.
    pub fn new(history_width: usize) -> Store {
        Store {
            wall_history: Flat::new(N_WALLS * history_width),
            ..Store::default()
        }
    }

    /// Give the store a species column (every particle of species 0 until set).
    pub fn with_species(mut self) -> Store {
        self.species = Flat {
            width: 1,
            data: vec![0.0; self.len()],
        };
        self
    }

    /// Whether the store holds species.
    pub fn has_species(&self) -> bool {
        self.species.width > 0
    }

    /// The species of row k (0 in a store without species).
    #[inline(always)]
    pub fn species_of(&self, k: usize) -> usize {
        if self.species.width == 0 {
            0
        } else {
            self.species.data[k] as usize
        }
    }

    pub fn len(&self) -> usize {
        self.id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// History values per wall.
    pub fn wall_history_width(&self) -> usize {
        self.wall_history.width / N_WALLS
    }

    /// Give every particle a zero wall history of `width` values per wall (a store made
    /// before the contact law was known).
    pub fn reset_wall_history(&mut self, width: usize) {
        self.wall_history = Flat {
            width: N_WALLS * width,
            data: vec![0.0; self.len() * N_WALLS * width],
        };
    }

    /// Append `n` rows of zeros to every column.
    pub fn grow(&mut self, n: usize) {
        for c in COLUMNS {
            (c.get_mut)(self).grow(n);
        }
    }

    /// Fill the derived columns of rows `lo..` from mass and radius.
    pub fn derive_from(&mut self, lo: usize) {
        for k in lo..self.len() {
            let (m, r) = (self.mass[k], self.radius[k]);
            self.inv_mass[k] = 1.0 / m;
            self.inv_inertia[k] = 1.0 / sphere_inertia(m, r);
        }
    }

    /// Append an owned particle at rest (call before any ghost is added).
    pub fn push_owned(&mut self, id: u64, radius: f64, mass: f64, x: Vec3) {
        assert_eq!(self.n_owned, self.len(), "owned particles come first");
        let k = self.len();
        self.grow(1);
        self.id[k] = id;
        self.radius[k] = radius;
        self.mass[k] = mass;
        self.x[k] = x;
        self.derive_from(k);
        self.n_owned += 1;
    }

    /// Drop all ghosts.
    pub fn truncate_ghosts(&mut self) {
        let n = self.n_owned;
        for c in COLUMNS {
            (c.get_mut)(self).truncate(n);
        }
    }

    /// Keep the owned particles with `keep[k]` (no ghosts may be attached).
    pub fn retain_owned(&mut self, keep: &[bool]) {
        assert_eq!(
            self.n_owned,
            self.len(),
            "retain before ghosts are attached"
        );
        for c in COLUMNS {
            (c.get_mut)(self).retain(keep);
        }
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
        for c in COLUMNS {
            (c.get_mut)(self).permute(&perm);
        }
    }

    /// f64 values per particle of the columns `pick` selects.
    pub fn row_width(&self, pick: impl Fn(&ColumnInfo) -> bool) -> usize {
        COLUMNS
            .iter()
            .filter(|c| pick(c))
            .map(|c| (c.get)(self).width())
            .sum()
    }

    /// The rows `rows` of the columns `pick` selects, column after column.
    pub fn pack(&self, rows: &[u32], pick: impl Fn(&ColumnInfo) -> bool, out: &mut Vec<f64>) {
        for c in COLUMNS.iter().filter(|c| pick(c)) {
            (c.get)(self).pack(rows, out);
        }
    }

    /// Overwrite `count` rows from `at` with what [`Store::pack`] produced for the same
    /// columns.
    pub fn unpack(
        &mut self,
        at: usize,
        count: usize,
        pick: impl Fn(&ColumnInfo) -> bool,
        values: &[f64],
    ) {
        let mut o = 0;
        for c in COLUMNS.iter().filter(|c| pick(c)) {
            let col = (c.get_mut)(self);
            let n = count * col.width();
            col.unpack(at, &values[o..o + n]);
            o += n;
        }
        debug_assert_eq!(o, values.len(), "a whole number of rows");
    }

    /// Append `count` rows from values packed by [`Store::pack`] (columns not picked are
    /// zero); returns where they start.
    pub fn append(
        &mut self,
        count: usize,
        pick: impl Fn(&ColumnInfo) -> bool,
        values: &[f64],
    ) -> usize {
        let at = self.len();
        self.grow(count);
        self.unpack(at, count, pick, values);
        at
    }

    /// Kinetic energy (translational + rotational) of the owned particles.
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.n_owned)
            .map(|k| {
                sphere_kinetic_energy(
                    self.mass[k],
                    self.radius[k],
                    self.v[k].norm_squared(),
                    self.omega[k].norm_squared(),
                )
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn store() -> Store {
        let mut s = Store::new(3).with_species();
        for id in [5u64, 2, 9] {
            s.push_owned(
                id,
                1e-5 * id as f64,
                1e-10 * id as f64,
                Vec3::new(id as f64, 0.0, 1.0),
            );
            let k = s.len() - 1;
            s.wall_history.row_mut(k)[4] = id as f64;
            s.species.data[k] = (id % 2) as f64;
        }
        s
    }

    #[test]
    fn every_column_has_one_row_per_particle() {
        let mut s = store();
        s.sort_owned_by_id();
        s.retain_owned(&[true, false, true]);
        for c in COLUMNS {
            assert_eq!((c.get)(&s).rows(), 2, "{}", c.name);
        }
        assert_eq!(s.id, vec![2, 9]);
        assert_eq!(s.wall_history.row(1)[4], 9.0);
        assert_eq!((s.species_of(0), s.species_of(1)), (0, 1));
        assert_eq!(s.inv_mass[1], 1.0 / 9e-10);
    }

    #[test]
    fn packed_rows_come_back_bit_for_bit() {
        let s = store();
        let mut buf = Vec::new();
        let all = |_: &ColumnInfo| true;
        s.pack(&[2, 0], all, &mut buf);
        assert_eq!(buf.len(), 2 * s.row_width(all));
        let mut t = Store::new(3).with_species();
        t.append(2, all, &buf);
        assert_eq!(t.id, vec![9, 5]);
        assert_eq!((t.species_of(0), t.species_of(1)), (1, 1));
        // Without species the column is nothing: no value per particle to send.
        assert_eq!(Store::new(3).row_width(all), s.row_width(all) - 1);
        assert_eq!(Store::new(3).species_of(0), 0);
        assert_eq!(t.x[0], s.x[2]);
        assert_eq!(t.wall_history.row(0), s.wall_history.row(2));
        assert_eq!(t.inv_inertia[1].to_bits(), s.inv_inertia[0].to_bits());
    }
}
