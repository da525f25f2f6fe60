//! Particle pairs: which listed pairs are within the law's reach, and their forces,
//! evaluated LANES pairs at a time and added pair by pair in list order.

use super::{Breakdown, ForceParams, ForceStats, Scratch};
use crate::engine::NeighborList;
use crate::physics::{ContactLaw, Dashpot, Geom, History, Real, Vec3, F4, LANES, V3};
use crate::state::Store;

/// Per listed pair, from the radii and masses (fixed between list builds): the square of
/// the law's reach R_i + R_j + gap cutoff, R* and m*. Computed with the operations the
/// loop used per step, so the values are the same bits.
#[derive(Debug, Clone, Default)]
pub(super) struct PairConstants {
    /// `NeighborList::generation` they were computed for.
    generation: u64,
    reach2: Vec<f64>,
    r_eff: Vec<f64>,
    m_eff: Vec<f64>,
}

impl PairConstants {
    /// Recompute after a list build (or for another list).
    pub(super) fn update(&mut self, nl: &NeighborList, store: &Store, gap_cut: f64) {
        if self.generation == nl.generation && self.reach2.len() == nl.pairs.len() {
            return;
        }
        self.generation = nl.generation;
        self.reach2.clear();
        self.r_eff.clear();
        self.m_eff.clear();
        for &(i, j) in &nl.pairs {
            let (i, j) = (i as usize, j as usize);
            let (ri, rj) = (store.radius[i], store.radius[j]);
            let (mi, mj) = (store.mass[i], store.mass[j]);
            let reach = ri + rj + gap_cut;
            self.reach2.push(reach * reach);
            self.r_eff.push(ri * rj / (ri + rj));
            self.m_eff.push(mi * mj / (mi + mj));
        }
    }
}

/// The listed pairs within the law's reach, in list order, into `active`; the others are
/// out of contact and their histories are reset (written only where not zero already:
/// most are). Branch-free but for that reset: whether a pair is in reach is a coin toss
/// in a dense bed.
#[inline(never)]
pub(super) fn in_reach<H: History>(
    nl: &mut NeighborList,
    store: &Store,
    consts: &PairConstants,
    active: &mut Vec<u32>,
    frozen_history: bool,
) {
    let hw = H::WIDTH;
    let x = &store.x[..];
    active.clear();
    active.resize(nl.pairs.len() + 1, 0);
    let mut n = 0;
    let history = &mut nl.history[..nl.pairs.len() * hw];
    for (k, (&(i, j), &reach2)) in nl.pairs.iter().zip(&consts.reach2).enumerate() {
        let in_reach = (x[i as usize] - x[j as usize]).norm_squared() < reach2;
        active[n] = k as u32;
        n += in_reach as usize;
        if hw > 0 && !frozen_history {
            let h = &mut history[k * hw..(k + 1) * hw];
            if !in_reach & h.iter().fold(false, |nz, &v| nz | (v != 0.0)) {
                h.fill(0.0);
            }
        }
    }
    active.truncate(n);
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

/// The law on the pairs in reach, LANES at a time; the results are then added pair by
/// pair in list order, so every particle sums its contacts in the same order as one at a
/// time.
#[inline(never)]
pub(super) fn evaluate<L: ContactLaw>(
    law: &L,
    p: &ForceParams,
    store: &mut Store,
    nl: &mut NeighborList,
    scratch: &mut Scratch,
    mut breakdown: Option<&mut Breakdown>,
    stats: &mut ForceStats,
) {
    let hw = L::History::WIDTH;
    let frozen_history = breakdown.is_some();
    let owned = store.n_owned;
    let Scratch {
        damp,
        roll: roll_load,
        active,
        pairs: consts,
    } = scratch;
    let zero = F4::splat(0.0);
    let up = V3::new(zero, zero, F4::splat(1.0));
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
        let g = Geom {
            n: nrm,
            gap,
            r_i: ri,
            r_j: rj,
            r_eff: gather(&consts.r_eff, ks),
            m_eff: gather(&consts.m_eff, ks),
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
}
