//! Shared helpers for the integration tests: scenes from the default config with
//! overrides, and small hand-built particle sets.
#![allow(dead_code)]

use granpack::config::{self, Scene};
use granpack::engine::{Simulation, Store};
use granpack::parallel::Comm;
use granpack::physics::Vec3;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn default_text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml"))
        .expect("configs/default.toml")
}

/// The default scene with `sets` applied (as `--set` would).
pub fn scene(sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let loaded =
        config::from_text(&default_text(), "default.toml", &sets).expect("valid overrides");
    Scene::new(&loaded).expect("valid scene")
}

/// A particle to put into a hand-built store.
#[derive(Clone, Copy, Debug)]
pub struct P {
    pub r: f64,
    pub x: Vec3,
    pub v: Vec3,
    pub w: Vec3,
}

pub fn p(r: f64, x: [f64; 3], v: [f64; 3]) -> P {
    P {
        r,
        x: Vec3::from(x),
        v: Vec3::from(v),
        w: Vec3::zeros(),
    }
}

pub fn sim_with(scene: Scene, parts: &[P]) -> Simulation {
    let mut store = Store::default();
    for (i, q) in parts.iter().enumerate() {
        store.push_owned(i as u64, q.r, scene.material().mass(q.r), q.x);
        store.v[i] = q.v;
        store.omega[i] = q.w;
    }
    Simulation::from_store(scene, store)
}

/// Run `n` steps, calling `f` after each.
pub fn steps(sim: &mut Simulation, n: u64, f: impl FnMut(&Simulation)) {
    sim.run(&Comm::serial(), n, f).expect("run succeeds");
}

/// Scene settings for an isolated two-body test: no walls, no gravity, never stop early.
pub const ISOLATED: [&str; 3] = [
    "contact.walls=false",
    "run.gravity=[0.0, 0.0, 0.0]",
    "run.stop_at_equilibrium=false",
];

pub fn with(base: &[&str], more: &[&str]) -> Vec<String> {
    base.iter().chain(more).map(|s| s.to_string()).collect()
}

pub fn scene_s(sets: &[String]) -> Scene {
    let v: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
    scene(&v)
}

/// The hard case of tests/dynamics.rs as a scene file: 600 spheres with Gaussian diameters
/// on a jittered 82 µm lattice (max diameter 80 µm: no overlap) collapsing onto the floor, where small spheres between large ones
/// push the dashpot stability number to ~10 and the stabilised dashpot (which reads the
/// ghosts' stability numbers) acts on contacts across the slab boundary. Slabs along z:
/// after the first rebalance the boundary runs through the middle of the collapsing bed.
pub fn hard_bed_scene(dir: &std::path::Path) -> String {
    let mut rows = String::new();
    let mut seed = 12345u64;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for n in 0..600 {
        let (i, j, k) = (n % 10, (n / 10) % 10, n / 100);
        // Diameters 20–80 µm, denser towards the middle (sum of two uniforms).
        let d = 20e-6 + 30e-6 * (uniform() + uniform());
        let a = 82e-6;
        // A little disorder (±0.9 µm, ±0.02 m/s, spin) breaks the lattice's symmetry so
        // that contacts carry tangential history.
        let mut jitter = |scale: f64| scale * (2.0 * uniform() - 1.0);
        let (jx, jy) = (jitter(0.9e-6), jitter(0.9e-6));
        let (vx, vy, vz) = (jitter(0.02), jitter(0.02), jitter(0.02));
        let (wx, wy) = (jitter(500.0), jitter(500.0));
        rows.push_str(&format!(
            "  [{d:e}, {:e}, {:e}, {:e}, {vx:e}, {vy:e}, {vz:e}, {wx:e}, {wy:e}, 0.0],\n",
            a * (i as f64 + 0.5) + jx,
            a * (j as f64 + 0.5) + jy,
            a * (k as f64 + 0.5)
        ));
    }
    let text = format!(
        "[run]\nmax_steps = 30000\nstop_at_equilibrium = false\n[particles]\ndistribution = \"explicit\"\nexplicit = [\n{rows}]\n[box]\nsize = [0.82e-3, 0.82e-3, 1.2e-3]\n[parallel]\nslab_axis = \"z\"\n"
    );
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("hard_bed.toml");
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().to_string()
}

// ---- running the binary (through mpirun) ----

pub const BIN: &str = env!("CARGO_BIN_EXE_granpack");
pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");

pub fn mpirun(n: usize, args: &[&str]) -> Output {
    mpirun_command(n, args)
        .output()
        .expect("mpirun is installed (scripts/setup.sh)")
}

/// `mpirun -n N granpack ARGS` as a command, to be started by the caller.
pub fn mpirun_command(n: usize, args: &[&str]) -> Command {
    mpirun_with(n, &[], args)
}

/// `mpirun OPTIONS -n N granpack ARGS` as a command (OPTIONS: mpirun's own, e.g. `-x VAR`).
pub fn mpirun_with(n: usize, options: &[&str], args: &[&str]) -> Command {
    let mut c = Command::new("mpirun");
    c
        // Tests run side by side: unbound, or every 1-rank job would share core 0.
        .args(["--oversubscribe", "--bind-to", "none"])
        .args(options)
        .args(["-n", &n.to_string(), BIN])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("RUST_LOG", "warn")
        .current_dir(ROOT);
    c
}

/// Run `cmd` to its end, killing it and failing the test after `secs` seconds: a fault
/// test must fail, not hang the suite, if a hang comes back.
pub fn output_within(mut cmd: Command, secs: u64, what: &str) -> Output {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the command starts");
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut b = Vec::new();
            let _ = r.read_to_end(&mut b);
            b
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let status = wait_deadline(&mut child, secs, what);
    Output {
        status,
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
    }
}

/// Start `cmd` with progress logging and wait for its first progress line (the signal
/// handler is installed before the first step): the running child and the rest of its
/// stderr, line by line.
pub fn start_logging(
    mut cmd: Command,
) -> (
    std::process::Child,
    std::io::Lines<std::io::BufReader<std::process::ChildStderr>>,
) {
    use std::io::BufRead;
    use std::process::Stdio;
    cmd.env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("the command starts");
    let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
    for line in lines.by_ref() {
        if line.unwrap().contains("step ") {
            break;
        }
    }
    (child, lines)
}

/// Wait for a child started by [`start_logging`] to end, collecting the rest of its stderr;
/// kill it and fail the test after `secs` seconds.
pub fn finish_within(
    mut child: std::process::Child,
    lines: std::io::Lines<std::io::BufReader<std::process::ChildStderr>>,
    secs: u64,
    what: &str,
) -> (Option<i32>, Vec<String>) {
    let reader = std::thread::spawn(move || lines.map_while(|l| l.ok()).collect::<Vec<_>>());
    let status = wait_deadline(&mut child, secs, what);
    (status.code(), reader.join().unwrap())
}

/// Wait for `child`; kill it and fail the test after `secs` seconds.
fn wait_deadline(
    child: &mut std::process::Child,
    secs: u64,
    what: &str,
) -> std::process::ExitStatus {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: did not finish within {secs} s (a hang)");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// `granpack ARGS` on one process in the repository, bounded: a case that used to hang
/// (endless size classes, a device read as a config) must fail its test, not stall the
/// suite.
pub fn granpack(args: &[&str]) -> Output {
    let mut c = Command::new(BIN);
    c.args(args).current_dir(ROOT);
    output_within(c, 120, &args.join(" "))
}

/// Exit 2 and exactly one line on stderr, `granpack: error: ...` containing `expect`.
pub fn assert_one_line_error(out: &Output, expect: &str, what: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{what}: exit code, stderr: {stderr}"
    );
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: one line, got {stderr}");
    assert!(
        lines[0].starts_with("granpack: error: "),
        "{what}: {stderr}"
    );
    assert!(
        lines[0].contains(expect),
        "{what}: expected `{expect}` in `{}`",
        lines[0]
    );
    assert!(!stderr.contains("panicked"), "{what}: no panic");
}

/// The lines granpack itself wrote to stderr (mpirun adds its own banner to a failed job).
pub fn granpack_lines(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| l.starts_with("granpack: "))
        .map(String::from)
        .collect()
}

/// The names in `dir`, sorted.
pub fn file_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Every file of `dir` (recursively) with its bytes, to prove a command touched nothing.
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap_or_default();
                out.push((p, bytes));
            }
        }
    }
    out.sort();
    out
}

/// A tmpfs of `bytes` at a fresh folder, unmounted when dropped. Needs root (mounting);
/// elsewhere the reason, for the test to print as it skips.
pub struct Tmpfs {
    pub dir: PathBuf,
}

impl Tmpfs {
    pub fn mount(name: &str, bytes: u64, options: &str) -> Result<Tmpfs, String> {
        // SAFETY: geteuid takes nothing and cannot fail.
        if unsafe { libc::geteuid() } != 0 {
            return Err("not root: cannot mount a small file system".into());
        }
        let dir = out_dir(&format!("tmpfs-{name}"));
        std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
        let opts = format!("size={bytes}{options}");
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &opts, "tmpfs"])
            .arg(&dir)
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok {
            let _ = std::fs::remove_dir(&dir);
            return Err(format!(
                "mount -t tmpfs -o {opts} failed (no mount permission here)"
            ));
        }
        Ok(Tmpfs { dir })
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.dir).status();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

pub fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("granpack-mpi-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Run `config` with `sets` on `n` ranks into a fresh folder; returns it.
pub fn run(n: usize, name: &str, config: &str, sets: &[&str]) -> PathBuf {
    launch(n, name, "run", config, sets)
}

/// `granpack <command> <input> --out <fresh folder> --set ...` on `n` ranks; must succeed.
pub fn launch(n: usize, name: &str, command: &str, input: &str, sets: &[&str]) -> PathBuf {
    let dir = out_dir(&format!("{name}-{n}"));
    let d = dir.to_string_lossy().to_string();
    let mut args = vec![command, input, "--out", &d];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    let out = mpirun(n, &args);
    assert!(
        out.status.success(),
        "{command} {name} on {n} ranks failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir
}

/// The `step` attribute of a granpack HDF5 file (final.h5, a checkpoint).
pub fn step_attr(path: &Path) -> u64 {
    hdf5::File::open(path)
        .unwrap()
        .attr("step")
        .unwrap()
        .read_scalar()
        .unwrap()
}

pub fn stats(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("stats.json")).unwrap()).unwrap()
}

/// The spheres of a final.h5: id, diameter, x, v, ω per row, in the file's order.
pub fn spheres(final_h5: &Path) -> Vec<(u64, f64, [f64; 9])> {
    let f = hdf5::File::open(final_h5).unwrap();
    let ids: Vec<u64> = f.dataset("particles/id").unwrap().read_raw().unwrap();
    let radius: Vec<f64> = f.dataset("particles/radius").unwrap().read_raw().unwrap();
    let v3 = |name: &str| -> Vec<f64> {
        f.dataset(&format!("particles/{name}"))
            .unwrap()
            .read_raw()
            .unwrap()
    };
    let (x, v, w) = (v3("position"), v3("velocity"), v3("angular_velocity"));
    (0..ids.len())
        .map(|k| {
            let mut row = [0.0; 9];
            for a in 0..3 {
                (row[a], row[3 + a], row[6 + a]) = (x[3 * k + a], v[3 * k + a], w[3 * k + a]);
            }
            (ids[k], 2.0 * radius[k], row)
        })
        .collect()
}

/// Every dataset of final.h5, as raw bits.
pub fn state_bits(dir: &Path) -> Vec<(String, Vec<u64>)> {
    let f = hdf5::File::open(dir.join("final.h5")).unwrap();
    let mut out = vec![(
        "id".to_string(),
        f.dataset("particles/id")
            .unwrap()
            .read_raw::<u64>()
            .unwrap(),
    )];
    for name in ["radius", "position", "velocity", "angular_velocity"] {
        let v: Vec<f64> = f
            .dataset(&format!("particles/{name}"))
            .unwrap()
            .read_raw()
            .unwrap();
        out.push((name.to_string(), v.iter().map(|x| x.to_bits()).collect()));
    }
    out
}

/// `granpack restart CHECKPOINT --out OUT --set SETS…` on one process, which must be
/// refused with exit 2; its stderr.
pub fn restart_refused(ck: &Path, out: &Path, sets: &[&str]) -> String {
    let mut c = Command::new(BIN);
    c.arg("restart").arg(ck).arg("--out").arg(out);
    for s in sets {
        c.args(["--set", s]);
    }
    let run = c.current_dir(ROOT).output().unwrap();
    let err = String::from_utf8_lossy(&run.stderr).into_owned();
    assert_eq!(run.status.code(), Some(2), "{err}");
    err
}

/// The physics figures of stats.json: everything but timings, rank count, balance,
/// traffic, the number of list rebuilds (a restart adds one), the name of the input and
/// the id of the run.
pub fn physics(mut s: serde_json::Value) -> serde_json::Value {
    let o = s.as_object_mut().unwrap();
    for k in [
        "wall_time_s",
        "particle_steps_per_second",
        "time_breakdown_s",
        "stage_times_s",
        "communication",
        "ranks",
        "load_balance",
        "neighbor_rebuilds",
        "config",
        "run_id",
    ] {
        o.remove(k);
    }
    s
}

/// final.h5 bit for bit and the physics figures of stats.json, naming what differs.
pub fn assert_same(a: &Path, b: &Path, what: &str) {
    let (sa, sb) = (state_bits(a), state_bits(b));
    for ((name, x), (_, y)) in sa.iter().zip(&sb) {
        assert_eq!(x.len(), y.len(), "{what}: {name} length");
        let diff = x.iter().zip(y).filter(|(p, q)| p != q).count();
        assert_eq!(
            diff, 0,
            "{what}: {diff} values of {name} differ in their bits"
        );
    }
    let (pa, pb) = (physics(stats(a)), physics(stats(b)));
    let differ: Vec<&String> = pa
        .as_object()
        .unwrap()
        .iter()
        .filter(|(k, v)| pb.get(k.as_str()) != Some(v))
        .map(|(k, _)| k)
        .collect();
    assert!(
        differ.is_empty(),
        "{what}: stats.json figures differ: {differ:?}"
    );
}

/// The parts' context of the default scene with `mat`, the dashpot and clipping switches,
/// the time step and the Hamaker gap range given.
pub fn part_context(
    mat: &granpack::physics::material::Material,
    damping: bool,
    clip: bool,
    dt: f64,
    h_min: f64,
    h_cut: f64,
) -> granpack::physics::PartContext {
    let mut c = scene(&[]).law.parts;
    c.material = *mat;
    c.damping = damping;
    c.clip = clip;
    c.dt = dt;
    c.settings.set_number("vdw_h_min", h_min);
    c.settings.set_number("vdw_cutoff", h_cut);
    c
}
