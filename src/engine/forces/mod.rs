//! The force loop: pairs, walls, gravity and rolling friction for every owned particle.
//!
//! Generic over the contact law (composed of its parts, `physics::law`), so each scene
//! runs a loop compiled for exactly the parts it uses; [`ForceKernel`] is that loop behind
//! one virtual call per step. Per-particle sums run in a fixed order
//! (pairs by ascending partner id, then walls x-, x+, y-, y+, z-, z+, then gravity, then
//! rolling friction), which makes the result independent of storage order and rank count.
//!
//! Dashpot stabilisation (docs/model.md): the explicit dashpot is stable while dt·λ < 2
//! for every eigenvalue λ of M⁻¹C (C the matrix of dashpot coefficients). Gershgorin's
//! theorem bounds dt·λ by 2·max_i s_i with s_i = dt Σ_k c_k / m_i. With `stabilise`, a
//! contact between i and j whose s* = max(s_i, s_j, dt c/m_i, dt c/m_j) exceeds 0.5 has
//! its dashpot scaled by 0.5 / s* (s from the previous step; the last two terms cover a
//! contact that is new or grew within the step), so dt·λ ≤ 1 however dense the bed: no
//! mode overshoots.
//! Contacts below the limit are integrated exactly as printed.
//!
//! A step runs three passes, each its own function so that each compiles to a tight
//! loop: [`pairs::in_reach`] picks the listed pairs within the law's reach,
//! [`pairs::evaluate`] runs the law on them LANES at a time and adds the results pair by
//! pair in list order, [`particles::evaluate`] adds walls, gravity and rolling friction
//! per owned particle (and there the integrator's second half kick, so that the step
//! reads the particles once fewer).

mod pairs;
mod particles;

use super::integrate::{self, Kick, Speeds};
use super::timers::{Lap, Timers};
use super::NeighborList;
use crate::physics::registry::{self, LawSpec, LawUser};
use crate::physics::{ContactLaw, PartContext, Vec3};
use crate::state::Store;
use pairs::PairConstants;

/// Settings of the force loop that are not part of the contact law.
#[derive(Debug, Clone, Copy)]
pub struct ForceParams {
    pub dt: f64,
    pub gravity: Vec3,
    pub walls: bool,
    pub box_size: Vec3,
    pub stabilise: bool,
    /// Lever arm R - δ/2 of the contact point (LIGGGHTS 3.8) instead of R.
    pub half_overlap_lever: bool,
    /// The neighbor skin: between list builds no particle moves more than half of it.
    pub skin: f64,
}

/// Counts and extremes from one force evaluation (owned particles).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ForceStats {
    /// Particle pairs touching (overlap > 0) with at least one owned particle whose id is
    /// the lower one, so that a pair is counted once over all ranks.
    pub contacts: u64,
    pub wall_contacts: u64,
    /// Largest explicit damping stability number dt·Σc/m.
    pub max_damp_number: f64,
    /// After the second half kick, if the evaluation made one.
    pub speeds: Speeds,
}

/// What the loop keeps between steps so that the hot path does not allocate: the pairs in
/// reach, per-pair constants, the particle rows and their sums, the wall contacts.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    /// Indices of the listed pairs within the law's reach this step: the first
    /// `n_active` entries.
    active: Vec<u32>,
    n_active: usize,
    /// Per listed pair: 1 if within reach at the last step that changed histories.
    was_near: Vec<u8>,
    /// `NeighborList::generation` of the list `was_near` follows.
    near_generation: u64,
    /// What does not change between list builds, per listed pair.
    pairs: PairConstants,
    /// The particles as the pair loop reads them, and what it adds to them.
    hot: Vec<pairs::Hot>,
    acc: Vec<pairs::Acc>,
    /// The `NeighborList::generation` for which [`first_half`] wrote the owned particles'
    /// rows of `hot` since the last evaluation (None: copy them from the store).
    rows_of: Option<u64>,
    /// Leading entries of `acc` known to be zero (the per-particle pass clears what it read).
    acc_clean: usize,
    /// Per owned particle, the stability number dt·Σc/m of an evaluation that must not
    /// change the state (the store's `damp_rate` takes it otherwise).
    damp_number: Vec<f64>,
    /// (particle, wall) contacts within the law's reach this step, and the step before.
    walls: Vec<(u32, u32)>,
    was_walls: Vec<(u32, u32)>,
    /// `NeighborList::generation` (the particle order) `walls` refers to.
    walls_generation: u64,
    /// The owned particles that can come within reach of a wall before the next list
    /// build, and the `NeighborList::generation` they were found for.
    wall_candidates: Vec<u32>,
    candidates_generation: u64,
}

/// Per-particle split of the forces, for the analysis of the final bed.
#[derive(Debug, Clone, Default)]
pub struct Breakdown {
    pub vdw: Vec<Vec3>,
    pub contact: Vec<Vec3>,
    /// Touching pairs whose lower id this rank owns (each pair once over all ranks):
    /// (id_lo, id_hi) and the magnitude of the normal contact force (N).
    pub pair_normal: Vec<((u64, u64), f64)>,
}

/// The integrator's first half step (kick and drift of the owned particles), writing each
/// particle's row for the next force evaluation as it goes: that evaluation then copies
/// only the ghosts' rows, unless a list build in between reordered the particles.
pub fn first_half(store: &mut Store, scratch: &mut Scratch, nl: &NeighborList, dt: f64) {
    let n = store.n_owned;
    if scratch.hot.len() < n {
        scratch.hot.resize(n, pairs::Hot::default());
    }
    integrate::first_half_into(store, dt, &mut scratch.hot, |row, d| {
        *row = pairs::Hot::new(d.x, d.radius, d.v, d.inv_mass, d.omega, d.damp_rate)
    });
    scratch.rows_of = Some(nl.generation);
}

/// Evaluate all forces and torques on the owned particles, then apply `kick` (the second
/// half step of the integrator) if given. With `breakdown`, the vdW and contact parts are
/// recorded per particle and nothing of the state is changed (no kick).
#[allow(clippy::too_many_arguments)]
pub fn compute<L: ContactLaw>(
    law: &L,
    p: &ForceParams,
    store: &mut Store,
    nl: &mut NeighborList,
    scratch: &mut Scratch,
    kick: Option<Kick>,
    mut breakdown: Option<&mut Breakdown>,
    timers: &mut Timers,
) -> ForceStats {
    assert!(
        kick.is_none() || breakdown.is_none(),
        "a frozen evaluation cannot kick"
    );
    let mut lap = Lap::start();
    let n = store.len();
    if let Some(b) = breakdown.as_deref_mut() {
        b.vdw = vec![Vec3::zeros(); n];
        b.contact = vec![Vec3::zeros(); n];
    }
    let frozen_history = breakdown.is_some();
    scratch.pairs.update(nl, store, law.gap_cutoff());
    pairs::in_reach::<L::History>(nl, store, scratch, frozen_history);
    lap.lap(&mut timers.pairs_reach);
    let mut stats = ForceStats::default();
    pairs::load_rows(store, scratch, nl.generation);
    pairs::evaluate(
        law,
        p,
        store,
        nl,
        scratch,
        breakdown.as_deref_mut(),
        &mut stats,
    );
    lap.lap(&mut timers.pairs_law);
    particles::evaluate(law, p, store, scratch, kick, breakdown, &mut stats, nl);
    lap.lap(&mut timers.particles);
    stats
}

/// Call `reset` on each contact of `candidates` that is not in `now` (both sorted): the
/// contacts that left the law's reach since `candidates` was taken. One merge pass.
fn for_each_ended<K: Ord + Copy>(
    candidates: impl IntoIterator<Item = K>,
    now: &[K],
    mut reset: impl FnMut(K),
) {
    let mut a = 0;
    for c in candidates {
        while a < now.len() && now[a] < c {
            a += 1;
        }
        if a == now.len() || now[a] != c {
            reset(c);
        }
    }
}

/// The force loop of one contact law, behind one virtual call per evaluation.
pub trait ForceKernel: Send + Sync {
    /// [`compute`] with this kernel's law.
    #[allow(clippy::too_many_arguments)]
    fn compute(
        &self,
        p: &ForceParams,
        store: &mut Store,
        nl: &mut NeighborList,
        scratch: &mut Scratch,
        kick: Option<Kick>,
        breakdown: Option<&mut Breakdown>,
        timers: &mut Timers,
    ) -> ForceStats;
}

struct Kernel<L>(L);

impl<L: ContactLaw> ForceKernel for Kernel<L> {
    fn compute(
        &self,
        p: &ForceParams,
        store: &mut Store,
        nl: &mut NeighborList,
        scratch: &mut Scratch,
        kick: Option<Kick>,
        breakdown: Option<&mut Breakdown>,
        timers: &mut Timers,
    ) -> ForceStats {
        compute::<L>(&self.0, p, store, nl, scratch, kick, breakdown, timers)
    }
}

impl LawUser for Kernel<()> {
    type Output = Box<dyn ForceKernel>;
    fn make<L: ContactLaw>(law: L) -> Box<dyn ForceKernel> {
        Box::new(Kernel(law))
    }
}

/// The force loop compiled for the parts of `spec`.
pub fn kernel(spec: &LawSpec, c: &PartContext) -> Box<dyn ForceKernel> {
    registry::build::<Kernel<()>>(spec, c)
}
