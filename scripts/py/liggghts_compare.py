"""granpack against LIGGGHTS 3.8 on the paper's Hertz-history packings (scripts/compare_liggghts.sh).

For each case (configs/paper/*_hertz_history.toml and a seed) both codes start from the
same spheres: granpack's initial state (a 0-step run) is written as a LIGGGHTS data file
and settled by tests/liggghts/in.packing. Measured:
- the early trajectories: positions of every sphere every `every` steps of the first
  `ntraj`, compared with granpack's checkpoints at the same steps, with granpack's default
  lever arm R and with LIGGGHTS' R - δ/2; the step at which they first differ and at which
  they part (largest difference above 1e-3 d and 0.1 d);
- the settled beds, both measured by `granpack analyse` (same code, same definitions):
  porosity and coordination number, with the seed scatter of both codes;
- the two-body impacts of tests/liggghts/ (head-on and oblique with spin) in both codes.
Results go to --work/results.json; the report is drawn by liggghts_report.py.
"""

import argparse
import glob
import json
import os
import shutil
import subprocess

import h5py
import numpy as np


def sh(args, cwd=None, env=None):
    r = subprocess.run(args, cwd=cwd, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        raise SystemExit(f"liggghts_compare: {' '.join(args[:4])}... failed:\n{r.stderr[-2000:]}")
    return r.stdout


class Study:
    def __init__(self, a):
        self.a = a
        self.bin = a.bin
        self.env = dict(os.environ, RUST_LOG="warn")

    def granpack(self, cmd, cfg, out, sets):
        args = ["mpirun", "-n", str(self.a.ranks), self.bin, cmd, cfg]
        if out:
            args += ["--out", out, "--overwrite"]
        for s in sets:
            args += ["--set", s]
        return sh(args, env=self.env)

    def initial_state(self, case, cfg, sets):
        d = os.path.join(self.a.work, case, "init")
        if not os.path.exists(os.path.join(d, "final.h5")):
            self.granpack("run", cfg, d, sets + ["run.max_steps=0"])
        return os.path.join(d, "final.h5")

    def data_file(self, h5, path, box):
        with h5py.File(h5) as f:
            ids, r, x = f["particles/id"][:], f["particles/radius"][:], f["particles/position"][:]
        with open(path, "w") as o:
            o.write(f"granpack initial state ({h5})\n\n{len(ids)} atoms\n1 atom types\n\n")
            for k, ax in enumerate("xyz"):
                o.write(f"0 {box[k]!r} {ax}lo {ax}hi\n")
            o.write("\nAtoms\n\n")
            for i, rr, p in zip(ids, r, x):
                o.write(f"{int(i) + 1} 1 {float(2 * rr)!r} 2504 {float(p[0])!r} {float(p[1])!r} {float(p[2])!r}\n")

    def liggghts(self, case, h5, box, ntraj, nrest):
        d = os.path.join(self.a.work, case, "liggghts")
        if os.path.exists(os.path.join(d, "final.txt")) and os.path.exists(os.path.join(d, "done")):
            return d
        self.run_liggghts(d, h5, box, ntraj, nrest)
        open(os.path.join(d, "done"), "w").close()
        return d

    def run_liggghts(self, d, h5, box, ntraj, nrest):
        """tests/liggghts/in.packing in a fresh folder d from granpack's initial state."""
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        self.data_file(h5, os.path.join(d, "init.data"), box)
        shutil.copy(os.path.abspath(self.a.deck), os.path.join(d, "in.packing"))
        sh(["mpirun", "-n", "1", "liggghts", "-var", "data", "init.data", "-var", "lx", repr(box[0]),
            "-var", "ly", repr(box[1]), "-var", "lz", repr(box[2]), "-var", "ntraj", str(ntraj),
            "-var", "nrest", str(nrest), "-var", "every", str(self.a.every), "-in", "in.packing",
            "-log", "log.lammps"], cwd=d)

    def liggghts_dumps(self, case, h5, box, ntraj, settled):
        """A LIGGGHTS run whose dumps of the first `ntraj` steps are there: the settling run
        while it still holds them, else a run of those steps only (same start, same deck)."""
        if glob.glob(os.path.join(settled, "dump.*.txt")):
            return settled
        d = os.path.join(self.a.work, case, "liggghts_traj")
        self.run_liggghts(d, h5, box, ntraj, 0)
        return d

    def trajectory(self, case, cfg, sets, lever, ntraj):
        d = os.path.join(self.a.work, case, f"traj_{lever}")
        if not glob.glob(os.path.join(d, "checkpoint_*.h5")):
            self.granpack("run", cfg, d, sets + [f"contact.lever_arm={lever}", f"run.max_steps={ntraj}",
                                                  f"run.checkpoint_every={self.a.every}", "run.checkpoint_keep=100000",
                                                  "run.stop_at_equilibrium=false"])
        return d

    def divergence(self, case, cfg, sets, lever, ntraj, h5, box, lig, d):
        """The trajectory measures of one lever arm, cached in traj_<lever>/divergence.json
        (the checkpoints and dumps behind them are deleted: 1.3 MB each)."""
        cache = os.path.join(self.a.work, case, f"traj_{lever}", "divergence.json")
        if os.path.exists(cache):
            with open(cache) as f:
                return json.load(f)
        traj = self.trajectory(case, cfg, sets, lever, ntraj)
        out = divergence(self.liggghts_dumps(case, h5, box, ntraj, lig), traj, d)
        with open(cache, "w") as f:
            json.dump(out, f)
        for ck in glob.glob(os.path.join(traj, "checkpoint_*")):
            os.remove(ck)
        return out

    def settled(self, case, cfg, sets):
        # The paper study's run of the same case and seed, if there is one.
        if self.a.paper_runs:
            seed = next(s.split("=")[1] for s in sets if s.startswith("run.seed="))
            p = os.path.join(self.a.paper_runs, os.path.basename(cfg)[:-5], f"seed-{seed}")
            if os.path.exists(os.path.join(p, "stats.json")) and os.path.exists(os.path.join(p, "final.h5")) \
                    and not self.a.quick:
                return p
        d = os.path.join(self.a.work, case, "granpack")
        if not os.path.exists(os.path.join(d, "stats.json")):
            self.granpack("run", cfg, d, sets)
        return d


def read_gp(path):
    with h5py.File(path) as f:
        ids, x = f["particles/id"][:], f["particles/position"][:]
    return x[np.argsort(ids)]


def read_dump(path):
    a = np.loadtxt(path, skiprows=9)
    a = a[np.argsort(a[:, 0])]
    return a[:, 2:5]


def divergence(lig, traj, d):
    rows = []
    for ck in sorted(glob.glob(os.path.join(traj, "checkpoint_*.h5"))):
        step = int(os.path.basename(ck)[11:-3])
        dump = os.path.join(lig, f"dump.{step}.txt")
        if step == 0 or not os.path.exists(dump):
            continue
        diff = np.linalg.norm(read_gp(ck) - read_dump(dump), axis=1) / d
        rows.append({"step": step, "max": float(diff.max()), "rms": float(np.sqrt((diff**2).mean())),
                     "identical": float((diff == 0).mean())})
    first = lambda cond: next((r["step"] for r in rows if cond(r)), None)
    return {"rows": rows,
            "first_difference": first(lambda r: r["max"] > 0),
            "parts_1e-3": first(lambda r: r["max"] > 1e-3),
            "parts_0.1": first(lambda r: r["max"] > 0.1)}


def analyse(st, cfg, sets, particles):
    out = sh([st.bin, "analyse", cfg, particles] + sum([["--set", s] for s in sets], []))
    return json.loads(out)


def impacts(st, quick):
    """The decks of tests/liggghts/ against `granpack collide`, both lever arms."""
    decks = os.path.dirname(os.path.abspath(st.a.deck))
    rows = []
    cases = [("pair", 0.1, 30, 0), ("wall", 0.1, 60, 2000)] if quick else [
        (w, v, th, spin) for w in ("pair", "wall") for v in (0.1, 1.0) for th in (0, 30, 60)
        for spin in (0, 2000)]
    for wall, v, th, spin in cases:
        tmp = os.path.join(st.a.work, "impacts")
        os.makedirs(tmp, exist_ok=True)
        out = sh(["liggghts", "-var", "v", str(v), "-var", "th", str(th), "-var", "w", str(spin),
                  "-in", os.path.join(decks, f"in.oblique_{wall}"), "-log", "none"], cwd=tmp)
        vx, vz, wy = [float(t) for t in next(l for l in out.splitlines() if l.startswith("RESULT")).split()[1:]]
        row = {"wall": wall == "wall", "v": v, "angle": th, "spin": spin,
               "liggghts": {"v_t": vx, "v_n": abs(vz), "spin": wy}}
        for lever in ("r_minus_half_overlap", "radius"):
            args = [st.bin, "collide", st.a.config, "--set", "contact.model=hertz_history", "--set",
                    f"contact.lever_arm={lever}", "--speed", str(v), "--angle", str(th), "--spin", str(spin)]
            if wall == "wall":
                args.append("--wall")
            r = json.loads(sh(args))
            t = np.radians(th)
            row[lever] = {"v_t": r["tangential_velocity_after_m_s"],
                          "v_n": r["normal_restitution"] * v * np.cos(t), "spin": r["spin_after"]}
        rows.append(row)
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--config", required=True, help="the default scene (for collide)")
    ap.add_argument("--deck", required=True, help="tests/liggghts/in.packing")
    ap.add_argument("--work", required=True)
    ap.add_argument("--paper-runs", default="")
    ap.add_argument("--ranks", type=int, default=1)
    ap.add_argument("--every", type=int, default=1000)
    ap.add_argument("--ntraj", type=int, default=60000)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    st = Study(a)
    q = ["particles.count=300", "box.size=[4.05e-4, 4.05e-4, 4.86e-4]", "run.max_steps=6000",
         "run.stop_at_equilibrium=false"] if a.quick else []
    seeds = [20140103, 20140104] if a.quick else [20140103, 20140104, 20140105, 20140106, 20140107]
    cases = [("mono50", s) for s in seeds]
    if not a.quick:
        cases += [(c, 20140103) for c in ("mono60", "mono70", "uniform50", "gauss50")]
    results = {"cases": {}, "impacts": impacts(st, a.quick)}
    for name, seed in cases:
        cfg = f"configs/paper/{name}_hertz_history.toml"
        sets = q + [f"run.seed={seed}"]
        case = f"{name}/seed-{seed}"
        h5 = st.initial_state(case, cfg, sets)
        with h5py.File(h5) as f:
            box = [float(b) for b in f.attrs["box_size"]]
        gp_dir = st.settled(case, cfg, sets)
        with open(os.path.join(gp_dir, "stats.json")) as f:
            steps = json.load(f)["steps"]
        ntraj = min(a.ntraj, steps)
        lig = st.liggghts(case, h5, box, ntraj, steps - ntraj)
        with h5py.File(h5) as f:
            d = 2 * float(f["particles/radius"][:].mean())
        entry = {"steps": steps, "box": box,
                 "granpack": analyse(st, cfg, sets, os.path.join(gp_dir, "final.h5")),
                 "liggghts": analyse(st, cfg, sets, os.path.join(lig, "final.txt"))}
        if seed == seeds[0] or a.quick:
            for lever in ("r_minus_half_overlap", "radius"):
                entry[f"trajectory_{lever}"] = st.divergence(case, cfg, sets, lever, ntraj, h5, box, lig, d)
        for folder in (lig, os.path.join(a.work, case, "liggghts_traj")):
            for dump in glob.glob(os.path.join(folder, "dump.*.txt")):
                os.remove(dump)
        for k in ("granpack", "liggghts"):  # keep the report small
            for drop in ("rdf", "forces", "normal_force_per_contact"):
                entry[k].pop(drop, None)
        results["cases"][case] = entry
        print(f"liggghts_compare: {case}: porosity core granpack {entry['granpack']['porosity_core']:.4f} "
              f"LIGGGHTS {entry['liggghts']['porosity_core']:.4f}, CN core "
              f"{entry['granpack']['coordination_number_core']:.3f} / "
              f"{entry['liggghts']['coordination_number_core']:.3f}", flush=True)
        with open(os.path.join(a.work, "results.json"), "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
