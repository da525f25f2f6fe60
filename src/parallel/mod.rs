//! MPI: the communicator and the exact reductions every global decision is taken from.
//!
//! Only this module talks to MPI. `decomp` owns the slabs, `exchange` moves particles,
//! `peers` holds the point-to-point exchanges with the ranks a slab talks to and counts
//! what every rank sends. Decisions (rebuild, stop, failure) use exact
//! reductions (logical or, max of f64, integer sums), never floating-point sums whose
//! order would depend on the rank count.

pub mod bed;
pub mod decomp;
pub mod exchange;
mod peers;

pub use peers::{Traffic, TrafficStats};

use mpi::collective::SystemOperation;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

/// The ranks of a run. `granpack` always builds it from MPI's world; library tests use
/// [`Comm::serial`], a one-rank communicator that needs no MPI (MPI can be initialised
/// once per process, and the test harness runs tests as threads).
pub struct Comm {
    world: Option<SimpleCommunicator>,
    pub rank: i32,
    pub size: i32,
    /// What this rank has sent so far (messages, bytes, collectives).
    traffic: std::cell::Cell<Traffic>,
}

impl Comm {
    pub fn new(world: SimpleCommunicator) -> Comm {
        let rank = world.rank();
        let size = world.size();
        Comm {
            world: Some(world),
            rank,
            size,
            traffic: Default::default(),
        }
    }

    /// One rank, no MPI.
    pub fn serial() -> Comm {
        Comm {
            world: None,
            rank: 0,
            size: 1,
            traffic: Default::default(),
        }
    }

    fn mpi(&self) -> &SimpleCommunicator {
        self.world
            .as_ref()
            .expect("multi-rank communicator has an MPI world")
    }

    pub fn is_root(&self) -> bool {
        self.rank == 0
    }

    /// True on every rank if `flag` is true on any rank.
    pub fn any(&self, flag: bool) -> bool {
        if self.size == 1 {
            return flag;
        }
        self.count_collectives(1);
        let local = flag as u8;
        let mut global = 0u8;
        self.mpi()
            .all_reduce_into(&local, &mut global, SystemOperation::max());
        global != 0
    }

    /// Global maximum (exact: independent of the rank count).
    pub fn max(&self, v: f64) -> f64 {
        if self.size == 1 {
            return v;
        }
        self.count_collectives(1);
        let mut g = 0.0f64;
        self.mpi()
            .all_reduce_into(&v, &mut g, SystemOperation::max());
        g
    }

    /// Global integer sum (exact).
    pub fn sum_u64(&self, v: u64) -> u64 {
        if self.size == 1 {
            return v;
        }
        self.count_collectives(1);
        let mut g = 0u64;
        self.mpi()
            .all_reduce_into(&v, &mut g, SystemOperation::sum());
        g
    }

    /// Floating-point sum for reporting only (its last bits depend on the rank count).
    pub fn sum_f64(&self, v: f64) -> f64 {
        if self.size == 1 {
            return v;
        }
        self.count_collectives(1);
        let mut g = 0.0f64;
        self.mpi()
            .all_reduce_into(&v, &mut g, SystemOperation::sum());
        g
    }

    /// The MPI world, if this is a multi-process run (None for [`Comm::serial`]).
    pub fn raw_world(&self) -> Option<&SimpleCommunicator> {
        self.world.as_ref()
    }

    /// `v` from every rank, indexed by rank.
    pub fn all_gather_u64(&self, v: u64) -> Vec<u64> {
        if self.size == 1 {
            return vec![v];
        }
        self.count_collectives(1);
        let mut out = vec![0u64; self.size as usize];
        self.mpi().all_gather_into(&v, &mut out[..]);
        out
    }

    /// Logical or of bit flags over ranks.
    pub fn or_bits(&self, flags: u8) -> u8 {
        if self.size == 1 {
            return flags;
        }
        self.count_collectives(1);
        let mut g = 0u8;
        self.mpi()
            .all_reduce_into(&flags, &mut g, SystemOperation::bitwise_or());
        g
    }

    /// Element-wise exact sum of an integer array over ranks (in place).
    pub fn sum_u64_slice(&self, v: &mut [u64]) {
        self.reduce_slice(v, SystemOperation::sum())
    }

    /// Element-wise exact sum of a signed integer array over ranks (in place).
    pub fn sum_i64_slice(&self, v: &mut [i64]) {
        self.reduce_slice(v, SystemOperation::sum())
    }

    /// Element-wise maximum of an f64 array over ranks (in place; exact).
    pub fn max_f64_slice(&self, v: &mut [f64]) {
        self.reduce_slice(v, SystemOperation::max())
    }

    /// One element-wise reduction of `v` over ranks, in place.
    fn reduce_slice<T: Equivalence + Copy>(&self, v: &mut [T], op: SystemOperation) {
        if self.size == 1 {
            return;
        }
        self.count_collectives(1);
        let local = v.to_vec();
        self.mpi().all_reduce_into(&local[..], v, op);
    }

    /// All-to-all of f64 buffers: `send[r]` goes to rank r; returns what each rank sent
    /// here, indexed by source.
    pub fn exchange(&self, send: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        if self.size == 1 {
            return send;
        }
        let counts: Vec<usize> = send.iter().map(Vec::len).collect();
        let (flat, recv_counts) = self.exchange_flat(send.concat(), &counts);
        let mut at = 0;
        recv_counts
            .iter()
            .map(|&n| {
                at += n;
                flat[at - n..at].to_vec()
            })
            .collect()
    }

    /// All-to-all of one flat buffer, for large one-off moves: `counts[r]` consecutive
    /// values of `send` (in rank order) go to rank r. Returns what arrived, in source
    /// order, and how many values came from each rank. Both buffers exist during the call;
    /// `send` is freed as soon as it has gone, and nothing else is copied. An all-to-all
    /// counts as a message to every other rank: it talks to all of them.
    pub fn exchange_flat(&self, send: Vec<f64>, counts: &[usize]) -> (Vec<f64>, Vec<usize>) {
        if self.size == 1 {
            return (send, counts.to_vec());
        }
        let p = self.size as usize;
        let sc: Vec<i32> = counts.iter().map(|&c| c as i32).collect();
        let mut rc = vec![0i32; p];
        self.mpi().all_to_all_into(&sc[..], &mut rc[..]);
        self.count_collectives(2);
        let me = self.rank as usize;
        let others: usize = (0..p).filter(|&r| r != me).map(|r| counts[r]).sum();
        self.count_sent(p as u64 - 1, others);
        let (sd, rd) = (displacements(&sc), displacements(&rc));
        let mut recv = vec![0.0f64; rc.iter().map(|&c| c as usize).sum()];
        {
            let sp = mpi::datatype::Partition::new(&send[..], &sc[..], &sd[..]);
            let mut rp = mpi::datatype::PartitionMut::new(&mut recv[..], &rc[..], &rd[..]);
            self.mpi().all_to_all_varcount_into(&sp, &mut rp);
        }
        drop(send);
        (recv, rc.iter().map(|&c| c as usize).collect())
    }

    pub fn barrier(&self) {
        if let Some(w) = &self.world {
            self.count_collectives(1);
            w.barrier();
        }
    }

    /// [`Comm::agree`] on a result that holds a value: the value stays with the caller.
    pub fn agree_on<T>(&self, local: &crate::error::Result<T>) -> crate::error::Result<()> {
        self.agree(local.as_ref().map(|_| ()).map_err(Clone::clone))
    }

    /// One verdict on every rank: `Ok` if `local` is `Ok` on all ranks, else the error of
    /// the lowest failing rank (its kind and message, sent to all), so that every rank
    /// takes the same way out and rank 0 can report what went wrong elsewhere.
    pub fn agree(&self, local: crate::error::Result<()>) -> crate::error::Result<()> {
        if self.size == 1 {
            return local;
        }
        let w = self.mpi();
        self.count_collectives(1);
        let mine = if local.is_err() { self.rank } else { self.size };
        let mut first = self.size;
        w.all_reduce_into(&mine, &mut first, SystemOperation::min());
        if first == self.size {
            return Ok(());
        }
        let root = w.process_at_rank(first);
        self.count_collectives(2);
        let mut bytes = match &local {
            Err(e) if self.rank == first => e.to_wire(),
            _ => Vec::new(),
        };
        let mut len = bytes.len() as u64;
        root.broadcast_into(&mut len);
        bytes.resize(len as usize, 0);
        root.broadcast_into(&mut bytes[..]);
        Err(crate::error::Error::from_wire(&bytes))
    }
}

/// Offsets of consecutive blocks of the given sizes (MPI displacements).
fn displacements(counts: &[i32]) -> Vec<i32> {
    counts
        .iter()
        .scan(0, |acc, &c| {
            let d = *acc;
            *acc += c;
            Some(d)
        })
        .collect()
}

impl Comm {
    /// Gather rows of `width` f64 keyed by global id from every rank onto rank 0, sorted
    /// by id (None on the other ranks). For a few rows (the traced particles): the bed's
    /// rows never go to one rank.
    pub fn gather_rows(
        &self,
        ids: &[u64],
        rows: &[f64],
        width: usize,
    ) -> Option<(Vec<u64>, Vec<f64>)> {
        let (all_ids, all_rows) = if self.size == 1 {
            (ids.to_vec(), rows.to_vec())
        } else {
            let root = self.mpi().process_at_rank(0);
            self.count_collectives(3);
            let count = ids.len() as i32;
            if !self.is_root() {
                root.gather_into(&count);
                root.gather_varcount_into(ids);
                root.gather_varcount_into(rows);
                return None;
            }
            let mut counts = vec![0i32; self.size as usize];
            root.gather_into_root(&count, &mut counts[..]);
            let displs = displacements(&counts);
            let total: i32 = counts.iter().sum();
            let mut gid = vec![0u64; total as usize];
            {
                let mut part =
                    mpi::datatype::PartitionMut::new(&mut gid[..], &counts[..], &displs[..]);
                root.gather_varcount_into_root(ids, &mut part);
            }
            let rc: Vec<i32> = counts.iter().map(|c| c * width as i32).collect();
            let rd: Vec<i32> = displs.iter().map(|d| d * width as i32).collect();
            let mut grow = vec![0f64; total as usize * width];
            {
                let mut part = mpi::datatype::PartitionMut::new(&mut grow[..], &rc[..], &rd[..]);
                root.gather_varcount_into_root(rows, &mut part);
            }
            (gid, grow)
        };
        let mut order: Vec<usize> = (0..all_ids.len()).collect();
        order.sort_unstable_by_key(|&k| all_ids[k]);
        let ids = order.iter().map(|&k| all_ids[k]).collect();
        let rows = order
            .iter()
            .flat_map(|&k| all_rows[k * width..(k + 1) * width].iter().cloned())
            .collect();
        Some((ids, rows))
    }
}
