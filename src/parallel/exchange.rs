//! Moving particles between ranks: migration of owned particles (with their contact
//! histories) and ghost copies of the particles within interaction range of a slab.
//!
//! Both go through one all-to-all of f64 rows, so slabs thinner than the ghost width,
//! particles that crossed several slabs since the last rebuild and ranks without
//! particles need no special case. Global ids travel as f64 bit patterns.

use super::decomp::Slabs;
use super::Comm;
use crate::engine::store::{Store, N_WALLS};
use crate::physics::Vec3;

/// Values of a migrating particle: id, radius, mass, x, v, ω, force, torque, damp_rate,
/// wall history.
const MIGRANT: usize = 3 + 5 * 3 + 1 + 3 * N_WALLS;
/// Values of a pair history entry: id_lo, id_hi, ξ.
const HISTORY: usize = 5;
/// Values sent for a ghost every step: x, v, ω, damp_rate.
pub const GHOST_DYNAMIC: usize = 10;

/// Who gets which owned particle as a ghost, fixed between rebuilds.
#[derive(Debug, Clone, Default)]
pub struct GhostPlan {
    /// Per destination rank: local indices of owned particles.
    pub send: Vec<Vec<u32>>,
    /// Per source rank: where its ghosts start in the store, and how many.
    pub recv: Vec<(usize, usize)>,
}

impl GhostPlan {
    /// f64 values arriving from each rank in a per-step update.
    fn recv_counts(&self) -> Vec<i32> {
        self.recv
            .iter()
            .map(|&(_, n)| (n * GHOST_DYNAMIC) as i32)
            .collect()
    }
}

fn push3(buf: &mut Vec<f64>, v: &Vec3) {
    buf.extend_from_slice(v.as_slice());
}

fn v3(r: &[f64], o: usize) -> Vec3 {
    Vec3::new(r[o], r[o + 1], r[o + 2])
}

/// Pair histories received with migrating particles, to be merged at the next list build.
pub type CarriedHistory = Vec<((u64, u64), Vec3)>;

/// Send every owned particle that left this rank's slab to its owner, with the non-zero
/// pair histories it takes part in (`keys`, `hist` of the current neighbor list). Returns
/// the histories that arrived, and how many particles left.
pub fn migrate(
    comm: &Comm,
    slabs: &Slabs,
    store: &mut Store,
    keys: &[(u64, u64)],
    hist: &[Vec3],
) -> (CarriedHistory, u64) {
    let p = comm.size as usize;
    if p == 1 {
        return (Vec::new(), 0);
    }
    let me = comm.rank as usize;
    let n = store.n_owned;
    let dest: Vec<usize> = (0..n)
        .map(|k| slabs.owner(store.x[k][slabs.axis]))
        .collect();
    let mut rows: Vec<Vec<f64>> = vec![Vec::new(); p];
    let mut hrows: Vec<Vec<f64>> = vec![Vec::new(); p];
    // Which ids leave, and to where (sorted for the history lookup).
    let mut leaving: Vec<(u64, usize)> = Vec::new();
    for (k, &d) in dest.iter().enumerate() {
        if d == me {
            continue;
        }
        let buf = &mut rows[d];
        buf.push(f64::from_bits(store.id[k]));
        buf.push(store.radius[k]);
        buf.push(store.mass[k]);
        for v in [
            &store.x[k],
            &store.v[k],
            &store.omega[k],
            &store.force[k],
            &store.torque[k],
        ] {
            push3(buf, v);
        }
        buf.push(store.damp_rate[k]);
        for w in &store.wall_history[k] {
            push3(buf, w);
        }
        leaving.push((store.id[k], d));
    }
    leaving.sort_unstable();
    let find = |id: u64| {
        leaving
            .binary_search_by_key(&id, |e| e.0)
            .ok()
            .map(|i| leaving[i].1)
    };
    for (key, h) in keys.iter().zip(hist) {
        if *h == Vec3::zeros() {
            continue;
        }
        // A pair goes with each of its particles that leaves (to each destination once).
        let a = find(key.0);
        let b = find(key.1);
        for d in [a, b.filter(|&d| Some(d) != a)].into_iter().flatten() {
            let buf = &mut hrows[d];
            buf.push(f64::from_bits(key.0));
            buf.push(f64::from_bits(key.1));
            push3(buf, h);
        }
    }
    let moved = leaving.len() as u64;
    // Keep the particles that stay (order preserved; re-sorted by id afterwards).
    let keep: Vec<bool> = dest.iter().map(|&d| d == me).collect();
    store.retain_owned(&keep);
    for r in comm.exchange(rows) {
        for row in r.chunks_exact(MIGRANT) {
            let id = row[0].to_bits();
            store.push_owned(id, row[1], row[2], v3(row, 3));
            let k = store.n_owned - 1;
            store.v[k] = v3(row, 6);
            store.omega[k] = v3(row, 9);
            store.force[k] = v3(row, 12);
            store.torque[k] = v3(row, 15);
            store.damp_rate[k] = row[18];
            for (w, slot) in store.wall_history[k].iter_mut().enumerate() {
                *slot = v3(row, 19 + 3 * w);
            }
        }
    }
    let mut carried = Vec::new();
    for r in comm.exchange(hrows) {
        for row in r.chunks_exact(HISTORY) {
            carried.push(((row[0].to_bits(), row[1].to_bits()), v3(row, 2)));
        }
    }
    (carried, moved)
}

/// Attach ghost copies: every owned particle within `width` of another rank's slab is
/// sent there (static data and current state). Returns the plan for the per-step update.
pub fn build_ghosts(comm: &Comm, slabs: &Slabs, store: &mut Store, width: f64) -> GhostPlan {
    let p = comm.size as usize;
    let me = comm.rank as usize;
    let mut plan = GhostPlan {
        send: vec![Vec::new(); p],
        recv: vec![(store.len(), 0); p],
    };
    if p == 1 {
        return plan;
    }
    for k in 0..store.n_owned {
        for r in slabs.ranks_near(store.x[k][slabs.axis], width) {
            if r != me {
                plan.send[r].push(k as u32);
            }
        }
    }
    let rows: Vec<Vec<f64>> = plan
        .send
        .iter()
        .map(|list| {
            let mut buf = Vec::with_capacity(list.len() * (3 + GHOST_DYNAMIC));
            for &k in list {
                let k = k as usize;
                buf.push(f64::from_bits(store.id[k]));
                buf.push(store.radius[k]);
                buf.push(store.mass[k]);
                pack_dynamic(store, k, &mut buf);
            }
            buf
        })
        .collect();
    for (src, r) in comm.exchange(rows).into_iter().enumerate() {
        let start = store.len();
        let mut count = 0;
        for row in r.chunks_exact(3 + GHOST_DYNAMIC) {
            store.push_ghost(row[0].to_bits(), row[1], row[2]);
            unpack_dynamic(store, store.len() - 1, &row[3..]);
            count += 1;
        }
        plan.recv[src] = (start, count);
    }
    plan
}

#[inline]
fn pack_dynamic(store: &Store, k: usize, buf: &mut Vec<f64>) {
    push3(buf, &store.x[k]);
    push3(buf, &store.v[k]);
    push3(buf, &store.omega[k]);
    buf.push(store.damp_rate[k]);
}

#[inline]
fn unpack_dynamic(store: &mut Store, k: usize, row: &[f64]) {
    store.x[k] = v3(row, 0);
    store.v[k] = v3(row, 3);
    store.omega[k] = v3(row, 6);
    store.damp_rate[k] = row[9];
}

/// Refresh the ghosts' positions, velocities and damping numbers (every step).
pub fn update_ghosts(comm: &Comm, plan: &GhostPlan, store: &mut Store) {
    if comm.size == 1 {
        return;
    }
    let rows: Vec<Vec<f64>> = plan
        .send
        .iter()
        .map(|list| {
            let mut buf = Vec::with_capacity(list.len() * GHOST_DYNAMIC);
            for &k in list {
                pack_dynamic(store, k as usize, &mut buf);
            }
            buf
        })
        .collect();
    // The counts are fixed between rebuilds: one all-to-all, no count exchange.
    for (src, r) in comm
        .exchange_known(rows, &plan.recv_counts())
        .into_iter()
        .enumerate()
    {
        let (start, count) = plan.recv[src];
        debug_assert_eq!(r.len(), count * GHOST_DYNAMIC);
        for (i, row) in r.chunks_exact(GHOST_DYNAMIC).enumerate() {
            unpack_dynamic(store, start + i, row);
        }
    }
}
