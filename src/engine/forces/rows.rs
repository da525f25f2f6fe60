//! The force loop's rows: what the contact law reads of each particle, declared once.
//!
//! `law_rows!` below lists every per-particle input of the law: the row it sits in, its
//! shape, the store column it is copied from, and whether it is `state` (the integrator
//! writes a newer value into the row than the store holds between steps, and
//! [`Rows::commit`] puts it back). The rows, their copy from the store, the commit and the
//! gather of LANES particles ([`Inputs`], one method per input returning its lanes) are
//! all generated from that list, so a new input is one line there beside its column in
//! `state::store`; the parts read it as a field of `physics::contact::Body` (one more
//! line in [`Inputs::body`]). The split into rows is for the caches: the reach scan
//! streams only [`HotX`].

use super::pairs::prefetch;
use crate::physics::contact::Body;
use crate::physics::{F4, LANES, V3};
use crate::state::Store;

macro_rules! law_rows {
    ($( $(#[doc = $rdoc:literal])* $row:ident in $vec:ident, align $align:literal {
        $( $(#[doc = $fdoc:literal])* $field:ident : $shape:ident = $column:ident $(, $state:ident)?; )*
    } )*) => {
        $(
            $(#[doc = $rdoc])*
            #[derive(Debug, Clone, Copy, Default)]
            #[repr(C, align($align))]
            pub(super) struct $row {
                $( $(#[doc = $fdoc])* pub(super) $field: law_rows!(@row $shape), )*
            }
        )*

        /// The rows of LANES particles, one lane each. Each input is gathered into lanes
        /// by its method, where the contact path reads it: gathered all at once, before
        /// the gap that decides the lever arm, the 10^6 bed's pouring ran 5% slower (the
        /// same cache misses; more of the inputs kept on the stack meanwhile).
        #[derive(Debug, Clone, Copy)]
        pub(super) struct Inputs<'a> {
            $( $vec: [&'a $row; LANES], )*
        }

        impl Inputs<'_> {
            $( $(
                $(#[doc = $fdoc])*
                #[inline(always)]
                pub(super) fn $field(&self) -> law_rows!(@lanes $shape) {
                    law_rows!(@gather $shape, self.$vec, $field)
                }
            )* )*
        }

        /// The rows of every particle held, one vector per row.
        #[derive(Debug, Clone, Default)]
        pub(super) struct Rows {
            $( pub(super) $vec: Vec<$row>, )*
        }

        impl Rows {
            /// How many particles have rows.
            fn len(&self) -> usize {
                [$( self.$vec.len() ),*].into_iter().min().unwrap_or(0)
            }

            fn truncate(&mut self, n: usize) {
                $( self.$vec.truncate(n); )*
            }

            fn resize(&mut self, n: usize) {
                $( self.$vec.resize(n, $row::default()); )*
            }

            /// Particle `k`'s rows as the store holds it, at `k` (`k` <= len).
            fn set_from(&mut self, store: &Store, k: usize) {
                let rows = ($( $row { $( $field: law_rows!(@from $shape, store.$column[k]), )* }, )*);
                let ($( $vec, )*) = rows;
                $( if k == self.$vec.len() { self.$vec.push($vec) } else { self.$vec[k] = $vec } )*
            }

            /// Put the state fields of particle `k`'s rows into the store.
            pub(super) fn commit(&self, store: &mut Store, k: usize) {
                $( $( $( law_rows!(@commit $state, store.$column[k], self.$vec[k].$field); )? )* )*
            }

            /// Ask for all of particle `k`'s rows.
            #[inline(always)]
            pub(super) fn prefetch(&self, k: usize) {
                $( prefetch(&self.$vec[k]); )*
            }

            /// The inputs of particles `idx`, one per lane.
            #[inline(always)]
            pub(super) fn gather(&self, idx: [usize; LANES]) -> Inputs<'_> {
                Inputs { $( $vec: idx.map(|k| &self.$vec[k]), )* }
            }
        }
    };
    (@row vector) => { [f64; 3] };
    (@row scalar) => { f64 };
    (@lanes vector) => { V3<F4> };
    (@lanes scalar) => { F4 };
    (@from vector, $v:expr) => { [$v[0], $v[1], $v[2]] };
    (@from scalar, $v:expr) => { $v };
    (@commit state, $to:expr, $v:expr) => { $to = $v.into() };
    (@gather vector, $rows:expr, $f:ident) => {
        V3::new(
            F4($rows.map(|r| r.$f[0])),
            F4($rows.map(|r| r.$f[1])),
            F4($rows.map(|r| r.$f[2])),
        )
    };
    (@gather scalar, $rows:expr, $f:ident) => { F4($rows.map(|r| r.$f)) };
}

law_rows! {
    /// A particle's position and radius as the pair passes read them: 32 bytes, two to a
    /// cache line, so that the reach scan streams little more than the position column.
    HotX in hot_x, align 32 {
        x: vector = x, state;
        radius: scalar = radius;
    }
    /// The rest of what the law reads of a particle, in one cache line: a pair's gathers
    /// touch two lines per particle (with [`HotX`]) instead of six columns of the store.
    HotV in hot_v, align 64 {
        v: vector = v, state;
        inv_mass: scalar = inv_mass;
        omega: vector = omega, state;
        /// The stability number dt·Σc/m of the last step.
        s: scalar = damp_rate, state;
    }
}

impl Rows {
    /// Rows for every particle held; those of the owned particles are kept as they are
    /// if `owned_fresh` (a half step wrote them, and the store may still hold the last
    /// full step).
    pub(super) fn load(&mut self, store: &Store, owned_fresh: bool) {
        let from = if owned_fresh && self.len() >= store.n_owned {
            store.n_owned
        } else {
            0
        };
        self.truncate(from);
        for k in from..store.len() {
            self.set_from(store, k);
        }
    }

    /// The owned particles' rows from the store (the rest kept).
    pub(super) fn load_owned(&mut self, store: &Store) {
        if self.len() < store.n_owned {
            self.resize(store.n_owned);
        }
        for k in 0..store.n_owned {
            self.set_from(store, k);
        }
    }
}

impl Inputs<'_> {
    /// The particle as the physics side reads it, with the lever arm of its contact.
    #[inline(always)]
    pub(super) fn body(&self, radius: F4, lever: F4) -> Body<F4> {
        Body {
            v: self.v(),
            omega: self.omega(),
            radius,
            lever,
            s: self.s(),
            inv_mass: self.inv_mass(),
        }
    }
}
