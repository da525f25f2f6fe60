//! A run's complete state as files hold it: what a checkpoint writes and a restart reads,
//! independent of the simulation's internals.

use super::store::Store;

/// HDF5's own structures in a file (measured: about 10 kB for the checkpoint layout), with
/// room to spare.
pub const FILE_METADATA_BYTES: u64 = 16 << 10;

/// Size of a checkpoint of `particles` particles and `pairs` pair histories of a law
/// with `history_width` values per contact, whose config text is `config_len` bytes long:
/// the checkpointed columns of the store, each pair's ids and history, the config twice.
pub fn checkpoint_file_bytes(
    particles: u64,
    pairs: u64,
    history_width: usize,
    config_len: usize,
) -> u64 {
    let row = Store::new(history_width).row_width(|c| c.checkpoint);
    particles * 8 * row as u64
        + pairs * 8 * (2 + history_width) as u64
        + 2 * config_len as u64
        + FILE_METADATA_BYTES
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

/// Pair histories keyed by global ids (lower id first), `width` values each.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PairHistory {
    pub width: usize,
    pub keys: Vec<(u64, u64)>,
    pub values: Vec<f64>,
}

impl PairHistory {
    pub fn new(width: usize) -> PairHistory {
        PairHistory {
            width,
            ..PairHistory::default()
        }
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    pub fn push(&mut self, key: (u64, u64), values: &[f64]) {
        debug_assert_eq!(values.len(), self.width);
        self.keys.push(key);
        self.values.extend_from_slice(values);
    }

    /// The values of entry k.
    pub fn row(&self, k: usize) -> &[f64] {
        &self.values[k * self.width..(k + 1) * self.width]
    }

    pub fn append(&mut self, other: &mut PairHistory) {
        self.keys.append(&mut other.keys);
        self.values.append(&mut other.values);
    }

    /// Sorted by key, one entry per key (the first of equal keys is kept).
    pub fn sort_dedup(&mut self) {
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_by_key(|&k| self.keys[k]);
        order.dedup_by_key(|k| self.keys[*k]);
        let mut out = PairHistory::new(self.width);
        for k in order {
            out.push(self.keys[k], self.row(k));
        }
        *self = out;
    }

    /// Keep the entries for which `keep(key, values)` holds.
    pub fn retain(&mut self, mut keep: impl FnMut(&(u64, u64), &[f64]) -> bool) {
        let mut out = PairHistory::new(self.width);
        for k in 0..self.len() {
            if keep(&self.keys[k], self.row(k)) {
                out.push(self.keys[k], self.row(k));
            }
        }
        *self = out;
    }
}

/// Everything a checkpoint holds besides the particles.
#[derive(Debug, Clone)]
pub struct Header {
    pub config: String,
    pub model: String,
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    pub slab_axis: u64,
    pub slab_bounds: Vec<f64>,
    pub equilibrium: Equilibrium,
    /// rebuilds, migrations, rebalances so far.
    pub counters: [u64; 3],
    pub max_damp_number: f64,
    /// The physics the config gave the run that wrote it (`Scene::physics_figures`):
    /// `name = value` lines, checked against the stored config on restart. Empty in files
    /// written before it was kept.
    pub physics: String,
    /// The run that wrote it (0: a file written before runs had ids), and how it writes
    /// its side outputs (`io::side`): set by the runner, not by the simulation.
    pub run_id: u64,
    pub side_outputs: SideOutputs,
}

/// How a run writes its side outputs (series.csv, trace.txt).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SideOutputs {
    /// Under their own names.
    #[default]
    InPlace,
    /// Under their pending names, until its results are in.
    Pending,
    /// Pending, and its results replace an earlier run's (whose checkpoints and trace go
    /// then).
    Replacing,
}

/// A run's state read from a file: header, all particles, all pair histories.
pub struct Snapshot {
    pub header: Header,
    pub store: Store,
    pub pairs: PairHistory,
}

/// This rank's share of a run's state, to be written: its owned particles (rows
/// `0..store.n_owned`) and the pair histories it is responsible for (each pair once over
/// all ranks).
pub struct SnapshotView<'a> {
    pub header: Header,
    pub store: &'a Store,
    pub pairs: PairHistory,
}
