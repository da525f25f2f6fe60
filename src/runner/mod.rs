//! What the commands do: `check`, `run` and `restart` (load, validate, settle) here; the
//! end of a run (measure, write, summary) in [`report`]; the results folder and the run's
//! own checkpoints in [`results`]; `analyse` and `collide` in [`tools`]. The run's side
//! outputs (series.csv, trace.txt) are written by [`crate::io::series`] and
//! [`crate::io::trace`] from what the runner hands them.
//!
//! Collective on every rank: each rank reads the same scene, so input errors are seen
//! by all of them alike; rank 0 alone logs, checks the output folder and writes files.

mod bed_check;
mod report;
mod restart_input;
mod results;
mod tools;

use restart_input::{read_while_written, restart_folder, restart_scene};
use results::{Checkpoints, Folder, SideStart};
pub use tools::{analyse, collide};

use crate::config::scene::Distribution;
use crate::config::{self, Scene};
use crate::engine::Simulation;
use crate::error::{Error, Result};
use crate::io::series::{self, Series};
use crate::io::trace::{self, Tracer};
use crate::io::{self, checkpoint, FolderUse};
use crate::parallel::Comm;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

pub fn load_scene(path: &str, sets: &[String]) -> Result<Scene> {
    let loaded = config::load(path, sets)?;
    Scene::new(&loaded)
}

pub fn check(comm: &Comm, path: &str, sets: &[String]) -> Result<()> {
    let scene = agreed_scene(comm, path, sets)?;
    let bed_rows = if matches!(scene.particles.distribution, Distribution::File(_)) {
        let mut sim = Simulation::new(scene.clone(), comm)?;
        bed_check::rows(bed_check::admit(comm, &mut sim)?.as_ref())
    } else {
        Vec::new()
    };
    comm.agree(if comm.is_root() {
        let mut text = format!("{path}: valid scene\n");
        let mut rows = scene.derived_report();
        if let Some(set) = &scene.species {
            rows.extend(set.rows());
        }
        rows.extend(report::size_rows(&scene));
        rows.extend(bed_rows);
        rows.extend(scene.insertion_rows());
        let w = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
        for (k, v) in rows {
            text += &format!("  {k:<w$}  {v}\n");
        }
        io::print_stdout(&text)
    } else {
        Ok(())
    })
}

/// The scene, one verdict on every rank: a bed file or a size table that one rank cannot
/// read (a file on one node only) fails the job on all, with that rank's message.
fn agreed_scene(comm: &Comm, path: &str, sets: &[String]) -> Result<Scene> {
    let scene = load_scene(path, sets);
    comm.agree_on(&scene)?;
    scene
}

/// `out/<config name>`: refused where the name would not make a folder of its own
/// (`...toml` gives the stem `..`, and `out/..` is the current folder).
fn default_out(path: &str) -> Result<PathBuf> {
    let stem = Path::new(path)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    if stem.is_empty() || stem.chars().all(|c| c == '.') {
        return Err(Error::input(format!(
            "{path}: the config's name gives no results folder (out/{stem}); give one with --out DIR"
        )));
    }
    Ok(Path::new("out").join(stem))
}

fn check_ranks(comm: &Comm, scene: &Scene, source: &str) -> Result<()> {
    let max_ranks = scene.max_ranks();
    if comm.size as usize > max_ranks {
        return Err(Error::input(format!(
            "{source}: {} ranks are more than the box can be cut into along {} ({max_ranks} slabs: one mean diameter each); use at most {max_ranks} ranks or another parallel.slab_axis",
            comm.size,
            ["x", "y", "z"][scene.parallel.axis]
        )));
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
    let scene = agreed_scene(comm, path, sets)?;
    check_ranks(comm, &scene, path)?;
    let out_dir = match out {
        Some(o) => PathBuf::from(o),
        None => default_out(path)?,
    };
    let t0 = Instant::now();
    // The initial state before the folder: a bed that cannot be placed, or a bed file
    // that is refused, writes nothing.
    let mut sim = Simulation::new(scene, comm)?;
    bed_check::admit(comm, &mut sim)?;
    // Disk a run needs before its first checkpoint: one checkpoint of the scene.
    let need = config::checkpoint_bytes(&sim.scene);
    let run_id = results::new_run_id(comm);
    let request = results::FolderRequest {
        out_dir: &out_dir,
        overwrite,
        usage: FolderUse::Fresh,
        need_bytes: need,
        command: "run",
    };
    let folder = results::prepare(comm, &request, run_id, SideStart::Fresh)?;
    let job = Job {
        path,
        out_dir: &out_dir,
        replaces: overwrite,
        run_id,
        input: None,
    };
    settle(comm, sim, job, folder, t0)
}

/// Settings a restart may change: they do not touch the physics of the trajectory.
pub const RESTART_KEYS: [&str; 10] = [
    "run.max_steps",
    "run.log_every",
    "run.stop_at_equilibrium",
    "run.trace_ids",
    "run.checkpoint_every",
    "run.checkpoint_interval",
    "run.checkpoint_keep",
    "run.checkpoint_timeout",
    "neighbor.block_size",
    "neighbor.sum_window",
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
    let ck = checkpoint::read(path).map_err(|e| read_while_written(path, e));
    comm.agree_on(&ck)?;
    let ck = ck?;
    let read_time = t0.elapsed().as_secs_f64();
    let scene = restart_scene(&ck, checkpoint, sets)?;
    comm.agree(checkpoint::validate(&ck, &scene, path))?;
    check_ranks(comm, &scene, checkpoint)?;
    let (out_dir, usage) = restart_folder(path, out);
    let start = match usage {
        FolderUse::Continue => SideStart::Continue {
            step: ck.header.step,
            mode: ck.header.side_outputs,
        },
        FolderUse::Fresh => SideStart::Fresh,
    };
    // A restart continues its run (a file written before runs had ids starts one).
    let run_id = match ck.header.run_id {
        0 => results::new_run_id(comm),
        id => id,
    };
    // Disk a run needs before its first checkpoint: one checkpoint of the scene.
    let need = config::checkpoint_bytes(&scene);
    let request = results::FolderRequest {
        out_dir: &out_dir,
        overwrite,
        usage,
        need_bytes: need,
        command: "restart",
    };
    let folder = results::prepare(comm, &request, run_id, start)?;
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
    let job = Job {
        path: checkpoint,
        out_dir: &out_dir,
        // Into another folder with --overwrite, or continuing a run that replaces the
        // run before it in its folder.
        replaces: overwrite && usage == FolderUse::Fresh
            || folder.mode == crate::state::SideOutputs::Replacing,
        run_id,
        input: crate::files::space::file_id(path),
    };
    settle(comm, sim, job, folder, t0)
}

/// What a settling job is: its input (a config or a checkpoint) and its folder.
struct Job<'a> {
    path: &'a str,
    out_dir: &'a Path,
    /// A job that replaces an earlier run (a fresh run with --overwrite, or its
    /// restart): once its results are in place, the other runs' checkpoints are removed.
    replaces: bool,
    /// The run's id (kept by its restarts).
    run_id: u64,
    /// A restart's input file (device, inode), never replaced or removed.
    input: Option<crate::files::space::FileId>,
}

/// Steps between wall-clock checks for `run.checkpoint_interval`.
const CLOCK_CHECK_STEPS: u64 = 100;

/// Run `sim` to equilibrium or `run.max_steps`, with checkpoints, then measure and write.
/// The folder stays the job's (locked) until it returns.
fn settle(comm: &Comm, sim: Simulation, job: Job, folder: Folder, t0: Instant) -> Result<()> {
    let mut settling = Settling::start(comm, sim, &job, folder, t0)?;
    settling.step_to_end()?;
    settling.finish(job.replaces, job.run_id)
}

/// A run being settled: the simulation, its checkpoints and outputs, and its clocks.
struct Settling<'a> {
    comm: &'a Comm,
    sim: Simulation,
    scene: Scene,
    /// The config (or checkpoint) the run was started from, and its results folder.
    path: &'a str,
    out_dir: &'a Path,
    log_every: u64,
    checkpoints: Checkpoints,
    progress: Progress,
    tracer: Tracer,
    series: Series,
    folder: Folder,
    /// When the command started; the first step and the wall clock of the stepping.
    t0: Instant,
    first_step: u64,
    t_run: Instant,
    last_checkpoint: Instant,
}

impl<'a> Settling<'a> {
    /// Log the run, install the stop signals, open series.csv and trace.txt.
    fn start(
        comm: &'a Comm,
        mut sim: Simulation,
        job: &Job<'a>,
        folder: Folder,
        t0: Instant,
    ) -> Result<Settling<'a>> {
        let (path, out_dir) = (job.path, job.out_dir);
        let scene = sim.scene.clone();
        let n_total = comm.sum_u64(sim.store.n_owned as u64);
        let log_every = log_every(&scene);
        log_start(comm, &sim, n_total, path, out_dir);
        sim.stop_flag = Some(stop_on_signals()?);
        sim.report_every = log_every;
        let run = &scene.config.run;
        let checkpoints = Checkpoints::new(
            out_dir,
            run.checkpoint_keep as usize,
            run.checkpoint_timeout,
            (job.run_id, folder.mode),
            job.input,
        );
        let t_run = Instant::now();
        let first_step = sim.step;
        let progress = Progress::new(n_total, scene.run.max_steps, sim.step);
        let last_checkpoint = Instant::now();
        let (tracer, series) = open_side_outputs(comm, &scene, &folder)?;
        // The steps between reports read the state only to trace particles.
        sim.reports_only = !tracer.is_active();
        Ok(Settling {
            comm,
            sim,
            scene,
            path,
            out_dir,
            log_every,
            checkpoints,
            progress,
            tracer,
            series,
            folder,
            t0,
            first_step,
            t_run,
            last_checkpoint,
        })
    }

    /// Step until `run.max_steps` or equilibrium (if it stops the run), in chunks that end
    /// at each wall-clock check and each checkpoint due by step count.
    fn step_to_end(&mut self) -> Result<()> {
        while let Some(target) = self.next_target() {
            self.advance_to(target)?;
            if self.sim.interrupted {
                return Err(self.checkpoint_on_signal()?);
            }
            self.checkpoint_if_due()?;
        }
        Ok(())
    }

    /// The step the next chunk ends at; `None` once the run is over.
    fn next_target(&self) -> Option<u64> {
        let (step, max_steps) = (self.sim.step, self.scene.run.max_steps);
        let stopped =
            self.sim.equilibrium.reached_at.is_some() && self.scene.run.stop_at_equilibrium;
        if step >= max_steps || stopped {
            return None;
        }
        let every = self.scene.config.run.checkpoint_every;
        let mut target = (step + CLOCK_CHECK_STEPS).min(max_steps);
        if let Some(k) = step.checked_div(every) {
            target = target.min((k + 1) * every);
        }
        Some(target)
    }

    /// Run to `target`, tracing every step and reporting progress every `log_every`.
    fn advance_to(&mut self, target: u64) -> Result<()> {
        let (comm, log_every, max_steps) = (self.comm, self.log_every, self.scene.run.max_steps);
        let (tracer, progress, series) = (&mut self.tracer, &mut self.progress, &mut self.series);
        self.sim.run(comm, target - self.sim.step, |s| {
            tracer.record(comm, s.step, &traced(s));
            if s.step % log_every == 0 || s.step == max_steps {
                progress.report(comm, s, series);
            }
        })
    }

    /// A stop signal: a checkpoint of the finished step, and the error the run ends with
    /// (it says how to go on).
    fn checkpoint_on_signal(&mut self) -> Result<Error> {
        let ck = self.checkpoints.save(self.comm, &self.sim)?;
        // latest.h5, if it names this checkpoint (a restart's input kept as a regular
        // file of that name does not).
        let latest = self.out_dir.join(checkpoint::LATEST);
        let named = latest.canonicalize().ok() == ck.canonicalize().ok();
        let hint = if named { &latest } else { &ck };
        Ok(Error::Stopped(format!(
            "signal received: finished step {}, wrote {}; continue with `granpack restart {}`",
            self.sim.step,
            ck.display(),
            hint.display()
        )))
    }

    /// A checkpoint when `run.checkpoint_every` or `run.checkpoint_interval` says one is
    /// due (the clock: the slowest rank's, so that all ranks decide alike).
    fn checkpoint_if_due(&mut self) -> Result<()> {
        let (comm, run) = (self.comm, &self.scene.config.run);
        let step = self.sim.step;
        let due_steps = run.checkpoint_every > 0 && step % run.checkpoint_every == 0;
        let due_clock = run.checkpoint_interval > 0.0
            && comm.max(self.last_checkpoint.elapsed().as_secs_f64()) >= run.checkpoint_interval;
        if (due_steps || due_clock) && step < self.scene.run.max_steps {
            self.checkpoints.save(comm, &self.sim)?;
            self.last_checkpoint = Instant::now();
        }
        Ok(())
    }

    /// The end of the run: final checkpoint, last progress line, final.h5 and stats.json,
    /// and one verdict on all of them.
    fn finish(mut self, replaces: bool, run_id: u64) -> Result<()> {
        let comm = self.comm;
        // A restart that ran no step (max_steps already reached) has no neighbor list,
        // ghosts or merged pair histories yet; zero steps build them and change nothing else.
        self.sim.run(comm, 0, |_| {})?;
        // The results do not depend on the final checkpoint: if it cannot be written (a
        // full disk), final.h5 and stats.json are still tried, and the run reports both.
        let final_checkpoint = self.checkpoints.save(comm, &self.sim).map(|_| ());
        // The last progress line and series.csv row are the state stats.json reports.
        self.progress.report(comm, &self.sim, &mut self.series);
        let series_written = comm.agree(self.series.finish().and(self.tracer.finish()));
        self.log_equilibrium();
        let info = report::RunInfo {
            config: self.path,
            out: self.out_dir,
            t0: self.t0,
            steps_run: self.sim.step - self.first_step,
            run_wall: self.t_run.elapsed().as_secs_f64(),
            setup: (self.t_run - self.t0).as_secs_f64(),
            run_id,
            // Renamed with the results even if a row could not be written (the verdict
            // says so): the earlier run's series does not belong beside them.
            side: match &self.folder.side {
                Some(plan) => plan.changes(self.out_dir, self.tracer.is_active()),
                None => Vec::new(),
            },
        };
        let results = report::finish(comm, &mut self.sim, &info);
        let verdict = verdict([final_checkpoint, series_written], results);
        if verdict.is_ok() && replaces {
            self.checkpoints.remove_foreign(comm);
        }
        verdict
    }

    /// Rank 0: whether, and at which step, the bed reached static equilibrium.
    fn log_equilibrium(&self) {
        if self.comm.is_root() {
            match self.sim.equilibrium.reached_at {
                Some(st) => log::info!("static equilibrium at step {st}"),
                None => log::warn!("no static equilibrium within {} steps", self.sim.step),
            }
            if let Some(p) = self.sim.pouring.as_ref().filter(|p| !p.done()) {
                log::warn!(
                    "poured {} of {} spheres by step {} (a bed is not settled before the last is in)",
                    p.inserted,
                    p.diameters.len(),
                    self.sim.step
                );
            }
        }
    }
}

/// The run's first line (rank 0): what is run, from which step to which, and where to.
fn log_start(comm: &Comm, sim: &Simulation, n_total: u64, path: &str, out_dir: &Path) {
    if comm.is_root() {
        let scene = &sim.scene;
        log::info!(
            "{}: {} particles, model {}, dt {:.3e} s, steps {} to {}, output {}",
            path,
            n_total,
            &scene.law.model_name,
            scene.dt(),
            sim.step,
            scene.run.max_steps,
            out_dir.display()
        );
    }
}

/// Steps between progress lines: `run.log_every`, or by default 50 lines a run (at most
/// one per 1000 steps).
fn log_every(scene: &Scene) -> u64 {
    if scene.run.log_every > 0 {
        scene.run.log_every
    } else {
        (scene.run.max_steps / 50).max(1000)
    }
}

/// SIGTERM, SIGUSR1 and SIGINT (Ctrl-C without mpirun, which forwards it as TERM) set
/// the flag the step loop stops at. A second Ctrl-C while the step and checkpoint finish
/// ends the process at once (exit 130), as a user pressing it twice expects.
fn stop_on_signals() -> Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
    let stop = Arc::new(AtomicBool::new(false));
    let cannot = |e: std::io::Error| Error::run(format!("cannot install the signal handler: {e}"));
    // Registered first, so that it sees the flag before this signal sets it.
    signal_hook::flag::register_conditional_shutdown(SIGINT, 130, stop.clone()).map_err(cannot)?;
    for sig in [SIGTERM, SIGUSR1, SIGINT] {
        signal_hook::flag::register(sig, stop.clone()).map_err(cannot)?;
    }
    Ok(stop)
}

/// trace.txt and series.csv where the folder's plan puts them.
fn open_side_outputs(comm: &Comm, scene: &Scene, folder: &Folder) -> Result<(Tracer, Series)> {
    // Rank 0 alone opens these: every rank learns whether it could.
    let plan = folder.side.as_ref();
    let tracer = Tracer::new(comm, &scene.run.trace_ids, plan.map(|p| &p.trace));
    let series = Series::open(comm, plan.map(|p| &p.series));
    let both = tracer.as_ref().map(|_| ()).and(series.as_ref().map(|_| ()));
    comm.agree(both.map_err(Clone::clone))?;
    Ok((tracer?, series?))
}

/// What the tracer reads of this rank's particles.
fn traced(s: &Simulation) -> trace::Particles<'_> {
    trace::Particles {
        id: &s.store.id[..s.store.n_owned],
        force: &s.store.force,
        torque: &s.store.torque,
        velocity: &s.store.v,
        pair_keys: &s.nlist.keys,
        pair_history: &s.nlist.history,
        history_width: s.nlist.width,
    }
}

/// The run's verdict: the results' own error, or what else was lost (`side`: the final
/// checkpoint, series.csv) beside results that were tried regardless.
fn verdict(side: [Result<()>; 2], results: Result<()>) -> Result<()> {
    let lost: Vec<String> = side
        .into_iter()
        .filter_map(|r| r.err().map(|e| e.to_string()))
        .collect();
    match (lost.is_empty(), results) {
        (true, results) => results,
        (false, Ok(())) => Err(Error::run(format!(
            "{}; final.h5 and stats.json were written",
            lost.join("; ")
        ))),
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
        series.record(&series::Row {
            step: s.step,
            time: s.time,
            kinetic_energy: ke,
            max_speed: s.totals.max_speed,
            moving: s.totals.moving,
            contacts,
        });
        if comm.is_root() {
            let dt_wall = self.last.1.elapsed().as_secs_f64().max(1e-9);
            let done = s.step.saturating_sub(self.last.0);
            // No step since the last line (a restart that runs none): no rate to tell.
            let pace = if done == 0 {
                "no step since the last line".to_string()
            } else {
                let rate = done as f64 * self.n_total as f64 / dt_wall;
                let left =
                    self.max_steps.saturating_sub(s.step) as f64 * self.n_total as f64 / rate;
                format!("{rate:.3e} particle-steps/s  left {left:.0} s")
            };
            log::info!(
                "step {:>9}  t {:.4e} s  KE {:.3e} J  vmax {:.3e} m/s  moving {:>6}  contacts {:>7}  {pace}",
                s.step,
                s.time,
                ke,
                s.totals.max_speed,
                s.totals.moving,
                contacts,
            );
        }
        self.last = (s.step, Instant::now());
    }
}
