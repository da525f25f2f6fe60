//! Per owned particle, after its pairs: the six walls (their contacts evaluated LANES at
//! a time), gravity, rolling friction and the particle's dashpot stability number.

use super::{Breakdown, ForceParams, ForceStats, Scratch};
use crate::physics::{ContactLaw, Dashpot, Geom, History, Real, Vec3, F4, LANES, V3};
use crate::state::{Store, N_WALLS};

/// Surface gaps to the walls x-, x+, y-, y+, z-, z+ (wall w: axis w / 2, the low wall,
/// normal +axis, for even w).
#[inline(always)]
fn wall_gaps(x: &Vec3, r: f64, size: &Vec3) -> [f64; N_WALLS] {
    std::array::from_fn(|w| {
        let axis = w / 2;
        if w % 2 == 0 {
            x[axis] - r
        } else {
            size[axis] - x[axis] - r
        }
    })
}

/// Walls, then gravity, rolling friction and the stability number, per owned particle.
#[inline(never)]
pub(super) fn evaluate<L: ContactLaw>(
    law: &L,
    p: &ForceParams,
    store: &mut Store,
    scratch: &mut Scratch,
    mut breakdown: Option<&mut Breakdown>,
    stats: &mut ForceStats,
    generation: u64,
) {
    if p.walls {
        near_walls::<L::History>(law, p, store, scratch, generation, breakdown.is_some());
        walls(law, p, store, scratch, breakdown.as_deref_mut(), stats);
    }
    let frozen_history = breakdown.is_some();
    let Scratch {
        damp,
        roll: roll_load,
        ..
    } = scratch;
    for k in 0..store.n_owned {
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
}

/// The (particle, wall) pairs within the law's reach, by particle and wall, into
/// `scratch.walls`. The histories of the others are reset: needed only for the contacts
/// near the step before (a wall out of reach keeps a zero history), or for every wall
/// after a list build (it reorders the particles).
fn near_walls<H: History>(
    law: &impl ContactLaw,
    p: &ForceParams,
    store: &mut Store,
    scratch: &mut Scratch,
    generation: u64,
    frozen_history: bool,
) {
    let hw = H::WIDTH;
    let wall_cut = law.gap_cutoff().max(0.0);
    let (near, was) = (&mut scratch.walls, &mut scratch.was_walls);
    std::mem::swap(near, was);
    near.clear();
    for k in 0..store.n_owned {
        let gaps = wall_gaps(&store.x[k], store.radius[k], &p.box_size);
        // Branch-free test first: most particles are far from every wall.
        if gaps.iter().fold(true, |far, &g| far & (g >= wall_cut)) {
            continue;
        }
        for (w, &gap) in gaps.iter().enumerate() {
            if gap < wall_cut {
                near.push((k as u32, w as u32));
            }
        }
    }
    if hw == 0 || frozen_history {
        return;
    }
    let same_order = scratch.walls_generation == generation;
    scratch.walls_generation = generation;
    let history = &mut store.wall_history.data;
    let reset = |(k, w): (u32, u32)| {
        let at = (k as usize * N_WALLS + w as usize) * hw;
        let h = &mut history[at..at + hw];
        if h.iter().any(|&v| v != 0.0) {
            h.fill(0.0);
        }
    };
    if same_order {
        super::for_each_ended(was.iter().copied(), near, reset);
    } else {
        let every =
            (0..store.n_owned as u32).flat_map(|k| (0..N_WALLS as u32).map(move |w| (k, w)));
        super::for_each_ended(every, near, reset);
    }
}

/// The law on the wall contacts, LANES at a time, added contact by contact in order (by
/// particle, then wall x-, x+, y-, y+, z-, z+).
fn walls<L: ContactLaw>(
    law: &L,
    p: &ForceParams,
    store: &mut Store,
    scratch: &mut Scratch,
    mut breakdown: Option<&mut Breakdown>,
    stats: &mut ForceStats,
) {
    let hw = L::History::WIDTH;
    let frozen_history = breakdown.is_some();
    let Scratch {
        damp,
        roll: roll_load,
        walls: near,
        ..
    } = scratch;
    let zero = F4::splat(0.0);
    for chunk in near.chunks(LANES) {
        let m = chunk.len();
        // A short last chunk repeats its last contact in the spare lanes (results dropped).
        let c: [(usize, usize); LANES] = std::array::from_fn(|l| {
            let (k, w) = chunk[l.min(m - 1)];
            (k as usize, w as usize)
        });
        let lanes = |column: &[f64]| F4(c.map(|(k, _)| column[k]));
        let r = lanes(&store.radius);
        let gap = F4(c.map(|(k, w)| wall_gaps(&store.x[k], store.radius[k], &p.box_size)[w]));
        let mut nrm = V3::<F4>::zeros();
        for (l, &(_, w)) in c.iter().enumerate() {
            let mut n = Vec3::zeros();
            n[w / 2] = if w % 2 == 0 { 1.0 } else { -1.0 };
            nrm.set_lane(l, n.into());
        }
        let lever = if p.half_overlap_lever {
            F4::select(gap.lt(zero), r + F4::splat(0.5) * gap, r)
        } else {
            r
        };
        let mut v = V3::<F4>::zeros();
        let mut omega = V3::<F4>::zeros();
        for (l, &(k, _)) in c.iter().enumerate() {
            v.set_lane(l, store.v[k].into());
            omega.set_lane(l, store.omega[k].into());
        }
        let g = Geom {
            n: nrm,
            gap,
            r_i: r,
            r_j: F4::splat(f64::INFINITY),
            r_eff: r,
            m_eff: lanes(&store.mass),
            v_rel: v - omega.cross(&nrm).scale(lever),
        };
        let dashpot = Dashpot {
            stabilise: p.stabilise,
            s: lanes(&store.damp_rate),
            dt_inv_m: F4::splat(p.dt) * lanes(&store.inv_mass),
        };
        let slot = |k: usize, w: usize| (k * N_WALLS + w) * hw..(k * N_WALLS + w + 1) * hw;
        let history = &mut store.wall_history.data;
        let mut xi = V3::<F4>::zeros();
        if hw > 0 {
            for (l, &(k, w)) in c.iter().enumerate() {
                xi.set_lane(l, L::History::load(&history[slot(k, w)]).to_v3());
            }
        }
        let cf = law.wall_lanes(&g, &mut xi, &dashpot);
        if hw > 0 && !frozen_history {
            for (l, &(k, w)) in c[..m].iter().enumerate() {
                L::History::from_v3(xi.lane(l)).save(&mut history[slot(k, w)]);
            }
        }
        let total = cf.total();
        let torque = nrm.cross(&cf.tangential).scale(lever);
        let roll = r * cf.normal_mag;
        for (l, &(k, _)) in c[..m].iter().enumerate() {
            store.force[k] += Vec3::from(total.lane(l));
            if L::TANGENTIAL {
                store.torque[k] -= Vec3::from(torque.lane(l));
            }
            if L::ROLLING {
                roll_load[k] += roll.0[l];
            }
            damp[k] += cf.damping.0[l];
            if gap.0[l] < 0.0 {
                stats.wall_contacts += 1;
            }
            if let Some(b) = breakdown.as_deref_mut() {
                b.vdw[k] += Vec3::from(cf.vdw.lane(l));
                b.contact[k] += Vec3::from((cf.normal + cf.tangential).lane(l));
            }
        }
    }
}
