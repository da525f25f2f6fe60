//! The engine: particle store, neighbor search, integrator and the step loop.
//!
//! The engine owns the loops and the state; it calls the contact laws of `physics` and
//! asks `parallel` for every global decision (rebuild, stop, reductions), so the same
//! code runs on one rank and on many.

pub mod forces;
pub mod init;
pub mod integrate;
pub mod neighbor;
pub mod rng;
pub mod store;

pub use neighbor::NeighborList;
pub use store::Store;

use crate::config::scene::{DampingIntegration, Model, Scene};
use crate::error::{Error, Result};
use crate::parallel::decomp::Slabs;
use crate::parallel::exchange::{self, GhostPlan};
use crate::parallel::Comm;
use crate::physics::hertz_history::HertzHistory;
use crate::physics::present::Present;
use crate::physics::{ContactLaw, Vec3};
use forces::{Breakdown, ForceParams, ForceStats};

/// Something generic over the contact law: the scene picks the law, the visitor gets a
/// loop compiled for it (a `match` on the model name, as in lumol's pair registry).
pub trait LawVisitor {
    type Output;
    fn visit<L: ContactLaw, const ROLL: bool>(self, law: &L) -> Self::Output;
}

/// Call `v` with the contact law of `scene`, monomorphised for its switched-on components.
pub fn with_law<V: LawVisitor>(scene: &Scene, v: V) -> V::Output {
    let c = scene.components;
    let m = &scene.material;
    let (h_min, h_cut, dt, damp, clip) = (
        scene.vdw_h_min,
        scene.vdw_cutoff,
        scene.dt,
        c.normal_damping,
        c.clip_normal,
    );
    match (scene.model, c.tangential, c.vdw, c.rolling) {
        (Model::HertzHistory, true, _, _) => {
            v.visit::<_, false>(&HertzHistory::<true>::new(m, damp, clip, dt))
        }
        (Model::HertzHistory, false, _, _) => {
            v.visit::<_, false>(&HertzHistory::<false>::new(m, damp, clip, dt))
        }
        (Model::Present, true, true, true) => {
            v.visit::<_, true>(&Present::<true, true>::new(m, damp, clip, h_min, h_cut, dt))
        }
        (Model::Present, true, true, false) => {
            v.visit::<_, false>(&Present::<true, true>::new(m, damp, clip, h_min, h_cut, dt))
        }
        (Model::Present, true, false, true) => v.visit::<_, true>(&Present::<true, false>::new(
            m, damp, clip, h_min, h_cut, dt,
        )),
        (Model::Present, true, false, false) => v.visit::<_, false>(&Present::<true, false>::new(
            m, damp, clip, h_min, h_cut, dt,
        )),
        (Model::Present, false, true, true) => v.visit::<_, true>(&Present::<false, true>::new(
            m, damp, clip, h_min, h_cut, dt,
        )),
        (Model::Present, false, true, false) => v.visit::<_, false>(&Present::<false, true>::new(
            m, damp, clip, h_min, h_cut, dt,
        )),
        (Model::Present, false, false, true) => v.visit::<_, true>(&Present::<false, false>::new(
            m, damp, clip, h_min, h_cut, dt,
        )),
        (Model::Present, false, false, false) => v.visit::<_, false>(
            &Present::<false, false>::new(m, damp, clip, h_min, h_cut, dt),
        ),
    }
}

/// Static-equilibrium detector: at most `moving_fraction` of the particles faster than
/// `max_speed`, for `hold_steps` consecutive steps, after `min_time`. A fraction rather
/// than all particles, because a few surface spheres roll on for a long time under a
/// rolling friction of 2e-3 while the bed is static. Decided from an exact integer count,
/// so every rank count takes the same decision at the same step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Equilibrium {
    pub calm_steps: u64,
    pub reached_at: Option<u64>,
}

/// Load balance over the run (performance only: the result does not depend on it).
#[derive(Debug, Clone, Copy, Default)]
pub struct Balance {
    pub rebalances: u64,
    pub migrations: u64,
    /// Per-rank particle count max/mean - 1, after each rebuild.
    pub imbalance_max: f64,
    pub imbalance_sum: f64,
    pub samples: u64,
    pub imbalance_last: f64,
}

/// What the run measured along the way.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunTotals {
    pub rebuilds: u64,
    pub max_damp_number: f64,
    pub last: ForceStats,
    pub max_speed: f64,
    /// Particles faster than `equilibrium.max_speed` after the last step.
    pub moving: u64,
}

/// This rank's share of the totals, reduced over ranks only for reports.
#[derive(Debug, Clone, Copy, Default)]
struct LocalTotals {
    vmax2: f64,
    moving: u64,
    damp_max: f64,
}

/// A scene in progress on this rank.
pub struct Simulation {
    pub scene: Scene,
    pub store: Store,
    pub nlist: NeighborList,
    pub step: u64,
    pub time: f64,
    pub equilibrium: Equilibrium,
    pub totals: RunTotals,
    pub slabs: Slabs,
    pub balance: Balance,
    /// Steps between reductions of the reported totals (max speed, moving particles).
    pub report_every: u64,
    local: LocalTotals,
    ghosts: GhostPlan,
    scratch: forces::Scratch,
    /// Pair histories to merge at the next list build (from a checkpoint).
    pending_history: Vec<((u64, u64), Vec3)>,
    /// Forces and torques of the current state are known (restored), do not recompute.
    restored: bool,
    /// Set from a signal handler; checked (collectively) once a step.
    pub stop_flag: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// The last `run` ended early because of `stop_flag`.
    pub interrupted: bool,
    warned_damping: bool,
}

impl Simulation {
    /// The initial state: sizes and positions from the seed, all at rest. Every rank
    /// generates the same global state and keeps the particles of its slab.
    pub fn new(scene: Scene, comm: &Comm) -> Result<Simulation> {
        let (radii, pos): (Vec<f64>, Vec<Vec3>) = if scene.explicit.is_empty() {
            let d = init::diameters(
                scene.distribution,
                scene.mean_diameter,
                scene.count,
                scene.seed,
            );
            let radii: Vec<f64> = d.iter().map(|x| 0.5 * x).collect();
            let pos = init::place(&radii, scene.box_size, scene.seed)?;
            (radii, pos)
        } else {
            let e = &scene.explicit;
            let pos = e.iter().map(|r| Vec3::new(r[1], r[2], r[3])).collect();
            (e.iter().map(|r| 0.5 * r[0]).collect(), pos)
        };
        let axis = scene.slab_axis;
        let slabs = Slabs::uniform(axis, scene.box_size[axis], comm.size as usize);
        let mut store = Store::default();
        for (i, (r, x)) in radii.iter().zip(&pos).enumerate() {
            if slabs.owner(x[axis]) == comm.rank as usize {
                store.push_owned(i as u64, *r, scene.material.mass(*r), *x);
                if let Some(row) = scene.explicit.get(i) {
                    let k = store.n_owned - 1;
                    store.v[k] = Vec3::new(row[4], row[5], row[6]);
                    store.omega[k] = Vec3::new(row[7], row[8], row[9]);
                }
            }
        }
        let mut sim = Simulation::from_store(scene, store);
        sim.slabs = slabs;
        Ok(sim)
    }

    /// Continue from a checkpoint: this rank keeps the particles of its slab (the saved
    /// boundaries on the same rank count, equal slabs otherwise; the first rebuild
    /// rebalances) and the pair histories they take part in.
    pub fn restore(scene: Scene, comm: &Comm, ck: crate::io::checkpoint::Loaded) -> Simulation {
        let h = ck.header;
        let axis = h.slab_axis as usize;
        let p = comm.size as usize;
        let slabs = if h.slab_bounds.len() == p + 1 {
            Slabs {
                axis,
                length: scene.box_size[axis],
                bounds: h.slab_bounds.clone(),
            }
        } else {
            Slabs::uniform(axis, scene.box_size[axis], p)
        };
        let all = ck.store;
        let keep: Vec<bool> = all
            .x
            .iter()
            .map(|x| slabs.owner(x[axis]) == comm.rank as usize)
            .collect();
        let mut store = all;
        store.retain_owned(&keep);
        store.sort_owned_by_id();
        let owned = store.id.clone();
        let mine = |id: &u64| owned.binary_search(id).is_ok();
        let pending = ck
            .pairs
            .into_iter()
            .filter(|(k, _)| mine(&k.0) || mine(&k.1))
            .collect();
        let mut sim = Simulation::from_store(scene, store);
        sim.slabs = slabs;
        sim.step = h.step;
        sim.time = h.time;
        sim.equilibrium = h.equilibrium;
        sim.totals.rebuilds = h.counters[0];
        sim.balance.migrations = h.counters[1];
        sim.balance.rebalances = h.counters[2];
        sim.totals.max_damp_number = h.max_damp_number;
        sim.local.damp_max = h.max_damp_number;
        sim.pending_history = pending;
        sim.restored = true;
        sim
    }

    /// A simulation of the particles in `store` (owned by this rank, for one rank or for a
    /// test), with equal slabs until the first rebuild balances them.
    pub fn from_store(scene: Scene, store: Store) -> Simulation {
        let axis = scene.slab_axis;
        let slabs = Slabs::uniform(axis, scene.box_size[axis], 1);
        Simulation {
            slabs,
            balance: Balance::default(),
            report_every: 1,
            local: LocalTotals::default(),
            ghosts: GhostPlan::default(),
            scratch: forces::Scratch::default(),
            pending_history: Vec::new(),
            restored: false,
            stop_flag: None,
            interrupted: false,
            scene,
            store,
            nlist: NeighborList::default(),
            step: 0,
            time: 0.0,
            equilibrium: Equilibrium::default(),
            totals: RunTotals::default(),
            warned_damping: false,
        }
    }

    pub fn force_params(&self) -> ForceParams {
        let s = &self.scene;
        ForceParams {
            dt: s.dt,
            gravity: if s.components.gravity {
                s.gravity
            } else {
                Vec3::zeros()
            },
            walls: s.components.walls,
            box_size: s.box_size,
            mu_r: s.material.mu_r,
            stabilise: s.damping == DampingIntegration::Stabilised,
            half_overlap_lever: s.half_overlap_lever,
        }
    }

    fn reach(&self) -> f64 {
        self.scene.vdw_cutoff + self.scene.skin
    }

    /// Neighbor list rebuild, with what belongs to it: the checks for finite positions and
    /// lost particles, migration, load balancing, ghosts.
    fn rebuild(&mut self, comm: &Comm) -> Result<()> {
        self.store.truncate_ghosts();
        let b = self.scene.box_size;
        let lost = self.store.x[..self.store.n_owned]
            .iter()
            .zip(&self.store.id)
            .zip(&self.store.radius)
            .find(|((x, _), r)| {
                !(0..3).all(|k| x[k].is_finite() && x[k] > -**r && x[k] < b[k] + **r)
            })
            .map(|((x, id), _)| (*id, *x));
        if comm.any(lost.is_some()) {
            let msg = match lost {
                Some((id, x)) => format!(
                    "step {}: particle {id} left the box at ({:.4e}, {:.4e}, {:.4e}) m; the run is unstable (try a smaller run.dt)",
                    self.step, x.x, x.y, x.z
                ),
                None => format!("step {}: a particle left the box on another rank", self.step),
            };
            return Err(Error::run(msg));
        }
        let p = comm.size as usize;
        if self.slabs.ranks() != p {
            self.slabs = Slabs::uniform(self.slabs.axis, self.slabs.length, p);
        }
        let mut carried = std::mem::take(&mut self.pending_history);
        let (arrived, moved) = exchange::migrate(
            comm,
            &self.slabs,
            &mut self.store,
            &self.nlist.keys,
            &self.nlist.history,
        );
        carried.extend(arrived);
        self.balance.migrations += comm.sum_u64(moved);
        let mut imbalance = Slabs::imbalance(&Slabs::counts(comm, &self.store));
        if imbalance > self.scene.rebalance_tolerance {
            self.slabs = self.slabs.balanced(comm, &self.store);
            // Histories that arrived a moment ago may have to move on with their particle.
            let mut known: Vec<((u64, u64), Vec3)> = self
                .nlist
                .keys
                .iter()
                .cloned()
                .zip(self.nlist.history.iter().cloned())
                .collect();
            known.extend(carried.iter().cloned());
            known.sort_by_key(|e| e.0);
            known.dedup_by_key(|e| e.0);
            let (k, h): (Vec<_>, Vec<_>) = known.into_iter().unzip();
            let (more, moved) = exchange::migrate(comm, &self.slabs, &mut self.store, &k, &h);
            carried.extend(more);
            self.balance.migrations += comm.sum_u64(moved);
            self.balance.rebalances += 1;
            imbalance = Slabs::imbalance(&Slabs::counts(comm, &self.store));
        }
        let b = &mut self.balance;
        b.imbalance_last = imbalance;
        b.imbalance_max = b.imbalance_max.max(imbalance);
        b.imbalance_sum += imbalance;
        b.samples += 1;
        self.store.sort_owned_by_id();
        self.ghosts =
            exchange::build_ghosts(comm, &self.slabs, &mut self.store, self.scene.ghost_width());
        let reach = self.reach();
        self.nlist.build(
            &self.store,
            Vec3::zeros(),
            self.scene.box_size,
            reach,
            &mut carried,
        );
        self.totals.rebuilds += 1;
        Ok(())
    }

    /// Advance `n` steps (or until equilibrium, if the scene stops there); `on_step` is
    /// called after each step with the simulation (for progress output).
    pub fn run(&mut self, comm: &Comm, n: u64, mut on_step: impl FnMut(&Simulation)) -> Result<()> {
        struct Loop<'a, F: FnMut(&Simulation)> {
            sim: &'a mut Simulation,
            comm: &'a Comm,
            n: u64,
            on_step: &'a mut F,
        }
        impl<F: FnMut(&Simulation)> LawVisitor for Loop<'_, F> {
            type Output = Result<()>;
            fn visit<L: ContactLaw, const ROLL: bool>(self, law: &L) -> Result<()> {
                self.sim
                    .run_with::<L, ROLL>(law, self.comm, self.n, self.on_step)
            }
        }
        let scene = self.scene.clone();
        with_law(
            &scene,
            Loop {
                sim: self,
                comm,
                n,
                on_step: &mut on_step,
            },
        )
    }

    fn run_with<L: ContactLaw, const ROLL: bool>(
        &mut self,
        law: &L,
        comm: &Comm,
        n: u64,
        on_step: &mut impl FnMut(&Simulation),
    ) -> Result<()> {
        let p = self.force_params();
        let dt = self.scene.dt;
        let skin = self.scene.skin;
        if self.nlist.builds == 0 {
            self.rebuild(comm)?;
            if !self.restored {
                self.totals.last = forces::compute::<L, ROLL>(
                    law,
                    &p,
                    &mut self.store,
                    &mut self.nlist,
                    &mut self.scratch,
                    None,
                );
            }
        }
        self.interrupted = false;
        for k in 0..n {
            if self.equilibrium.reached_at.is_some() && self.scene.stop_at_equilibrium {
                break;
            }
            integrate::first_half(&mut self.store, dt);
            // One reduction carries both the rebuild decision and a pending signal.
            let signal = self
                .stop_flag
                .as_ref()
                .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed));
            let local =
                self.nlist.local_needs_rebuild(&self.store, skin) as u8 | (signal as u8) << 1;
            let flags = comm.or_bits(local);
            self.interrupted = flags & 2 != 0;
            if flags & 1 != 0 {
                self.rebuild(comm)?;
            } else {
                exchange::update_ghosts(comm, &self.ghosts, &mut self.store);
            }
            let fs = forces::compute::<L, ROLL>(
                law,
                &p,
                &mut self.store,
                &mut self.nlist,
                &mut self.scratch,
                None,
            );
            let (vmax2, moving) =
                integrate::second_half(&mut self.store, dt, self.scene.eq_max_speed);
            self.step += 1;
            self.time = self.step as f64 * dt;
            // Only what a decision needs is reduced every step (communication is the cost
            // of a step on many ranks); the rest is kept locally and reduced for reports.
            self.local = LocalTotals {
                vmax2,
                moving,
                damp_max: self.local.damp_max.max(fs.max_damp_number),
            };
            self.totals.last = fs;
            if self.scene.damping == DampingIntegration::Explicit {
                self.check_damping(comm.max(fs.max_damp_number))?;
            }
            if self.equilibrium.reached_at.is_none() && self.time >= self.scene.eq_min_time {
                let moving = comm.sum_u64(moving);
                self.update_equilibrium(moving);
            }
            let done = self.equilibrium.reached_at.is_some() && self.scene.stop_at_equilibrium;
            // Also on the last step of this call: on_step may report the run's last step,
            // which must show the totals stats.json will hold.
            if self.step % self.report_every.max(1) == 0 || done || k + 1 == n {
                self.reduce_totals(comm)?;
            }
            on_step(self);
            if self.interrupted {
                break;
            }
        }
        // A state that turned non-finite in the last steps (between rebuilds) is an error.
        self.reduce_totals(comm)
    }

    /// Global totals from the local ones (collective): max speed, moving particles, the
    /// largest damping number; fails if the state is no longer finite.
    pub fn reduce_totals(&mut self, comm: &Comm) -> Result<()> {
        self.totals.max_speed = comm.max(self.local.vmax2).sqrt();
        self.totals.moving = comm.sum_u64(self.local.moving);
        self.totals.max_damp_number = comm.max(self.local.damp_max);
        if !self.totals.max_speed.is_finite() {
            return Err(Error::run(format!(
                "step {}: non-finite velocity; the run is unstable (try a smaller run.dt)",
                self.step
            )));
        }
        Ok(())
    }

    fn check_damping(&mut self, number: f64) -> Result<()> {
        if self.scene.damping != DampingIntegration::Explicit {
            return Ok(());
        }
        if number >= 2.0 {
            return Err(Error::run(format!(
                "step {}: explicit dashpot stability number dt·Σc/m = {number:.3} reached 2, beyond the stable limit of any contact; the run would blow up. Use contact.damping_integration = \"stabilised\" or a smaller run.dt",
                self.step
            )));
        }
        if number > 1.0 && !self.warned_damping {
            self.warned_damping = true;
            log::warn!(
                "step {}: explicit dashpot stability number dt·Σc/m = {number:.3} exceeds 1: stability is no longer guaranteed (limit between 1 and 2 depending on the mode); contact.damping_integration = \"stabilised\" removes the limit",
                self.step
            );
        }
        Ok(())
    }

    fn update_equilibrium(&mut self, moving: u64) {
        if moving <= self.scene.eq_moving_allowed {
            self.equilibrium.calm_steps += 1;
            if self.equilibrium.calm_steps >= self.scene.eq_hold_steps {
                self.equilibrium.reached_at = Some(self.step);
            }
        } else {
            self.equilibrium.calm_steps = 0;
        }
    }

    /// The forces of the current state split into vdW and contact parts per owned
    /// particle (history untouched). Collective: ghosts are refreshed first, so that they
    /// carry the same state as their owners.
    pub fn force_breakdown(&mut self, comm: &Comm) -> Breakdown {
        exchange::update_ghosts(comm, &self.ghosts, &mut self.store);
        struct B<'a>(&'a mut Simulation);
        impl LawVisitor for B<'_> {
            type Output = Breakdown;
            fn visit<L: ContactLaw, const ROLL: bool>(self, law: &L) -> Breakdown {
                let p = self.0.force_params();
                let mut b = Breakdown::default();
                // Work on a copy: forces and torques of the state stay as integrated.
                let mut store = self.0.store.clone();
                forces::compute::<L, ROLL>(
                    law,
                    &p,
                    &mut store,
                    &mut self.0.nlist,
                    &mut forces::Scratch::default(),
                    Some(&mut b),
                );
                b
            }
        }
        let scene = self.scene.clone();
        with_law(&scene, B(self))
    }
}
