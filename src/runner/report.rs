//! The end of a run: measure the settled bed, build stats.json, write the pair final.h5 +
//! stats.json (together or not at all), print the summary.

use super::results;
use crate::analysis::{self, AnalysisParams, BedInput};
use crate::engine::init;
use crate::engine::timers::Timers;
use crate::engine::Simulation;
use crate::error::Result;
use crate::io::{self, stats};
use crate::parallel::{Comm, TrafficStats};
use std::path::Path;
use std::time::Instant;

/// What the end of a run needs to know about it besides the simulation.
pub(super) struct RunInfo<'a> {
    /// The config (or checkpoint) the run was started from, for the report.
    pub config: &'a str,
    pub out: &'a Path,
    /// When the command started, and the steps and wall time of the stepping itself.
    pub t0: Instant,
    pub steps_run: u64,
    pub run_wall: f64,
}

/// Every rank's traffic per step (collective; the same report on every rank).
fn communication_report(comm: &Comm, t: &TrafficStats) -> stats::CommunicationReport {
    let all = |v: u64| comm.all_gather_u64(v);
    let steps = all(t.steps);
    let (msg, msg_max) = (all(t.sum.messages), all(t.max.messages));
    let (bytes, bytes_max) = (all(t.sum.bytes), all(t.max.bytes));
    let (coll, coll_max) = (all(t.sum.collectives), all(t.max.collectives));
    let per_step = |sum: u64, n: u64| sum as f64 / n.max(1) as f64;
    let per_rank = (0..comm.size as usize)
        .map(|r| stats::RankTraffic {
            rank: r,
            messages_per_step_mean: per_step(msg[r], steps[r]),
            messages_per_step_max: msg_max[r],
            bytes_per_step_mean: per_step(bytes[r], steps[r]),
            bytes_per_step_max: bytes_max[r],
            collectives_per_step_mean: per_step(coll[r], steps[r]),
            collectives_per_step_max: coll_max[r],
        })
        .collect();
    stats::CommunicationReport {
        steps: steps[0],
        per_rank,
    }
}

/// Measure and write (collective); every rank returns rank 0's verdict.
pub(super) fn finish(comm: &Comm, sim: &mut Simulation, info: &RunInfo) -> Result<()> {
    let local = measure_and_write(comm, sim, info);
    comm.agree(local)
}

fn measure_and_write(comm: &Comm, sim: &mut Simulation, info: &RunInfo) -> Result<()> {
    let scene = sim.scene.clone();
    let out = info.out;
    let n_total = comm.sum_u64(sim.store.n_owned as u64);
    let eq = sim.equilibrium;
    let breakdown = sim.force_breakdown(comm);
    let contacts = comm.sum_u64(sim.totals.last.contacts);
    let wall_contacts = comm.sum_u64(sim.totals.last.wall_contacts);
    let timers = Timers::from_phases(sim.timers.phases().map(|(_, t)| comm.max(t)));
    let communication = communication_report(comm, &sim.traffic);
    // Per-contact normal forces, keyed by the id pair (ids < 2^32), gathered in key order.
    let keys: Vec<u64> = breakdown
        .pair_normal
        .iter()
        .map(|(k, _)| (k.0 << 32) | k.1)
        .collect();
    let normals: Vec<f64> = breakdown.pair_normal.iter().map(|(_, f)| *f).collect();
    let per_contact = comm.gather_rows(&keys, &normals, 1);
    let bed = comm.gather_bed(&sim.store, &breakdown.vdw, &breakdown.contact);
    let (Some(bed), Some((pair_keys, normals))) = (bed, per_contact) else {
        return Ok(());
    };
    results::check_finite(&bed, sim.step)?;

    let params = AnalysisParams::from_config(&scene.config.analysis);
    let unit = params.unit_force;
    let normal_per_contact = crate::analysis::histogram(
        &normals.iter().map(|f| f / unit).collect::<Vec<f64>>(),
        params.force_bins,
    );
    let bed_stats = analysis::analyse(
        &BedInput {
            positions: &bed.x,
            radii: &bed.radius,
            box_size: scene.box_size,
            mean_diameter: scene.mean_diameter,
            vdw_force: &bed.vdw,
            contact_force: &bed.contact,
        },
        &params,
    );
    // From the gathered bed in id order: the same bits on any rank count.
    let ke: f64 = (0..bed.id.len())
        .map(|k| {
            let m = scene.material.mass(bed.radius[k]);
            let inertia = 0.4 * m * bed.radius[k] * bed.radius[k];
            0.5 * m * bed.v[k].norm_squared() + 0.5 * inertia * bed.omega[k].norm_squared()
        })
        .sum();
    let diam: Vec<f64> = bed.radius.iter().map(|r| 2.0 * r).collect();
    let (mean_d, std_d) = init::mean_std(&diam);
    let report = stats::RunStats {
        granpack_version: env!("CARGO_PKG_VERSION").into(),
        config: info.config.into(),
        model: scene.model_name.clone(),
        particles: stats::SizeReport {
            distribution: scene.config.particles.distribution.clone(),
            count: diam.len(),
            mean_diameter_m: mean_d,
            std_diameter_m: std_d,
            min_diameter_m: diam.iter().cloned().fold(f64::INFINITY, f64::min),
            max_diameter_m: diam.iter().cloned().fold(0.0, f64::max),
        },
        bed: bed_stats,
        steps: sim.step,
        simulated_time_s: sim.time,
        wall_time_s: info.t0.elapsed().as_secs_f64(),
        particle_steps_per_second: info.steps_run as f64 * n_total as f64 / info.run_wall.max(1e-9),
        equilibrium: stats::EquilibriumReport {
            reached: eq.reached_at.is_some(),
            step: eq.reached_at,
            criterion: format!(
                "at most {} particles ({} of {}) faster than {:e} m/s for {} consecutive steps after t >= {:.4e} s",
                scene.eq_moving_allowed,
                scene.config.equilibrium.moving_fraction,
                n_total,
                scene.eq_max_speed,
                scene.eq_hold_steps,
                scene.eq_min_time
            ),
            moving_particles: sim.totals.moving,
        },
        ranks: comm.size,
        contacts,
        wall_contacts,
        neighbor_rebuilds: sim.totals.rebuilds,
        kinetic_energy_j: ke,
        max_speed_m_s: sim.totals.max_speed,
        normal_force_per_contact: normal_per_contact,
        load_balance: stats::BalanceReport {
            slab_axis: ["x", "y", "z"][scene.slab_axis].into(),
            slab_bounds_m: sim.slabs.bounds.clone(),
            rebalances: sim.balance.rebalances,
            migrations: sim.balance.migrations,
            imbalance_max: sim.balance.imbalance_max,
            imbalance_mean: sim.balance.imbalance_sum / sim.balance.samples.max(1) as f64,
            imbalance_final: sim.balance.imbalance_last,
        },
        damping: stats::DampingReport {
            integration: format!("{:?}", scene.damping).to_lowercase(),
            max_stability_number: sim.totals.max_damp_number,
        },
        time_breakdown_s: timers,
        communication,
    };
    let pairs: Vec<(u64, u64)> = pair_keys
        .iter()
        .map(|k| (k >> 32, k & 0xffff_ffff))
        .collect();
    let write_final = |tmp: &Path| {
        io::hdf5_out::write_final(
            tmp,
            &io::hdf5_out::FinalBed {
                bed: &bed,
                contacts: io::hdf5_out::Contacts {
                    pairs: &pairs,
                    normal_force: &normals,
                },
                config_text: &scene.config_text,
                box_size: scene.box_size.into(),
                step: sim.step,
                time: sim.time,
            },
        )
    };
    let write_stats = |tmp: &Path| {
        if std::env::var(io::checkpoint::FAULT_ENV).is_ok_and(|v| v.contains("final-write-error")) {
            return Err(crate::error::Error::run(format!(
                "{}: injected write error ({})",
                tmp.display(),
                io::checkpoint::FAULT_ENV
            )));
        }
        stats::check_finite(&report)?;
        stats::write(tmp, &report)
    };
    results::write_pair(out, write_final, write_stats)?;
    io::xdmf::write_sidecar(&out.join("final.h5"), bed.id.len(), "particles")?;
    print_summary(&report, out);
    Ok(())
}

fn print_summary(r: &stats::RunStats, out: &Path) {
    println!(
        "granpack {} — {} ({}), {} particles",
        r.granpack_version, r.config, r.model, r.particles.count
    );
    println!(
        "  steps {}  simulated {:.4e} s  wall {:.1} s  {:.3e} particle-steps/s  ranks {}",
        r.steps, r.simulated_time_s, r.wall_time_s, r.particle_steps_per_second, r.ranks
    );
    println!(
        "  equilibrium {}  ({})",
        match r.equilibrium.step {
            Some(s) => format!("reached at step {s}"),
            None => "not reached".into(),
        },
        r.equilibrium.criterion
    );
    println!(
        "  diameters: mean {:.4e} m  std {:.4e} m",
        r.particles.mean_diameter_m, r.particles.std_diameter_m
    );
    let b = &r.bed;
    println!("  bed height {:.4e} m", b.bed_height);
    // An undefined measure (an empty bed or core window) is said in words, never NaN.
    let value = |v: f64, digits: usize, none: &str| {
        if v.is_finite() {
            format!("{v:.digits$}")
        } else {
            none.to_string()
        }
    };
    println!(
        "  porosity: bed {}  core {}",
        value(b.porosity_bed, 4, "undefined (no bed)"),
        value(b.porosity_core, 4, "undefined (empty core window)")
    );
    println!(
        "  coordination number: all {}  core {} ({} particles)",
        value(b.coordination_number, 3, "undefined (no particles)"),
        value(b.coordination_number_core, 3, "undefined"),
        b.core_particles
    );
    let peak = b.rdf.g.iter().enumerate().filter(|(_, g)| g.is_finite());
    if let Some((k, g)) = peak.max_by(|a, b| a.1.total_cmp(b.1)) {
        println!("  RDF first peak g = {:.3} at r = {:.3} L", g, b.rdf.r[k]);
    }
    let f = &b.forces;
    let h = |h: &crate::analysis::Histogram| match h.count {
        0 => "none".to_string(),
        _ => format!("mean {:.3} std {:.3}", h.mean, h.std),
    };
    println!(
        "  forces (E/L): vdW {}; contact {}; resultant {}",
        h(&f.vdw),
        h(&f.contact),
        h(&f.resultant)
    );
    let pc = &r.normal_force_per_contact;
    match pc.count {
        0 => println!("  normal force per contact: no contacts"),
        _ => println!(
            "  normal force per contact (E/L): mean {:.3} std {:.3}",
            pc.mean, pc.std
        ),
    }
    println!(
        "  max damping stability number {:.3} ({})",
        r.damping.max_stability_number, r.damping.integration
    );
    println!(
        "  wrote {}/final.h5 and {}/stats.json",
        out.display(),
        out.display()
    );
}
