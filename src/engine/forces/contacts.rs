//! One contact path for pairs and walls: the law on a chunk of LANES gathered contacts,
//! their histories loaded and saved, and each particle's share ([`Share`], formed on the
//! physics side) added to its sums. Pairs and walls differ only in how they are gathered
//! (pairs.rs, particles.rs) and in what they count.

use super::pick::{self, Pick};
use super::sums::Sums;
use crate::physics::contact::{Arm, Share};
use crate::physics::{ContactLaw, Dashpot, Forces, Geom, History, F4, LANES, V3};

/// A chunk of gathered contacts: their geometry, their dashpot, and where their force acts
/// on particle i and, for pairs, on the partner j (None: walls). Only what the law and the
/// shares read is kept: the particles' velocities are in `g.v_rel` and the dashpot.
pub(super) struct Chunk {
    pub g: Geom<F4>,
    pub i: Arm<F4>,
    pub j: Option<Arm<F4>>,
    pub dashpot: Dashpot<F4>,
}

/// Where a chunk's contacts are: how many of its lanes are real (a short last chunk
/// repeats its last contact in the spare lanes, whose results are dropped), the index of
/// each one's history (its values at index × the law's width), and the particles whose
/// sums they add to (j for pairs only). References to the caller's arrays: copies of
/// them cost a dozen stores a chunk.
pub(super) struct Slots<'a> {
    pub real: usize,
    pub history: &'a [usize; LANES],
    pub i: &'a [usize; LANES],
    pub j: &'a [usize; LANES],
    /// Each lane's kind (its species pair, or its species with the walls; zeros without
    /// species), which picks its law ([`super::pick`]).
    pub kind: &'a [usize; LANES],
}

/// The law on `c`: histories from and (unless `frozen`) back to `history`, each real
/// lane's shares into `sums`, i's before j's, lane by lane (the order every particle adds
/// its contacts in), then `after(lane, forces)` for the caller's counts and breakdown (a
/// callback rather than a returned value: the forces of four lanes are 60 numbers, which
/// a return copied every chunk).
#[inline(always)]
pub(super) fn evaluate<L: ContactLaw, P: Pick<L>>(
    pick: P,
    c: &Chunk,
    at: &Slots,
    (history, frozen): (&mut [f64], bool),
    sums: &mut Sums,
    mut after: impl FnMut(usize, &Forces<F4>),
) {
    let hw = L::History::WIDTH;
    // At most LANES, said so that the lane indices below need no bounds checks.
    let real = at.real.min(LANES);
    let mut h = if hw > 0 {
        L::History::lanes(
            at.history
                .map(|k| L::History::load(&history[k * hw..(k + 1) * hw])),
        )
    } else {
        L::History::zero()
    };
    let pair = c.j.is_some();
    let cf = if P::MANY {
        pick::lanes(pick, pair, at.kind, &c.g, &mut h, &c.dashpot)
    } else if pair {
        pick.any().pair_lanes(&c.g, &mut h, &c.dashpot)
    } else {
        pick.any().wall_lanes(&c.g, &mut h, &c.dashpot)
    };
    if hw > 0 && !frozen {
        for (l, &k) in at.history[..real].iter().enumerate() {
            L::History::lane(&h, l).save(&mut history[k * hw..(k + 1) * hw]);
        }
    }
    let (share_i, share_j) = cf.shares(&c.g.n, &c.i, c.j.as_ref());
    let (share_i, share_j) = match pick::roll_weights(pick, pair, at.kind) {
        // Kinds of their own μ_r: each contact's load weighted by it (the roller's μ_r
        // is 1).
        Some(w) if P::MANY && L::ROLLING => weighted(share_i, share_j, w),
        _ => (share_i, share_j),
    };
    for l in 0..real {
        let f = share_i.force.lane(l);
        sums.add(at.i[l], &line::<L>([f.x, f.y, f.z], &share_i, l));
        if let Some(s) = &share_j {
            // j's force is i's negated (Share::force), taken from i's lane: the negated
            // vector would be one more to keep and read back.
            sums.add(at.j[l], &line::<L>([-f.x, -f.y, -f.z], s, l));
        }
        after(l, &cf);
    }
}

/// The shares with their rolling loads weighted by `w`.
#[inline(always)]
fn weighted(mut i: Share<F4>, mut j: Option<Share<F4>>, w: F4) -> (Share<F4>, Option<Share<F4>>) {
    i.rolling_load = i.rolling_load * w;
    if let Some(s) = j.as_mut() {
        s.rolling_load = s.rolling_load * w;
    }
    (i, j)
}

/// Lane `l` of a share as the sums add it, with its force `f` (that lane of the share's
/// force, or for j the negation of i's): force, dashpot coefficient, torque, rolling load.
/// A law without a tangential part or rolling friction adds zeros there (not the -0.0 a
/// negated zero torque would be).
#[inline(always)]
fn line<L: ContactLaw>(f: [f64; 3], s: &Share<F4>, l: usize) -> [f64; 8] {
    let t = if L::TANGENTIAL {
        s.torque.lane(l)
    } else {
        V3::zeros()
    };
    let roll = if L::ROLLING { s.rolling_load.0[l] } else { 0.0 };
    [f[0], f[1], f[2], s.damping.0[l], t.x, t.y, t.z, roll]
}

/// What the pairs and walls add to a particle, in one cache line: force, dashpot coefficient,
/// torque, rolling load. Subtractions are kept as additions of the negated value (the
/// same IEEE result), so that a pair's share is one vector addition per particle
/// ([`super::sums::Sums::add`]).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(super) struct Acc(pub(super) [f64; 8]);

impl Acc {
    /// Force, dashpot coefficient, torque and rolling load of a particle's sums.
    #[inline(always)]
    pub(super) fn force(&self) -> crate::physics::Vec3 {
        crate::physics::Vec3::new(self.0[0], self.0[1], self.0[2])
    }
    #[inline(always)]
    pub(super) fn damping(&self) -> f64 {
        self.0[3]
    }
    #[inline(always)]
    pub(super) fn torque(&self) -> crate::physics::Vec3 {
        crate::physics::Vec3::new(self.0[4], self.0[5], self.0[6])
    }
    #[inline(always)]
    pub(super) fn rolling_load(&self) -> f64 {
        self.0[7]
    }
}
