//! What the commands do: `check`, `run` and `restart` (load, validate, settle) here; the
//! end of a run (measure, write, summary) in [`report`]; the results folder and the run's
//! own checkpoints in [`results`]; `analyse` and `collide` in [`tools`]; the run's side
//! outputs (series.csv, trace.txt) in [`outputs`].
//!
//! Collective on every rank: each rank reads the same scene, so input errors are seen
//! by all of them alike; rank 0 alone logs, checks the output folder and writes files.

mod outputs;
mod report;
mod results;
mod tools;

use outputs::{Series, Tracer};
use results::Checkpoints;
pub use tools::{analyse, collide};

use crate::config::{self, Scene};
use crate::engine::Simulation;
use crate::error::{Error, Result};
use crate::io::{checkpoint, FolderUse};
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

/// Disk a run needs before its first checkpoint: one checkpoint of the scene with about
/// three pair histories per particle (a settled bed's contacts).
fn checkpoint_need(scene: &Scene) -> u64 {
    let n = scene.count as u64;
    checkpoint::estimated_bytes(n, 3 * n, scene.history_width(), scene.config_text.len())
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
    let need = checkpoint_need(&scene);
    results::prepare(comm, &out_dir, overwrite, FolderUse::Fresh, need)?;
    let t0 = Instant::now();
    let sim = Simulation::new(scene, comm)?;
    settle(comm, sim, path, &out_dir, overwrite, t0)
}

/// Settings a restart may change: they do not touch the physics of the trajectory.
pub const RESTART_KEYS: [&str; 8] = [
    "run.max_steps",
    "run.log_every",
    "run.stop_at_equilibrium",
    "run.trace_ids",
    "run.checkpoint_every",
    "run.checkpoint_interval",
    "run.checkpoint_keep",
    "run.checkpoint_timeout",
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
    // Every rank reads the file itself: one verdict, so that a rank that could not read
    // it (out of memory, a stale network mount) cannot leave the others waiting.
    let ck = checkpoint::read(path);
    comm.agree_on(&ck)?;
    let ck = ck?;
    let read_time = t0.elapsed().as_secs_f64();
    for spec in sets {
        let key = spec.split_once('=').map(|(k, _)| k.trim()).unwrap_or(spec);
        if !RESTART_KEYS.contains(&key) {
            // An unknown key or a malformed --set gets its own message first.
            config::from_text(&ck.header.config, checkpoint, std::slice::from_ref(spec))?;
            return Err(Error::input(format!(
                "--set {key}: a restart cannot change `{key}`, it would change the physics of the run (allowed: {})",
                RESTART_KEYS.join(", ")
            )));
        }
    }
    let loaded = config::from_text(&ck.header.config, checkpoint, sets)?;
    let scene = Scene::new(&loaded)?;
    comm.agree(checkpoint::validate(&ck, &scene, path))?;
    check_ranks(comm, &scene, checkpoint)?;
    let own_dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let out_dir = out.map(PathBuf::from).unwrap_or_else(|| own_dir.clone());
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    let usage = if same(&out_dir, &own_dir) {
        FolderUse::Continue
    } else {
        FolderUse::Fresh
    };
    results::prepare(comm, &out_dir, overwrite, usage, checkpoint_need(&scene))?;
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
    settle(
        comm,
        sim,
        checkpoint,
        &out_dir,
        overwrite && usage == FolderUse::Fresh,
        t0,
    )
}

/// Steps between wall-clock checks for `run.checkpoint_interval`.
const CLOCK_CHECK_STEPS: u64 = 100;

/// Run `sim` to equilibrium or `run.max_steps`, with checkpoints, then measure and write.
/// `replaces` (a fresh run with --overwrite): once this run's results are in place, the
/// earlier run's checkpoints are removed.
fn settle(
    comm: &Comm,
    mut sim: Simulation,
    path: &str,
    out_dir: &Path,
    replaces: bool,
    t0: Instant,
) -> Result<()> {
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
            &scene.model_name,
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
    let mut checkpoints = Checkpoints::new(
        out_dir,
        run.checkpoint_keep as usize,
        run.checkpoint_timeout,
    );
    let t_run = Instant::now();
    let first_step = sim.step;
    let fresh = sim.step == 0;
    let mut progress = Progress::new(n_total, max_steps, sim.step);
    let mut last_checkpoint = Instant::now();
    // Rank 0 alone opens these: every rank learns whether it could.
    let tracer = Tracer::new(comm, &scene.trace_ids, out_dir, fresh);
    let series = Series::open(comm, out_dir, fresh);
    let both = tracer.as_ref().map(|_| ()).and(series.as_ref().map(|_| ()));
    comm.agree(both.map_err(Clone::clone))?;
    let (mut tracer, mut series) = (tracer?, series?);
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
                progress.report(comm, s, &mut series);
            }
        })?;
        if sim.interrupted {
            let ck = checkpoints.save(comm, &sim)?;
            return Err(Error::Stopped(format!(
                "signal received: finished step {}, wrote {}; continue with `granpack restart {}`",
                sim.step,
                ck.display(),
                out_dir.join(checkpoint::LATEST).display()
            )));
        }
        let due_steps = run.checkpoint_every > 0 && sim.step % run.checkpoint_every == 0;
        let due_clock = run.checkpoint_interval > 0.0
            && comm.max(last_checkpoint.elapsed().as_secs_f64()) >= run.checkpoint_interval;
        if (due_steps || due_clock) && sim.step < max_steps {
            checkpoints.save(comm, &sim)?;
            last_checkpoint = Instant::now();
        }
    }
    // A restart that ran no step (max_steps already reached) has no neighbor list, ghosts
    // or merged pair histories yet; zero steps build them and change nothing else.
    sim.run(comm, 0, |_| {})?;
    // The results do not depend on the final checkpoint: if it cannot be written (a full
    // disk), final.h5 and stats.json are still tried, and the run reports both.
    let final_checkpoint = checkpoints.save(comm, &sim);
    // The last progress line and series.csv row are the state stats.json reports.
    progress.report(comm, &sim, &mut series);
    let series_written = comm.agree(series.finish());
    if comm.is_root() {
        match sim.equilibrium.reached_at {
            Some(st) => log::info!("static equilibrium at step {st}"),
            None => log::warn!("no static equilibrium within {} steps", sim.step),
        }
    }
    let info = report::RunInfo {
        config: path,
        out: out_dir,
        t0,
        steps_run: sim.step - first_step,
        run_wall: t_run.elapsed().as_secs_f64(),
    };
    let results = report::finish(comm, &mut sim, &info);
    // What else was lost; the results were tried regardless.
    let lost: Vec<String> = [final_checkpoint.map(|_| ()), series_written]
        .into_iter()
        .filter_map(|r| r.err().map(|e| e.to_string()))
        .collect();
    match (lost.is_empty(), results) {
        (true, Ok(())) => {
            if replaces {
                checkpoints.remove_foreign(comm);
            }
            Ok(())
        }
        (false, Ok(())) => Err(Error::run(format!(
            "{}; final.h5 and stats.json were written",
            lost.join("; ")
        ))),
        (true, Err(e)) => Err(e),
        (false, Err(e)) => Err(Error::run(format!(
            "{}; final.h5 and stats.json could not be written either: {e}",
            lost.join("; ")
        ))),
    }
}

/// The progress line on rank 0 and the matching row of series.csv.
struct Progress {
    n_total: u64,
    max_steps: u64,
    /// Step and wall clock of the previous line, for the rate.
    last: (u64, Instant),
    reported: Option<u64>,
}

impl Progress {
    fn new(n_total: u64, max_steps: u64, first_step: u64) -> Progress {
        Progress {
            n_total,
            max_steps,
            last: (first_step, Instant::now()),
            reported: None,
        }
    }

    /// Collective: reduces the kinetic energy and the contacts. Once per step.
    fn report(&mut self, comm: &Comm, s: &Simulation, series: &mut Series) {
        if self.reported == Some(s.step) {
            return;
        }
        self.reported = Some(s.step);
        let ke = comm.sum_f64(s.store.kinetic_energy());
        let contacts = comm.sum_u64(s.totals.last.contacts);
        series.record(s, ke, contacts);
        if comm.is_root() {
            let dt_wall = self.last.1.elapsed().as_secs_f64().max(1e-9);
            let done = s.step.saturating_sub(self.last.0) as f64;
            let rate = done * self.n_total as f64 / dt_wall;
            let left =
                self.max_steps.saturating_sub(s.step) as f64 * self.n_total as f64 / rate.max(1e-9);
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
        self.last = (s.step, Instant::now());
    }
}
