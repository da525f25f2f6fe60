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
use crate::physics::{
    ContactGeom, ContactLaw, Dashpot, Geom, History, PartContext, Real, Vec3, F4, LANES, V3,
};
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
    /// Indices of the listed pairs within the law's reach this step.
    active: Vec<u32>,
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
        active,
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

    // The pairs within the law's reach, in list order; the others are out of contact and
    // their histories are reset (written only if not zero already: most are).
    active.clear();
    for (k, &(i, j)) in nl.pairs.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        let r2 = (store.x[i] - store.x[j]).norm_squared();
        let reach = store.radius[i] + store.radius[j] + gap_cut;
        if r2 < reach * reach {
            active.push(k as u32);
        } else if hw > 0 && !frozen_history {
            let h = &mut nl.history[k * hw..(k + 1) * hw];
            if h.iter().any(|&v| v != 0.0) {
                h.fill(0.0);
            }
        }
    }

    // The law on LANES pairs at a time; the results are then added pair by pair in list
    // order, so every particle sums its contacts in the same order as one at a time.
    for chunk in active.chunks(LANES) {
        let m = chunk.len();
        // A short last chunk repeats its last pair in the spare lanes (results dropped).
        let ks: [usize; LANES] = std::array::from_fn(|l| chunk[l.min(m - 1)] as usize);
        let is = ks.map(|k| nl.pairs[k].0 as usize);
        let js = ks.map(|k| nl.pairs[k].1 as usize);
        let (ri, rj) = (gather(&store.radius, is), gather(&store.radius, js));
        let d = gather3(&store.x, is) - gather3(&store.x, js);
        let dist = d.norm_squared().sqrt();
        // Coincident centres have no normal: pick +z so that the result is finite and
        // deterministic (the overlap is then total and the run's checks report it).
        let zero = F4::splat(0.0);
        let up = V3::new(zero, zero, F4::splat(1.0));
        let nrm = V3::select(dist.gt(zero), d.div(dist), up);
        let gap = dist - (ri + rj);
        let (li, lj) = if p.half_overlap_lever {
            let touching = gap.lt(zero);
            let half = F4::splat(0.5) * gap;
            (
                F4::select(touching, ri + half, ri),
                F4::select(touching, rj + half, rj),
            )
        } else {
            (ri, rj)
        };
        let v = gather3(&store.v, is) - gather3(&store.v, js);
        let spin = gather3(&store.omega, is).scale(li) + gather3(&store.omega, js).scale(lj);
        let (mi, mj) = (gather(&store.mass, is), gather(&store.mass, js));
        let g = Geom {
            n: nrm,
            gap,
            r_i: ri,
            r_j: rj,
            r_eff: ri * rj / (ri + rj),
            m_eff: mi * mj / (mi + mj),
            v_rel: v - spin.cross(&nrm),
        };
        let dashpot = Dashpot {
            stabilise: p.stabilise,
            s: gather(&store.damp_rate, is).max(gather(&store.damp_rate, js)),
            dt_inv_m: F4::splat(p.dt)
                * gather(&store.inv_mass, is).max(gather(&store.inv_mass, js)),
        };
        let mut xi = V3::<F4>::zeros();
        if hw > 0 {
            for (l, &k) in ks.iter().enumerate() {
                xi.set_lane(l, L::History::load(&nl.history[k * hw..(k + 1) * hw]).to_v3());
            }
        }
        let cf = law.pair_lanes(&g, &mut xi, &dashpot);
        if hw > 0 && !frozen_history {
            for (l, &k) in ks[..m].iter().enumerate() {
                L::History::from_v3(xi.lane(l)).save(&mut nl.history[k * hw..(k + 1) * hw]);
            }
        }
        let total = cf.total();
        let nxf = nrm.cross(&cf.tangential);
        let (t_i, t_j) = (nxf.scale(li), nxf.scale(lj));
        let (roll_i, roll_j) = (ri * cf.normal_mag, rj * cf.normal_mag);
        for l in 0..m {
            let (i, j) = (is[l], js[l]);
            let f = Vec3::from(total.lane(l));
            store.force[i] += f;
            store.force[j] -= f;
            if L::TANGENTIAL {
                store.torque[i] -= Vec3::from(t_i.lane(l));
                store.torque[j] -= Vec3::from(t_j.lane(l));
            }
            if L::ROLLING {
                roll_load[i] += roll_i.0[l];
                roll_load[j] += roll_j.0[l];
            }
            damp[i] += cf.damping.0[l];
            damp[j] += cf.damping.0[l];
            let touching = gap.0[l] < 0.0 && i < owned;
            if touching {
                stats.contacts += 1;
            }
            if let Some(b) = breakdown.as_deref_mut() {
                let vdw = Vec3::from(cf.vdw.lane(l));
                let contact = Vec3::from((cf.normal + cf.tangential).lane(l));
                b.vdw[i] += vdw;
                b.vdw[j] -= vdw;
                b.contact[i] += contact;
                b.contact[j] -= contact;
                if touching {
                    let normal = cf.normal.lane(l).norm();
                    b.pair_normal.push(((store.id[i], store.id[j]), normal));
                }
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
                    let h = &mut row[w * hw..(w + 1) * hw];
                    if !frozen_history && h.iter().any(|&v| v != 0.0) {
                        h.fill(0.0);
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

/// `v` at four rows.
#[inline(always)]
fn gather(v: &[f64], rows: [usize; LANES]) -> F4 {
    F4(rows.map(|r| v[r]))
}

/// Vectors `v` at four rows, as lanes.
#[inline(always)]
fn gather3(v: &[Vec3], rows: [usize; LANES]) -> V3<F4> {
    let mut out = V3::<F4>::zeros();
    for (l, &r) in rows.iter().enumerate() {
        out.set_lane(l, v[r].into());
    }
    out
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
