//! Which law a contact takes: the one law of a scene without species ([`One`]), or the
//! law of the contact's pair of species, or of its species with the walls ([`Many`]).
//!
//! The loops are generic over the choice, so a scene without species runs the loop it
//! always ran (`One` is the law itself, and every species lookup compiles away). With
//! species, a chunk of LANES contacts whose kinds agree runs that kind's law once; a
//! mixed chunk runs the law of each kind it holds on all lanes and keeps each lane's own
//! result (a bitwise select), so that every contact gets exactly the bits its own law
//! gives, in the same order of sums as without species.

use crate::physics::lanes::M4;
use crate::physics::{ContactLaw, Dashpot, Forces, Geom, History, Lanes, Real, F4, LANES, V3};

/// How the force loop finds a contact's law and rolling-friction weight.
pub(super) trait Pick<L: ContactLaw>: Copy {
    /// Whether contacts have kinds (species pairs) at all.
    const MANY: bool;
    /// Any of the laws: they share their parts, so their reach and history width.
    fn any(&self) -> &L;
    /// The law a particle's rolling friction is formed with from its summed load.
    fn roller(&self) -> &L;
    /// Pair contacts have a kind per species pair: the count of species (0 without).
    fn species(&self) -> usize;
    /// The law of contacts of kind `k` (a pair of species, or a species with the walls).
    fn law(&self, pair: bool, k: usize) -> &L;
    /// Per-kind factors on the rolling load (μ_r of the kind), None: the roller's μ_r
    /// serves every contact.
    fn roll_weight(&self, pair: bool, k: usize) -> Option<f64>;
}

/// The scene's one law. Passed by value (a pointer in a register, as the law itself was
/// before species): behind a reference every coefficient the loop reads took a second
/// load, 2% more instructions in the present model's pair loop (callgrind).
pub(super) struct One<'a, L>(pub &'a L);

impl<L> Clone for One<'_, L> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<L> Copy for One<'_, L> {}

impl<L: ContactLaw> Pick<L> for One<'_, L> {
    const MANY: bool = false;
    #[inline(always)]
    fn any(&self) -> &L {
        self.0
    }
    #[inline(always)]
    fn roller(&self) -> &L {
        self.0
    }
    #[inline(always)]
    fn species(&self) -> usize {
        0
    }
    #[inline(always)]
    fn law(&self, _: bool, _: usize) -> &L {
        self.0
    }
    #[inline(always)]
    fn roll_weight(&self, _: bool, _: usize) -> Option<f64> {
        None
    }
}

/// The laws of a scene with species: one per pair of species (`config::species`'s
/// numbering) and one per species with the walls.
pub(super) struct Many<'a, L> {
    pub pairs: &'a [L],
    pub walls: &'a [L],
    pub species: usize,
    /// With μ_r differing between kinds: a law of μ_r = 1 and each kind's μ_r.
    pub weighted: Option<(&'a L, &'a [f64], &'a [f64])>,
}

impl<L> Clone for Many<'_, L> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<L> Copy for Many<'_, L> {}

impl<L: ContactLaw> Pick<L> for Many<'_, L> {
    const MANY: bool = true;
    fn any(&self) -> &L {
        &self.pairs[0]
    }
    fn roller(&self) -> &L {
        match self.weighted {
            Some((unit, _, _)) => unit,
            None => &self.pairs[0],
        }
    }
    fn species(&self) -> usize {
        self.species
    }
    #[inline(always)]
    fn law(&self, pair: bool, k: usize) -> &L {
        if pair {
            &self.pairs[k]
        } else {
            &self.walls[k]
        }
    }
    #[inline(always)]
    fn roll_weight(&self, pair: bool, k: usize) -> Option<f64> {
        self.weighted
            .map(|(_, p, w)| if pair { p[k] } else { w[k] })
    }
}

/// The law of each lane's kind on a chunk: once if the kinds agree (always without
/// species), else each kind's law on all lanes, each lane keeping its own kind's forces
/// and history.
#[inline(always)]
pub(super) fn lanes<L: ContactLaw, P: Pick<L>>(
    pick: P,
    pair: bool,
    kinds: &[usize; LANES],
    g: &Geom<F4>,
    h: &mut Lanes<L::History, F4>,
    dashpot: &Dashpot<F4>,
) -> Forces<F4> {
    let run = |law: &L, h: &mut Lanes<L::History, F4>| {
        if pair {
            law.pair_lanes(g, h, dashpot)
        } else {
            law.wall_lanes(g, h, dashpot)
        }
    };
    if !P::MANY {
        return run(pick.law(pair, 0), h);
    }
    // One call site of the law in the loop (a second one for the common case of agreeing
    // kinds compiled every law twice more: build time, not run time).
    let same = kinds.iter().all(|&k| k == kinds[0]);
    let start = *h;
    let mut out = Forces::zero();
    let mut kept = start;
    for l in 0..LANES {
        let k = kinds[l];
        if kinds[..l].contains(&k) {
            continue;
        }
        let mut hk = start;
        let f = run(pick.law(pair, k), &mut hk);
        if same {
            *h = hk;
            return f;
        }
        let m = M4(std::array::from_fn(|q| {
            if kinds[q] == k {
                u64::MAX
            } else {
                0
            }
        }));
        out = Forces {
            normal: V3::select(m, f.normal, out.normal),
            tangential: V3::select(m, f.tangential, out.tangential),
            vdw: V3::select(m, f.vdw, out.vdw),
            normal_mag: <F4 as Real>::select(m, f.normal_mag, out.normal_mag),
            damping: <F4 as Real>::select(m, f.damping, out.damping),
        };
        kept = L::History::select::<F4>(m, hk, kept);
    }
    *h = kept;
    out
}

/// Each lane's rolling-friction weight, if the kinds have their own μ_r.
#[inline(always)]
pub(super) fn roll_weights<L: ContactLaw, P: Pick<L>>(
    pick: P,
    pair: bool,
    kinds: &[usize; LANES],
) -> Option<F4> {
    if !P::MANY {
        return None;
    }
    pick.roll_weight(pair, kinds[0])?;
    Some(F4(kinds.map(|k| pick.roll_weight(pair, k).unwrap_or(1.0))))
}
