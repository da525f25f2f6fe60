//! Checkpoints and restarts: the continued run is bit-identical to the uninterrupted one
//! on any rank count; signals and a crash during a write lose nothing; bad files are
//! refused with one line and exit 2, touching no file.

mod common;
use common::{assert_same, hard_bed_scene, launch, out_dir, run, BIN, ROOT};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn checkpoint(dir: &Path, step: u64) -> String {
    dir.join(format!("checkpoint_{step:010}.h5"))
        .to_string_lossy()
        .to_string()
}

fn restart(n: usize, name: &str, ck: &str, sets: &[&str]) -> PathBuf {
    launch(n, name, "restart", ck, sets)
}

#[test]
fn restart_continues_bit_identically_on_any_rank_count() {
    // The OpenMM pattern on the hard bed (dense contacts, tangential and wall histories,
    // the stabilised dashpot): 24000 steps straight against 12000 + checkpoint + 12000.
    let scenes = out_dir("ck-scene");
    let scene = hard_bed_scene(&scenes);
    let straight = run(2, "ck-straight", &scene, &["run.max_steps=24000"]);
    for (first, second) in [(2, 2), (2, 1), (1, 2)] {
        let half = run(
            first,
            &format!("ck-half{first}"),
            &scene,
            &["run.max_steps=12000"],
        );
        let ck = checkpoint(&half, 12000);
        let pairs = hdf5::File::open(&ck)
            .unwrap()
            .dataset("contacts/pair_ids")
            .unwrap()
            .shape()[0];
        assert!(
            pairs > 20,
            "the checkpoint holds contact histories ({pairs})"
        );
        let cont = restart(
            second,
            &format!("ck-cont{first}{second}"),
            &ck,
            &["run.max_steps=24000"],
        );
        assert_same(
            &straight,
            &cont,
            &format!("checkpoint on {first} ranks, restart on {second}"),
        );
        for d in [half, cont] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
    for d in [straight, scenes] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn tangential_forces_continue_unchanged_after_a_restart() {
    // The sliding pair: checkpoint at step 1500 while the pair is in contact and its
    // tangential history is non-zero; the restarted trace (force, torque, velocity and
    // pair history, exact bits) continues the straight one line for line.
    let scene = "tests/scenes/sliding_pair.toml";
    let straight = run(1, "pair-straight", scene, &[]);
    let half = run(2, "pair-half", scene, &["run.max_steps=1500"]);
    let cont = restart(
        1,
        "pair-cont",
        &checkpoint(&half, 1500),
        &["run.max_steps=3000"],
    );
    let full = std::fs::read_to_string(straight.join("trace.txt")).unwrap();
    let tail = std::fs::read_to_string(cont.join("trace.txt")).unwrap();
    let expect: Vec<&str> = full
        .lines()
        .filter(|l| l.split(' ').next().unwrap().parse::<u64>().unwrap() > 1500)
        .collect();
    let got: Vec<&str> = tail.lines().collect();
    assert_eq!(got.len(), expect.len());
    assert_eq!(got.len(), 4500, "3 particles × 1500 steps");
    if let Some(k) = got.iter().zip(&expect).position(|(a, b)| a != b) {
        panic!(
            "restarted trace differs at line {k}:\n{}\n{}",
            got[k], expect[k]
        );
    }
    assert_same(&straight, &cont, "sliding pair after restart");
    for d in [straight, half, cont] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Start `granpack run` (directly or through mpirun), wait for its first progress line,
/// send `signal` to the launcher, return (exit code, output folder).
fn run_and_signal(ranks: usize, signal: &str, name: &str, sets: &[&str]) -> (Option<i32>, PathBuf) {
    let dir = out_dir(name);
    let d = dir.to_string_lossy().to_string();
    let mut args: Vec<String> = Vec::new();
    if ranks > 1 {
        args.extend(["--oversubscribe", "-n", &ranks.to_string(), BIN].map(String::from));
    }
    args.extend(["run", "configs/default.toml", "--out", &d].map(String::from));
    for s in sets {
        args.push("--set".into());
        args.push(s.to_string());
    }
    let program = if ranks > 1 { "mpirun" } else { BIN };
    let mut child = Command::new(program)
        .args(&args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("RUST_LOG", "info")
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let mut lines = BufReader::new(stderr).lines();
    // The handler is installed before the first step; progress lines come after it.
    for line in lines.by_ref() {
        if line.unwrap().contains("step ") {
            break;
        }
    }
    let status = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let rest: Vec<String> = lines.map_while(|l| l.ok()).collect();
    let code = child.wait().unwrap().code();
    assert!(
        rest.iter()
            .any(|l| l.contains("granpack: stopped: signal received")),
        "no stop message: {rest:?}"
    );
    (code, dir)
}

#[test]
fn sigterm_and_sigusr1_write_a_checkpoint_the_run_completes_from() {
    let sets = [
        "particles.count=1500",
        "run.max_steps=20000",
        "run.log_every=200",
    ];
    let straight = run(1, "sig-straight", "configs/default.toml", &sets);
    for (ranks, signal) in [(1, "TERM"), (2, "USR1")] {
        let (code, dir) = run_and_signal(ranks, signal, &format!("sig-{signal}"), &sets);
        assert_eq!(
            code,
            Some(75),
            "SIG{signal} on {ranks} ranks: documented exit code"
        );
        let ck: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| {
                p.extension().is_some_and(|e| e == "h5")
                    && p.to_string_lossy().contains("checkpoint_")
            })
            .collect();
        assert_eq!(ck.len(), 1, "one checkpoint: {ck:?}");
        assert!(
            !dir.join("stats.json").exists(),
            "an interrupted run writes no final results"
        );
        let cont = restart(
            ranks,
            &format!("sig-cont-{signal}"),
            &ck[0].to_string_lossy(),
            &[],
        );
        assert_same(&straight, &cont, &format!("SIG{signal}, restarted"));
        for d in [dir, cont] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
    let _ = std::fs::remove_dir_all(straight);
}

#[test]
fn a_crash_during_a_checkpoint_write_leaves_the_previous_one_loadable() {
    let sets = [
        "particles.count=1000",
        "run.max_steps=3000",
        "run.checkpoint_every=1000",
        "run.checkpoint_interval=0",
    ];
    let straight = run(1, "fault-straight", "configs/default.toml", &sets);
    let dir = out_dir("fault");
    let d = dir.to_string_lossy().to_string();
    let mut args = vec!["run", "configs/default.toml", "--out", &d];
    for s in &sets {
        args.push("--set");
        args.push(s);
    }
    let out = Command::new("mpirun")
        .args(["--oversubscribe", "-n", "2", BIN])
        .args(&args)
        .env("GRANPACK_FAULT", "abort-during-checkpoint:2000")
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .current_dir(ROOT)
        .output()
        .unwrap();
    assert!(!out.status.success(), "the injected fault kills the run");
    let ck1000 = checkpoint(&dir, 1000);
    assert!(
        Path::new(&ck1000).exists(),
        "the previous checkpoint is intact"
    );
    assert!(
        !Path::new(&checkpoint(&dir, 2000)).exists(),
        "the broken one never got its final name"
    );
    assert!(
        dir.join("checkpoint_0000002000.h5.tmp").exists(),
        "it died mid-write"
    );
    let cont = restart(2, "fault-cont", &ck1000, &[]);
    assert_same(&straight, &cont, "restart after the crash");
    for d in [straight, dir, cont] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_checkpoints_are_refused_and_touch_nothing() {
    let good_dir = run(
        1,
        "bad-src",
        "configs/default.toml",
        &["particles.count=200", "run.max_steps=100"],
    );
    let good = checkpoint(&good_dir, 100);
    let work = out_dir("bad-files");
    std::fs::create_dir_all(&work).unwrap();
    let file = |n: &str| work.join(n).to_string_lossy().to_string();
    // Truncated, not HDF5, wrong version, another model.
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(file("truncated.h5"), &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(file("text.h5"), "granpack checkpoint? no\n").unwrap();
    for (name, attr, value) in [
        ("version.h5", "format_version", "99"),
        ("model.h5", "model", "hertz_history"),
    ] {
        std::fs::copy(&good, file(name)).unwrap();
        let f = hdf5::File::open_rw(file(name)).unwrap();
        f.delete_attr(attr).unwrap();
        if attr == "format_version" {
            f.new_attr::<u64>()
                .create(attr)
                .unwrap()
                .write_scalar(&value.parse::<u64>().unwrap())
                .unwrap();
        } else {
            let v: hdf5::types::VarLenUnicode = value.parse().unwrap();
            f.new_attr::<hdf5::types::VarLenUnicode>()
                .create(attr)
                .unwrap()
                .write_scalar(&v)
                .unwrap();
        }
    }
    let results = std::fs::read(good_dir.join("stats.json")).unwrap();
    let cases = [
        (file("missing.h5"), "no such checkpoint file"),
        (file("truncated.h5"), "not a readable HDF5 file"),
        (file("text.h5"), "not a readable HDF5 file"),
        (
            file("version.h5"),
            "checkpoint format version 99, this granpack reads version 1",
        ),
        (
            file("model.h5"),
            "inconsistent checkpoint: it was written by model hertz_history",
        ),
    ];
    let g = good_dir.to_string_lossy().to_string();
    for (path, expect) in &cases {
        // Into the folder of an earlier run, with --overwrite: still nothing may change.
        // (Started directly: mpirun adds its own banner to a failing job's output.)
        let out = Command::new(BIN)
            .args(["restart", path, "--out", &g, "--overwrite"])
            .current_dir(ROOT)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{path}: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{path}: one line: {err}");
        assert!(
            lines[0].contains(expect),
            "{path}: expected `{expect}` in {err}"
        );
        assert!(!err.contains("panicked"));
    }
    // A restart may not change the physics.
    let out = Command::new(BIN)
        .args(["restart", &good, "--set", "material.sliding_friction=0.5"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("a restart cannot change `material.sliding_friction`"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(good_dir.join("stats.json")).unwrap(),
        results,
        "results untouched"
    );
    assert!(Path::new(&good).exists(), "the checkpoint is still there");
    for d in [good_dir, work] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn final_and_checkpoint_files_have_xdmf_sidecars() {
    let dir = run(
        2,
        "xdmf",
        "configs/default.toml",
        &["particles.count=200", "run.max_steps=100"],
    );
    for stem in ["final", "checkpoint_0000000100"] {
        let xmf = std::fs::read_to_string(dir.join(format!("{stem}.xmf"))).unwrap();
        assert!(
            xmf.contains(&format!("{stem}.h5:/particles/position")),
            "{xmf}"
        );
        assert!(xmf.contains("NumberOfElements=\"200\""));
    }
    let _ = std::fs::remove_dir_all(dir);
}
