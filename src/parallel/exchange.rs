//! Moving particles between ranks: migration of owned particles (with their contact
//! histories) and ghost copies of the particles within interaction range of a slab.
//!
//! Every exchange goes point to point to the slabs within the ghost width of this one
//! (`Slabs::peers`): the per-step ghost update to the ranks that hold ghosts of this one,
//! in buffers kept from step to step; migration and the ghosts made at a rebuild with
//! their counts first (`Comm::exchange_sparse`, which falls back to one all-to-all when a
//! particle must go further, e.g. after a rebalance). Slabs thinner than the ghost width,
//! particles that crossed several slabs since the last rebuild and ranks without
//! particles need no special case. What a message carries comes from the store's column
//! table (`state::COLUMNS`): every migrating column for a particle that changes rank, the
//! ghost columns when a ghost is made and the per-step ghost columns every step. Global
//! ids travel as f64 bit patterns.

use super::decomp::Slabs;
use super::Comm;
use crate::state::{ColumnInfo, Ghost, PairHistory, Store};

fn migrating(c: &ColumnInfo) -> bool {
    c.migrates
}

fn ghost_at_build(c: &ColumnInfo) -> bool {
    c.ghost != Ghost::No
}

fn ghost_every_step(c: &ColumnInfo) -> bool {
    c.ghost == Ghost::Step
}

/// Who gets which owned particle as a ghost, fixed between rebuilds, and the buffers of
/// the per-step update (kept from one rebuild to the next).
#[derive(Debug, Clone, Default)]
pub struct GhostPlan {
    /// Per destination rank: local indices of owned particles.
    pub send: Vec<Vec<u32>>,
    /// Per source rank: where its ghosts start in the store, and how many.
    pub recv: Vec<(usize, usize)>,
    /// f64 values per ghost in the per-step update.
    step_width: usize,
    /// Per destination rank: the packed rows of a per-step update.
    send_buf: Vec<Vec<f64>>,
    /// The rows of a per-step update from every source rank, in rank order.
    recv_buf: Vec<f64>,
    /// f64 values arriving from each rank in a per-step update.
    recv_counts: Vec<usize>,
}

/// Send every owned particle that left this rank's slab to its owner, with the non-zero
/// pair histories it takes part in (`keys` and `hist`, `width` values per key, of the
/// current neighbor list). `reach`: the ghost width, within which slabs are peers.
/// Returns the histories that arrived, and how many particles left.
pub fn migrate(
    comm: &Comm,
    slabs: &Slabs,
    store: &mut Store,
    keys: &[(u64, u64)],
    hist: &[f64],
    width: usize,
    reach: f64,
) -> (PairHistory, u64) {
    let p = comm.size as usize;
    if p == 1 {
        return (PairHistory::new(width), 0);
    }
    let me = comm.rank as usize;
    let peers = slabs.peers(me, reach);
    let n = store.n_owned;
    let dest: Vec<usize> = (0..n)
        .map(|k| slabs.owner(store.x[k][slabs.axis]))
        .collect();
    let mut leaving_rows: Vec<Vec<u32>> = vec![Vec::new(); p];
    // Which ids leave, and to where (sorted for the history lookup).
    let mut leaving: Vec<(u64, usize)> = Vec::new();
    for (k, &d) in dest.iter().enumerate() {
        if d != me {
            leaving_rows[d].push(k as u32);
            leaving.push((store.id[k], d));
        }
    }
    let rows: Vec<Vec<f64>> = leaving_rows
        .iter()
        .map(|list| {
            let mut buf = Vec::new();
            store.pack(list, migrating, &mut buf);
            buf
        })
        .collect();
    leaving.sort_unstable();
    let find = |id: u64| {
        leaving
            .binary_search_by_key(&id, |e| e.0)
            .ok()
            .map(|i| leaving[i].1)
    };
    let mut hrows: Vec<Vec<f64>> = vec![Vec::new(); p];
    for (k, key) in keys.iter().enumerate() {
        let h = &hist[k * width..(k + 1) * width];
        if h.iter().all(|&x| x == 0.0) {
            continue;
        }
        // A pair goes with each of its particles that leaves (to each destination once).
        let a = find(key.0);
        let b = find(key.1);
        for d in [a, b.filter(|&d| Some(d) != a)].into_iter().flatten() {
            let buf = &mut hrows[d];
            buf.push(f64::from_bits(key.0));
            buf.push(f64::from_bits(key.1));
            buf.extend_from_slice(h);
        }
    }
    let moved = leaving.len() as u64;
    // Keep the particles that stay (order preserved; re-sorted by id afterwards).
    let keep: Vec<bool> = dest.iter().map(|&d| d == me).collect();
    store.retain_owned(&keep);
    let row = store.row_width(migrating);
    for r in comm.exchange_sparse(&peers, rows) {
        let count = r.len() / row;
        store.append(count, migrating, &r);
        store.n_owned += count;
    }
    let mut carried = PairHistory::new(width);
    for r in comm.exchange_sparse(&peers, hrows) {
        for e in r.chunks_exact(2 + width) {
            carried.push((e[0].to_bits(), e[1].to_bits()), &e[2..]);
        }
    }
    (carried, moved)
}

/// Attach ghost copies: every owned particle within `width` of another rank's slab is
/// sent there (static data and current state). Makes `plan` the plan for the per-step
/// update (its buffers are reused).
pub fn build_ghosts(
    comm: &Comm,
    slabs: &Slabs,
    store: &mut Store,
    width: f64,
    plan: &mut GhostPlan,
) {
    let p = comm.size as usize;
    let me = comm.rank as usize;
    plan.send.resize(p, Vec::new());
    plan.send.iter_mut().for_each(Vec::clear);
    plan.send_buf.resize(p, Vec::new());
    plan.recv = vec![(store.len(), 0); p];
    plan.step_width = store.row_width(ghost_every_step);
    if p == 1 {
        return;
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
            let mut buf = Vec::new();
            store.pack(list, ghost_at_build, &mut buf);
            buf
        })
        .collect();
    let row = store.row_width(ghost_at_build);
    let peers = slabs.peers(me, width);
    for (src, r) in comm.exchange_sparse(&peers, rows).into_iter().enumerate() {
        let count = r.len() / row;
        let start = store.append(count, ghost_at_build, &r);
        plan.recv[src] = (start, count);
    }
    plan.recv_counts = plan
        .recv
        .iter()
        .map(|&(_, n)| n * plan.step_width)
        .collect();
}

/// Refresh the ghosts' per-step columns (positions, velocities, damping numbers): one
/// message to each rank that holds ghosts of this one and from each whose ghosts this one
/// holds (the counts are fixed between rebuilds), in row buffers reused once they have
/// grown to the largest update (the request handles on the stack: nothing is allocated).
pub fn update_ghosts(comm: &Comm, plan: &mut GhostPlan, store: &mut Store) {
    if comm.size == 1 {
        return;
    }
    for (list, buf) in plan.send.iter().zip(&mut plan.send_buf) {
        buf.clear();
        store.pack(list, ghost_every_step, buf);
    }
    plan.recv_buf.resize(plan.recv_counts.iter().sum(), 0.0);
    comm.exchange_with_peers(&plan.send_buf, &mut plan.recv_buf, &plan.recv_counts);
    let mut at = 0;
    for (&(start, count), &n) in plan.recv.iter().zip(&plan.recv_counts) {
        store.unpack(start, count, ghost_every_step, &plan.recv_buf[at..at + n]);
        at += n;
    }
}
