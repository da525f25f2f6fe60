//! Where the step loop's wall-clock time goes, per phase (as LAMMPS' timing breakdown):
//! the three passes of the force loop, integration, neighbor-list builds (with migration
//! and ghost creation) and per-step communication (ghost updates, reductions). A
//! performance figure only: nothing in a run depends on it.

use serde::Serialize;
use std::time::Instant;

/// Seconds spent in each phase of the step loop on this rank.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Timers {
    /// Picking the listed pairs within the law's reach.
    pub pairs_reach: f64,
    /// The contact law on the pairs in reach, and adding their forces.
    pub pairs_law: f64,
    /// Walls, gravity and rolling friction per particle.
    pub particles: f64,
    /// The two half steps of velocity Verlet.
    pub integrate: f64,
    /// Neighbor-list builds, with migration, load balancing and ghost creation.
    pub neighbor: f64,
    /// Ghost updates and the per-step reductions.
    pub communication: f64,
}

impl Timers {
    /// The phases as (name, seconds), in the order above.
    pub fn phases(&self) -> [(&'static str, f64); 6] {
        [
            ("pairs_reach", self.pairs_reach),
            ("pairs_law", self.pairs_law),
            ("particles", self.particles),
            ("integrate", self.integrate),
            ("neighbor", self.neighbor),
            ("communication", self.communication),
        ]
    }

    /// From (name, seconds) pairs in the order of [`Timers::phases`].
    pub fn from_phases(v: [f64; 6]) -> Timers {
        Timers {
            pairs_reach: v[0],
            pairs_law: v[1],
            particles: v[2],
            integrate: v[3],
            neighbor: v[4],
            communication: v[5],
        }
    }
}

/// A stopwatch that charges the time since its last lap to a phase.
pub struct Lap(Instant);

impl Lap {
    pub fn start() -> Lap {
        Lap(Instant::now())
    }

    /// Add the time since the last lap (or the start) to `phase`.
    #[inline]
    pub fn lap(&mut self, phase: &mut f64) {
        let now = Instant::now();
        *phase += (now - self.0).as_secs_f64();
        self.0 = now;
    }
}
