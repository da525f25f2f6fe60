//! stats.json: the run summary and the measures of the settled bed (docs/formats.md).

use crate::analysis::BedStats;
use crate::error::{Error, Result};
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Clone, Serialize)]
pub struct EquilibriumReport {
    pub reached: bool,
    /// Step at which the criterion was met (absent if never).
    #[serde(skip_serializing_if = "Option::is_none")]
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
    /// d10, d50, d90, mean and span by number and by volume.
    #[serde(flatten)]
    pub realised: Option<crate::analysis::psd::Realised>,
    /// The same figures of the distribution asked for (lognormal, table): absent for the
    /// others, whose sizes are what they are by construction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<crate::analysis::psd::Realised>,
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
    /// The run that wrote the results (16 hexadecimal digits; a restart keeps its run's).
    pub run_id: String,
    pub model: String,
    pub particles: SizeReport,
    #[serde(flatten)]
    pub bed: BedStats,
    /// With species: the bed's measures species by species.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub species: Option<crate::analysis::species::SpeciesStats>,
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
    /// Seconds of the step loop per phase, the largest over the ranks (performance
    /// figures; docs/performance.md).
    pub time_breakdown_s: crate::engine::timers::Timers,
    /// What each rank sent per step (performance figures; docs/parallel.md).
    pub communication: CommunicationReport,
    /// Wall-clock seconds of what is not the step loop (performance figures).
    pub stage_times_s: StageTimes,
}

/// Seconds of the stages around the step loop, the largest over the ranks.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StageTimes {
    /// From the start of the command to the first step: the config or checkpoint read,
    /// sizes, initial placement, the decomposition.
    pub setup: f64,
    /// The end-of-run analysis: analysis ghosts, the bed measures and their reductions
    /// (not the writing of final.h5 and stats.json).
    pub analysis: f64,
}

/// Per rank, what it sent per step of the step loop: point-to-point messages (an
/// all-to-all counts one to every other rank) and their bytes, and the collective
/// operations it took part in; mean over the steps and the largest step.
#[derive(Debug, Clone, Serialize)]
pub struct RankTraffic {
    pub rank: usize,
    pub messages_per_step_mean: f64,
    pub messages_per_step_max: u64,
    pub bytes_per_step_mean: f64,
    pub bytes_per_step_max: u64,
    pub collectives_per_step_mean: f64,
    pub collectives_per_step_max: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CommunicationReport {
    /// Steps the counts are over (this run's, not a restarted run's earlier steps).
    pub steps: u64,
    pub per_rank: Vec<RankTraffic>,
}

/// Write `stats` to `path` (a temporary name, renamed with final.h5 by the caller).
pub fn write(path: &Path, stats: &RunStats) -> Result<()> {
    let text = serde_json::to_string_pretty(stats).expect("stats serialise");
    std::fs::write(path, text + "\n")
        .map_err(|e| Error::run(format!("{}: cannot write: {e}", path.display())))
}

/// stats.json holds numbers only: a value that serialises as null (a NaN or an infinity)
/// is a failed measurement, reported with its key instead of written.
pub fn check_finite(stats: &RunStats) -> Result<()> {
    let value = serde_json::to_value(stats).expect("stats serialise");
    match first_null(&value, "") {
        Some(key) => Err(Error::run(format!(
            "stats.json: `{key}` is not a finite number at step {}; no results written",
            stats.steps
        ))),
        None => Ok(()),
    }
}

/// The key path of the first `null` in `v` (serde_json writes NaN and ±inf as null).
fn first_null(v: &serde_json::Value, at: &str) -> Option<String> {
    match v {
        serde_json::Value::Null => Some(at.to_string()),
        serde_json::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(k, x)| first_null(x, &format!("{at}[{k}]"))),
        serde_json::Value::Object(o) => o.iter().find_map(|(k, x)| {
            let path = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            first_null(x, &path)
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::first_null;

    #[test]
    fn a_nan_anywhere_is_found_with_its_key() {
        // What serde_json makes of a NaN deep in the report: null, found with its path.
        let v = serde_json::json!({
            "steps": 3,
            "forces": {"vdw": {"counts": [1, 2], "mean": f64::NAN}},
            "rdf": {"g": [0.5, f64::INFINITY]},
        });
        let found = first_null(&v, "");
        assert!(
            found.as_deref() == Some("forces.vdw.mean") || found.as_deref() == Some("rdf.g[1]"),
            "{found:?}"
        );
        let clean = serde_json::json!({"steps": 3, "rdf": {"g": [0.5, 1.0]}, "ok": true});
        assert_eq!(first_null(&clean, ""), None);
        assert_eq!(
            first_null(&serde_json::json!({"a": [0.0, f64::NAN]}), "").as_deref(),
            Some("a[1]")
        );
    }
}
