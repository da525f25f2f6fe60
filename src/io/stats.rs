//! stats.json: the run summary and the measures of the settled bed (docs/formats.md).

use super::{commit, temp_path};
use crate::analysis::BedStats;
use crate::error::{Error, Result};
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Clone, Serialize)]
pub struct EquilibriumReport {
    pub reached: bool,
    /// Step at which the criterion was met (null if never).
    pub step: Option<u64>,
    pub criterion: String,
    /// Particles faster than the criterion's speed at the end of the run.
    pub moving_particles: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SizeReport {
    pub distribution: String,
    pub count: usize,
    pub mean_diameter_m: f64,
    pub std_diameter_m: f64,
    pub min_diameter_m: f64,
    pub max_diameter_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct DampingReport {
    pub integration: String,
    /// Largest explicit stability number dt·Σc/m met during the run (limit 2 for explicit).
    pub max_stability_number: f64,
}

/// How the work was spread over the ranks (performance figures, not physics).
#[derive(Debug, Clone, Serialize)]
pub struct BalanceReport {
    pub slab_axis: String,
    /// Slab boundaries along the axis at the end (m).
    pub slab_bounds_m: Vec<f64>,
    pub rebalances: u64,
    /// Particles that changed rank.
    pub migrations: u64,
    /// Per-rank particle count max/mean - 1 after each rebuild: largest, mean, last.
    pub imbalance_max: f64,
    pub imbalance_mean: f64,
    pub imbalance_final: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct RunStats {
    pub granpack_version: String,
    pub config: String,
    pub model: String,
    pub particles: SizeReport,
    #[serde(flatten)]
    pub bed: BedStats,
    pub steps: u64,
    pub simulated_time_s: f64,
    pub wall_time_s: f64,
    pub particle_steps_per_second: f64,
    pub equilibrium: EquilibriumReport,
    pub ranks: i32,
    pub contacts: u64,
    pub wall_contacts: u64,
    pub neighbor_rebuilds: u64,
    pub kinetic_energy_j: f64,
    pub max_speed_m_s: f64,
    /// Magnitudes of the normal contact force of every touching particle pair, in E/L
    /// (the paper's contact-force distributions, with their exponential tail).
    pub normal_force_per_contact: crate::analysis::Histogram,
    pub load_balance: BalanceReport,
    pub damping: DampingReport,
}

pub fn write(path: &Path, stats: &RunStats) -> Result<()> {
    let tmp = temp_path(path);
    let text = serde_json::to_string_pretty(stats).expect("stats serialise");
    std::fs::write(&tmp, text + "\n")
        .map_err(|e| Error::run(format!("{}: cannot write: {e}", tmp.display())))?;
    commit(&tmp, path)
}
