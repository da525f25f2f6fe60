//! Per owned particle, after its pairs: the six walls, gravity, rolling friction and the
//! particle's dashpot stability number.

use super::{Breakdown, ForceParams, ForceStats, Scratch};
use crate::physics::{ContactGeom, ContactLaw, Dashpot, History, Vec3};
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

#[inline(never)]
pub(super) fn evaluate<L: ContactLaw>(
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
        ..
    } = scratch;
    let wall_cut = law.gap_cutoff().max(0.0);
    // Taken out of the store for the loop (a move, no copy), so that a particle's six
    // wall histories are one slice beside the store's other columns.
    let mut wall_history = std::mem::take(&mut store.wall_history.data);
    for k in 0..store.n_owned {
        if p.walls {
            let row = &mut wall_history[k * N_WALLS * hw..(k + 1) * N_WALLS * hw];
            let (xk, r) = (store.x[k], store.radius[k]);
            let gaps = wall_gaps(&xk, r, &p.box_size);
            if gaps.iter().all(|&g| g >= wall_cut) {
                // Far from every wall (most particles): only a history left from a
                // contact that just ended needs resetting.
                if !frozen_history && row.iter().any(|&v| v != 0.0) {
                    row.fill(0.0);
                }
            } else {
                for (w, &gap) in gaps.iter().enumerate() {
                    let slot = &mut row[w * hw..(w + 1) * hw];
                    if gap >= wall_cut {
                        if !frozen_history && slot.iter().any(|&v| v != 0.0) {
                            slot.fill(0.0);
                        }
                        continue;
                    }
                    let axis = w / 2;
                    let mut nrm = Vec3::zeros();
                    nrm[axis] = if w % 2 == 0 { 1.0 } else { -1.0 };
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
}
