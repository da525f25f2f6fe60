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

use super::NeighborList;
use crate::physics::registry::{self, LawSpec, LawUser};
use crate::physics::{ContactForce, ContactGeom, ContactLaw, Dashpot, History, PartContext, Vec3};
use crate::state::{Store, N_WALLS};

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
}

/// Per-particle sums the loop needs only while it runs (dashpot coefficients, rolling
/// loads), kept between steps so that the hot path does not allocate.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    damp: Vec<f64>,
    roll: Vec<f64>,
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

/// Evaluate all forces and torques on the owned particles. With `breakdown`, the vdW and
/// contact parts are recorded per particle and no history is changed.
pub fn compute<L: ContactLaw>(
    law: &L,
    p: &ForceParams,
    store: &mut Store,
    nl: &mut NeighborList,
    scratch: &mut Scratch,
    mut breakdown: Option<&mut Breakdown>,
) -> ForceStats {
    let n = store.len();
    let owned = store.n_owned;
    let frozen_history = breakdown.is_some();
    let hw = L::History::WIDTH;
    for f in store.force.iter_mut().chain(store.torque.iter_mut()) {
        *f = Vec3::zeros();
    }
    let Scratch {
        damp,
        roll: roll_load,
    } = scratch;
    damp.clear();
    damp.resize(n, 0.0);
    if L::ROLLING {
        roll_load.clear();
        roll_load.resize(n, 0.0);
    }
    if let Some(b) = breakdown.as_deref_mut() {
        b.vdw = vec![Vec3::zeros(); n];
        b.contact = vec![Vec3::zeros(); n];
    }
    let mut stats = ForceStats::default();
    let gap_cut = law.gap_cutoff();

    for (k, &(i, j)) in nl.pairs.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        let d = store.x[i] - store.x[j];
        let r2 = d.norm_squared();
        let (ri, rj) = (store.radius[i], store.radius[j]);
        let reach = ri + rj + gap_cut;
        if r2 >= reach * reach {
            if hw > 0 && !frozen_history {
                nl.history[k * hw..(k + 1) * hw].fill(0.0);
            }
            continue;
        }
        let dist = r2.sqrt();
        // Coincident centres have no normal: pick +z so that the result is finite and
        // deterministic (the overlap is then total and the run's checks report it).
        let nrm = if dist > 0.0 { d / dist } else { Vec3::z() };
        let gap = dist - (ri + rj);
        let (li, lj) = if p.half_overlap_lever && gap < 0.0 {
            (ri + 0.5 * gap, rj + 0.5 * gap)
        } else {
            (ri, rj)
        };
        let v_rel =
            (store.v[i] - store.v[j]) - (li * store.omega[i] + lj * store.omega[j]).cross(&nrm);
        let (mi, mj) = (store.mass[i], store.mass[j]);
        let g = ContactGeom {
            n: nrm,
            gap,
            r_i: ri,
            r_j: rj,
            r_eff: ri * rj / (ri + rj),
            m_eff: mi * mj / (mi + mj),
            v_rel,
        };
        let dashpot = Dashpot {
            stabilise: p.stabilise,
            s: store.damp_rate[i].max(store.damp_rate[j]),
            dt_inv_m: p.dt * store.inv_mass[i].max(store.inv_mass[j]),
        };
        let slot = &mut nl.history[k * hw..(k + 1) * hw];
        let mut hist = L::History::load(slot);
        let cf: ContactForce = law.pair(&g, &mut hist, &dashpot);
        if !frozen_history {
            hist.save(slot);
        }
        let f = cf.total();
        store.force[i] += f;
        store.force[j] -= f;
        if L::TANGENTIAL {
            let nxf = nrm.cross(&cf.tangential);
            store.torque[i] -= li * nxf;
            store.torque[j] -= lj * nxf;
        }
        if L::ROLLING {
            roll_load[i] += ri * cf.normal_mag;
            roll_load[j] += rj * cf.normal_mag;
        }
        damp[i] += cf.damping;
        damp[j] += cf.damping;
        if g.gap < 0.0 && i < owned {
            stats.contacts += 1;
        }
        if let Some(b) = breakdown.as_deref_mut() {
            b.vdw[i] += cf.vdw;
            b.vdw[j] -= cf.vdw;
            b.contact[i] += cf.contact();
            b.contact[j] -= cf.contact();
            if g.gap < 0.0 && i < owned {
                b.pair_normal
                    .push(((store.id[i], store.id[j]), cf.normal.norm()));
            }
        }
    }

    // Taken out of the store for the loop (a move, no copy), so that a particle's six
    // wall histories are one slice beside the store's other columns.
    let mut wall_history = std::mem::take(&mut store.wall_history.data);
    let wall_cut = gap_cut.max(0.0);
    for k in 0..owned {
        if p.walls {
            let row = &mut wall_history[k * N_WALLS * hw..(k + 1) * N_WALLS * hw];
            let (xk, r) = (store.x[k], store.radius[k]);
            for w in 0..N_WALLS {
                // Wall w: axis w / 2, the low wall (normal +axis) for even w.
                let axis = w / 2;
                let low = w % 2 == 0;
                let gap = if low {
                    xk[axis] - r
                } else {
                    p.box_size[axis] - xk[axis] - r
                };
                if gap >= wall_cut {
                    if hw > 0 && !frozen_history {
                        row[w * hw..(w + 1) * hw].fill(0.0);
                    }
                    continue;
                }
                let mut nrm = Vec3::zeros();
                nrm[axis] = if low { 1.0 } else { -1.0 };
                let lever = if p.half_overlap_lever && gap < 0.0 {
                    r + 0.5 * gap
                } else {
                    r
                };
                let g = ContactGeom {
                    n: nrm,
                    gap,
                    r_i: r,
                    r_j: f64::INFINITY,
                    r_eff: r,
                    m_eff: store.mass[k],
                    v_rel: store.v[k] - lever * store.omega[k].cross(&nrm),
                };
                let dashpot = Dashpot {
                    stabilise: p.stabilise,
                    s: store.damp_rate[k],
                    dt_inv_m: p.dt * store.inv_mass[k],
                };
                let slot = &mut row[w * hw..(w + 1) * hw];
                let mut h = L::History::load(slot);
                let cf = law.wall(&g, &mut h, &dashpot);
                if !frozen_history {
                    h.save(slot);
                }
                store.force[k] += cf.total();
                if L::TANGENTIAL {
                    store.torque[k] -= lever * nrm.cross(&cf.tangential);
                }
                if L::ROLLING {
                    roll_load[k] += r * cf.normal_mag;
                }
                damp[k] += cf.damping;
                if gap < 0.0 {
                    stats.wall_contacts += 1;
                }
                if let Some(b) = breakdown.as_deref_mut() {
                    b.vdw[k] += cf.vdw;
                    b.contact[k] += cf.contact();
                }
            }
        }
        store.force[k] += store.mass[k] * p.gravity;
        if L::ROLLING && roll_load[k] > 0.0 {
            let t = law.rolling_torque(roll_load[k], store.omega[k], store.inv_inertia[k], p.dt);
            store.torque[k] -= t;
        }
        let s = p.dt * damp[k] * store.inv_mass[k];
        if !frozen_history {
            store.damp_rate[k] = s;
        }
        stats.max_damp_number = stats.max_damp_number.max(s);
    }
    store.wall_history.data = wall_history;
    stats
}

/// The force loop of one contact law, behind one virtual call per evaluation.
pub trait ForceKernel: Send + Sync {
    /// [`compute`] with this kernel's law.
    fn compute(
        &self,
        p: &ForceParams,
        store: &mut Store,
        nl: &mut NeighborList,
        scratch: &mut Scratch,
        breakdown: Option<&mut Breakdown>,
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
        breakdown: Option<&mut Breakdown>,
    ) -> ForceStats {
        compute::<L>(&self.0, p, store, nl, scratch, breakdown)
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
