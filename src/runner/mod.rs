//! What the commands do: `check`, `run` and `restart` (load, validate, settle, measure,
//! write) here; `analyse` and `collide` in [`tools`]; the run's side outputs (series.csv,
//! trace.txt) in [`outputs`].
//!
//! Collective on every rank: each rank reads the same scene, so input errors are seen
//! by all of them alike; rank 0 alone logs, checks the output folder and writes files.

mod outputs;
mod tools;

use outputs::{Series, Tracer};
pub use tools::{analyse, collide};

use crate::analysis::{self, AnalysisParams, BedInput};
use crate::config::{self, Scene};
use crate::engine::init;
use crate::engine::Simulation;
use crate::error::{Error, Result};
use crate::io::{self, checkpoint, stats};
use crate::parallel::Comm;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub fn load_scene(path: &str, sets: &[String]) -> Result<Scene> {
    let loaded = config::load(path, sets)?;
    Scene::new(&loaded)
}

pub fn check(comm: &Comm, path: &str, sets: &[String]) -> Result<()> {
    let scene = load_scene(path, sets)?;
    if comm.is_root() {
        println!("{path}: valid scene");
        let rows = scene.derived_report();
        let w = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
        for (k, v) in rows {
            println!("  {k:<w$}  {v}");
        }
    }
    Ok(())
}

fn default_out(path: &str) -> PathBuf {
    let stem = Path::new(path)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    Path::new("out").join(stem)
}

fn check_ranks(comm: &Comm, scene: &Scene, source: &str) -> Result<()> {
    let max_ranks = scene.max_ranks();
    if comm.size as usize > max_ranks {
        return Err(Error::input(format!(
            "{source}: {} ranks are more than the box can be cut into along {} ({max_ranks} slabs: one mean diameter each); use at most {max_ranks} ranks or another parallel.slab_axis",
            comm.size,
            ["x", "y", "z"][scene.slab_axis]
        )));
    }
    Ok(())
}

/// Rank 0 checks (and creates) the output folder; every rank learns the verdict.
fn prepare_out(comm: &Comm, out_dir: &Path, overwrite: bool) -> Result<()> {
    let prep = if comm.is_root() {
        io::prepare_out_dir(out_dir, overwrite)
    } else {
        Ok(())
    };
    if comm.any(prep.is_err()) {
        return Err(prep
            .err()
            .unwrap_or_else(|| Error::input("output folder refused on rank 0")));
    }
    Ok(())
}

pub fn run(
    comm: &Comm,
    path: &str,
    out: Option<&str>,
    overwrite: bool,
    sets: &[String],
) -> Result<()> {
    let scene = load_scene(path, sets)?;
    check_ranks(comm, &scene, path)?;
    let out_dir = out.map(PathBuf::from).unwrap_or_else(|| default_out(path));
    prepare_out(comm, &out_dir, overwrite)?;
    let t0 = Instant::now();
    let sim = Simulation::new(scene, comm)?;
    settle(comm, sim, path, &out_dir, t0)
}

/// Settings a restart may change: they do not touch the physics of the trajectory.
pub const RESTART_KEYS: [&str; 7] = [
    "run.max_steps",
    "run.log_every",
    "run.stop_at_equilibrium",
    "run.trace_ids",
    "run.checkpoint_every",
    "run.checkpoint_interval",
    "run.checkpoint_keep",
];

pub fn restart(
    comm: &Comm,
    checkpoint: &str,
    out: Option<&str>,
    overwrite: bool,
    sets: &[String],
) -> Result<()> {
    let t0 = Instant::now();
    let path = Path::new(checkpoint);
    let ck = crate::io::checkpoint::read(path)?;
    let read_time = t0.elapsed().as_secs_f64();
    for spec in sets {
        let key = spec.split_once('=').map(|(k, _)| k.trim()).unwrap_or(spec);
        if !RESTART_KEYS.contains(&key) {
            return Err(Error::input(format!(
                "--set {key}: a restart cannot change `{key}`, it would change the physics of the run (allowed: {})",
                RESTART_KEYS.join(", ")
            )));
        }
    }
    let loaded = config::from_text(&ck.header.config, checkpoint, sets)?;
    let scene = Scene::new(&loaded)?;
    if scene.model.name() != ck.header.model || scene.dt != ck.header.dt {
        return Err(Error::input(format!(
            "{checkpoint}: inconsistent checkpoint: it was written by model {} with dt {:e}, its config says model {} with dt {:e}",
            ck.header.model,
            ck.header.dt,
            scene.model.name(),
            scene.dt
        )));
    }
    check_ranks(comm, &scene, checkpoint)?;
    let out_dir = out.map(PathBuf::from).unwrap_or_else(|| {
        path.parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."))
    });
    prepare_out(comm, &out_dir, overwrite)?;
    if comm.is_root() {
        // Logged only once the file is known to be good: bad input gets one line.
        log::info!("{checkpoint}: read in {read_time:.3} s");
        log::info!(
            "{checkpoint}: restarting at step {} on {} ranks",
            ck.header.step,
            comm.size
        );
    }
    let sim = Simulation::restore(scene, comm, ck);
    settle(comm, sim, checkpoint, &out_dir, t0)
}

/// Steps between wall-clock checks for `run.checkpoint_interval`.
const CLOCK_CHECK_STEPS: u64 = 100;

/// Run `sim` to equilibrium or `run.max_steps`, with checkpoints, then measure and write.
fn settle(comm: &Comm, mut sim: Simulation, path: &str, out_dir: &Path, t0: Instant) -> Result<()> {
    let scene = sim.scene.clone();
    let n_total = comm.sum_u64(sim.store.n_owned as u64);
    let max_steps = scene.max_steps;
    let log_every = if scene.log_every > 0 {
        scene.log_every
    } else {
        (max_steps / 50).max(1000)
    };
    if comm.is_root() {
        log::info!(
            "{}: {} particles, model {}, dt {:.3e} s, steps {} to {}, output {}",
            path,
            n_total,
            scene.model.name(),
            scene.dt,
            sim.step,
            max_steps,
            out_dir.display()
        );
    }
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGUSR1] {
        signal_hook::flag::register(sig, stop.clone())
            .map_err(|e| Error::run(format!("cannot install the signal handler: {e}")))?;
    }
    sim.stop_flag = Some(stop);
    sim.report_every = log_every;
    let run = &scene.config.run;
    let keep = run.checkpoint_keep.max(1) as usize;
    let t_run = Instant::now();
    let first_step = sim.step;
    let mut last = (sim.step, Instant::now());
    let mut last_checkpoint = Instant::now();
    let mut tracer = Tracer::new(comm, &scene.trace_ids, out_dir)?;
    let mut series = Series::open(comm, out_dir, sim.step == 0)?;
    loop {
        let stopped = sim.equilibrium.reached_at.is_some() && scene.stop_at_equilibrium;
        if sim.step >= max_steps || stopped {
            break;
        }
        let mut target = (sim.step + CLOCK_CHECK_STEPS).min(max_steps);
        if let Some(k) = sim.step.checked_div(run.checkpoint_every) {
            target = target.min((k + 1) * run.checkpoint_every);
        }
        sim.run(comm, target - sim.step, |s| {
            tracer.record(comm, s);
            if s.step % log_every == 0 || s.step == max_steps {
                let ke = comm.sum_f64(s.store.kinetic_energy());
                let contacts = comm.sum_u64(s.totals.last.contacts);
                series.record(s, ke, contacts);
                if comm.is_root() {
                    let dt_wall = last.1.elapsed().as_secs_f64().max(1e-9);
                    let rate = (s.step - last.0) as f64 * n_total as f64 / dt_wall;
                    let left = (max_steps - s.step) as f64 * n_total as f64 / rate.max(1e-9);
                    log::info!(
                        "step {:>9}  t {:.4e} s  KE {:.3e} J  vmax {:.3e} m/s  moving {:>6}  contacts {:>7}  {:.3e} particle-steps/s  left {:.0} s",
                        s.step,
                        s.time,
                        ke,
                        s.totals.max_speed,
                        s.totals.moving,
                        contacts,
                        rate,
                        left
                    );
                }
                last = (s.step, Instant::now());
            }
        })?;
        if sim.interrupted {
            let ck = checkpoint::write(comm, &sim, out_dir, keep)?;
            return Err(Error::Stopped(format!(
                "signal received: finished step {}, wrote {}; continue with `granpack restart {}`",
                sim.step,
                ck.display(),
                ck.display()
            )));
        }
        let due_steps = run.checkpoint_every > 0 && sim.step % run.checkpoint_every == 0;
        let due_clock = run.checkpoint_interval > 0.0
            && comm.max(last_checkpoint.elapsed().as_secs_f64()) >= run.checkpoint_interval;
        if (due_steps || due_clock) && sim.step < max_steps {
            checkpoint::write(comm, &sim, out_dir, keep)?;
            last_checkpoint = Instant::now();
        }
    }
    checkpoint::write(comm, &sim, out_dir, keep)?;
    let ke = comm.sum_f64(sim.store.kinetic_energy());
    let contacts = comm.sum_u64(sim.totals.last.contacts);
    series.record(&sim, ke, contacts);
    series.finish()?;
    let steps_run = sim.step - first_step;
    let run_wall = t_run.elapsed().as_secs_f64();
    let eq = sim.equilibrium;
    if comm.is_root() {
        match eq.reached_at {
            Some(st) => log::info!("static equilibrium at step {st}"),
            None => log::warn!("no static equilibrium within {} steps", sim.step),
        }
    }

    let breakdown = sim.force_breakdown(comm);
    let contacts = comm.sum_u64(sim.totals.last.contacts);
    let wall_contacts = comm.sum_u64(sim.totals.last.wall_contacts);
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
        config: path.into(),
        model: scene.model.name().into(),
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
        wall_time_s: t0.elapsed().as_secs_f64(),
        particle_steps_per_second: steps_run as f64 * n_total as f64 / run_wall.max(1e-9),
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
    };
    let pairs: Vec<(u64, u64)> = pair_keys
        .iter()
        .map(|k| (k >> 32, k & 0xffff_ffff))
        .collect();
    io::hdf5_out::write_final(
        &out_dir.join("final.h5"),
        &bed,
        &io::hdf5_out::Contacts {
            pairs: &pairs,
            normal_force: &normals,
        },
        &scene.config_text,
        scene.box_size.into(),
        sim.step,
        sim.time,
    )?;
    stats::write(&out_dir.join("stats.json"), &report)?;
    print_summary(&report, out_dir);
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
    println!(
        "  porosity: bed {:.4}  core {:.4}",
        b.porosity_bed, b.porosity_core
    );
    println!(
        "  coordination number: all {:.3}  core {:.3} ({} particles)",
        b.coordination_number, b.coordination_number_core, b.core_particles
    );
    if let Some((k, g)) = b.rdf.g.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) {
        println!("  RDF first peak g = {:.3} at r = {:.3} L", g, b.rdf.r[k]);
    }
    let f = &b.forces;
    println!(
        "  forces (E/L): vdW mean {:.3} std {:.3}; contact mean {:.3} std {:.3}; resultant mean {:.3} std {:.3}",
        f.vdw.mean, f.vdw.std, f.contact.mean, f.contact.std, f.resultant.mean, f.resultant.std
    );
    let pc = &r.normal_force_per_contact;
    println!(
        "  normal force per contact (E/L): mean {:.3} std {:.3}",
        pc.mean, pc.std
    );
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
