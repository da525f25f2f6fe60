"""granpack against LIGGGHTS 3.8 on powder scenes (scripts/validate_powders.sh).

Each scene of CASES is run with several seeds in both codes, one process at a time, and
both settled beds are measured by the same code (`granpack analyse`, as liggghts_compare.py
does): porosity and coordination number (core and whole bed), the layer profile, the
realised sizes and how many spheres still move at the end. Two protocols:

- "same_start": granpack draws the initial spheres (a 0-step run), they are written as a
  LIGGGHTS data file and both codes settle them for the same number of steps, the number
  granpack needed to reach static equilibrium (the deck: in.packing's interface,
  -var data/lx/ly/lz/ntraj/nrest/every; run with ntraj 0). Paired by seed.
- "poured": both codes pour the scene's [insertion] stream with their own random
  generators (granpack's seeds `seeds`, LIGGGHTS' `liggghts_seeds`), so the starts differ
  and the codes are compared over seeds only. LIGGGHTS runs a fixed number of steps: the
  most any granpack seed of the scene needed to reach equilibrium. The deck takes the
  variables of `liggghts_vars(config, box)`.

Adding a scene is one more entry in CASES plus its deck. A scene whose spheres are of
several LIGGGHTS atom types (a binary mixture with per-type material) gives `types` (a
function of the open final.h5 returning each sphere's type, 1-based, in id order) and,
where the density differs by type, `densities` (same signature); the data file then
declares that many atom types, and its deck defines the per-type material. The material
the decks hard-code (DECK_MATERIAL, or the case's own `deck_material` of the same form,
e.g. per-species keys) is checked against each scene's effective config.

Results go to --work/results.json; the report is drawn by powders_report.py.
"""

import argparse
import glob
import json
import os
import shutil
import subprocess
import sys
import time
import tomllib

import h5py
import numpy as np

sys.dont_write_bytecode = True  # no __pycache__ in scripts/py
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from liggghts_compare import Study, analyse, sh  # noqa: E402

QUICK_BOX = "box.size=[4.05e-4, 4.05e-4, 4.86e-4]"  # 300 spheres at the paper's fill


def one_type(f):
    return np.ones(len(f["particles/id"]), dtype=int)


def pour_vars(cfg, box):
    """in.pouring's variables from a monosized poured scene."""
    p, ins = cfg["particles"], cfg["insertion"]
    if p["distribution"] != "monosized" or ins["mode"] != "rate" or ins.get("mass_rate", 0) > 0:
        raise SystemExit("powders_compare: in.pouring pours one size at a rate in particles per second")
    reg, vel = ins["region"], ins["velocity"]
    v = {"lx": box[0], "ly": box[1], "lz": box[2], "d": p["mean_diameter"], "rho": p["density"],
         "n": p["count"], "rate": ins["rate"], "every": ins["every"], "dt": cfg["run"]["dt"]}
    v.update({k: reg[i] for i, k in enumerate(("xlo", "xhi", "ylo", "yhi", "zlo", "zhi"))})
    v.update({k: vel[i] for i, k in enumerate(("vx", "vy", "vz"))})
    return v


CASES = [
    {"name": "lognormal50", "protocol": "same_start",
     "title": "Lognormal about 50 µm, Hertz history, same start",
     "config": "configs/validation/lognormal50_hertz_history.toml",
     "deck": "tests/liggghts/in.packing",
     "seeds": [20140103, 20140104, 20140105],
     "quick_seeds": [20140103, 20140104],
     "quick": ["particles.count=300", QUICK_BOX, "run.max_steps=30000", "run.stop_at_equilibrium=false"],
     "types": one_type},
    {"name": "poured50", "protocol": "poured",
     "title": "Poured bed, monosized 50 µm, Hertz history",
     "config": "configs/validation/poured50_hertz_history.toml",
     "deck": "tests/liggghts/in.pouring",
     "seeds": [20140103, 20140104, 20140105],
     "liggghts_seeds": [86028121, 104395301, 122949823],
     "quick_seeds": [20140103, 20140104], "quick_liggghts_seeds": [86028121, 104395301],
     # 300 spheres, 15 every 1000 steps into the top half of the small box, 30000 steps.
     "quick": ["particles.count=300", QUICK_BOX, "insertion.rate=7.5e4",
               "insertion.region=[0.0, 4.05e-4, 0.0, 4.05e-4, 2.43e-4, 4.86e-4]",
               "run.max_steps=30000", "run.stop_at_equilibrium=false"],
     "liggghts_vars": pour_vars},
]

# What tests/liggghts/in.packing and in.pouring hard-code (the paper's Table 1, Hertz
# history, its time step; in.pouring takes dt as a variable, in.packing does not): a scene
# must have these values for the comparison to mean anything.
DECK_MATERIAL = {("material", "youngs_modulus"): 1e7, ("material", "poisson_ratio"): 0.3,
                 ("material", "restitution"): 0.95, ("material", "sliding_friction"): 0.3,
                 ("run", "gravity"): [0.0, 0.0, -9.81], ("run", "dt"): 2e-7, ("contact", "model"): "hertz_history",
                 ("contact", "walls"): True}

KEEP = ("bed_height", "porosity_bed", "porosity_core", "core_window", "coordination_number",
        "coordination_number_core", "core_particles", "analysed_particles", "contact_pairs",
        "layers", "coordination_vs_contact_factor")


class PowderStudy(Study):
    """liggghts_compare's Study (granpack runs, initial states, LIGGGHTS from a data file)
    for one case, with the data file of the case's atom types and densities."""

    def __init__(self, a, case):
        ns = argparse.Namespace(**vars(a))
        ns.deck, ns.paper_runs, ns.every = case["deck"], "", 1000
        super().__init__(ns)
        self.case = case

    def data_file(self, h5, path, box):
        with h5py.File(h5) as f:
            ids, r, x = f["particles/id"][:], f["particles/radius"][:], f["particles/position"][:]
            types = self.case.get("types", one_type)(f)
            dens = self.case["densities"](f) if "densities" in self.case else \
                np.full(len(ids), effective_config(f)["particles"]["density"])
        with open(path, "w") as o:
            o.write(f"granpack initial state ({h5})\n\n{len(ids)} atoms\n{int(types.max())} atom types\n\n")
            for k, ax in enumerate("xyz"):
                o.write(f"0 {box[k]!r} {ax}lo {ax}hi\n")
            o.write("\nAtoms\n\n")
            for i, t, rr, rho, p in zip(ids, types, r, dens, x):
                o.write(f"{int(i) + 1} {int(t)} {float(2 * rr)!r} {float(rho)!r} "
                        f"{float(p[0])!r} {float(p[1])!r} {float(p[2])!r}\n")


DEFAULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "configs", "default.toml")


def merged(base, over):
    out = dict(base)
    for k, v in over.items():
        out[k] = merged(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def effective_config(f):
    """The scene a final.h5 ran: its stored config (the file's keys and --set, bases
    merged) over the built-in defaults, which configs/default.toml lists (tests/defaults.rs)."""
    text = f.attrs["config"]
    text = text if isinstance(text, str) else text.decode()
    with open(DEFAULTS, "rb") as d:
        return merged(tomllib.load(d), tomllib.loads(text))


def check_material(cfg, where, deck_material=None):
    """Each (path, value) of deck_material (default DECK_MATERIAL) against the config; a path
    is a tuple of table keys and list indices, e.g. ("species", 1, "density")."""
    for path, want in (deck_material or DECK_MATERIAL).items():
        have = cfg
        for k in path:
            have = have[k]
        if have != want:
            raise SystemExit(f"powders_compare: {where}: {'.'.join(map(str, path))} = {have!r}, "
                             f"the LIGGGHTS deck has {want!r}")


def cached(folder, what, key):
    """The wall time of an earlier run in folder that made `what` from the same key."""
    wall, k = os.path.join(folder, "wall_s"), os.path.join(folder, "run_key.json")
    if all(os.path.exists(p) for p in (os.path.join(folder, what), wall, k)):
        with open(k) as f:
            if json.load(f) == key:
                with open(wall) as f:
                    return float(f.read())
    return None


def done(folder, key, dt):
    with open(os.path.join(folder, "wall_s"), "w") as f:
        f.write(repr(dt))
    with open(os.path.join(folder, "run_key.json"), "w") as f:
        json.dump(key, f)
    return dt


def run_granpack(st, cfg, out, sets, log):
    """`granpack run` on one rank; returns its wall time (s). An earlier run of the same
    command into out is reused."""
    args = ["mpirun", "-n", str(st.a.ranks), st.bin, "run", cfg, "--out", out, "--overwrite"]
    for s in sets:
        args += ["--set", s]
    dt = cached(out, "stats.json", args)
    if dt is not None:
        return dt
    os.makedirs(os.path.dirname(log), exist_ok=True)
    t0 = time.monotonic()
    with open(log, "w") as lf:
        r = subprocess.run(args, stdout=lf, stderr=subprocess.STDOUT, env=st.env)
    dt = time.monotonic() - t0
    if r.returncode != 0:
        raise SystemExit(f"powders_compare: granpack run into {out} failed (exit {r.returncode}); see {log}")
    return done(out, args, dt)


def run_liggghts_same_start(st, d, h5, box, steps):
    key = {"deck": st.a.deck, "start": os.path.abspath(h5), "box": box, "steps": steps}
    dt = cached(d, "final.txt", key)
    if dt is not None:
        return dt
    t0 = time.monotonic()
    st.run_liggghts(d, h5, box, 0, steps)
    dt = time.monotonic() - t0
    for dump in glob.glob(os.path.join(d, "dump.*.txt")):
        os.remove(dump)
    return done(d, key, dt)


def run_liggghts_poured(d, deck, variables):
    key = {"deck": deck, "vars": variables}
    dt = cached(d, "final.txt", key)
    if dt is not None:
        return dt
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    name = os.path.basename(deck)
    shutil.copy(deck, os.path.join(d, name))
    args = ["mpirun", "-n", "1", "liggghts"]
    for k, v in variables.items():
        args += ["-var", k, repr(v) if isinstance(v, float) else str(v)]
    t0 = time.monotonic()
    sh(args + ["-in", name, "-log", "log.lammps"], cwd=d)
    return done(d, key, time.monotonic() - t0)


# --- measures on the files (the same functions for both codes) -------------------------

def read_text_dump(path):
    """Rows of a LIGGGHTS `write_dump ... custom` sorted by id: a dict column -> array."""
    with open(path) as f:
        lines = f.read().splitlines()
    k = next(i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
    cols = lines[k].split()[2:]
    a = np.loadtxt(lines[k + 1:], ndmin=2)
    a = a[np.argsort(a[:, 0])]
    return {c: a[:, i] for i, c in enumerate(cols)}


def bed_of(path):
    """(diameters, z, speeds or None) of a granpack final.h5 or a LIGGGHTS final.txt."""
    if path.endswith(".h5"):
        with h5py.File(path) as f:
            ids = f["particles/id"][:]
            o = np.argsort(ids)
            r, x, v = f["particles/radius"][:][o], f["particles/position"][:][o], f["particles/velocity"][:][o]
        return 2 * r, x[:, 2], np.linalg.norm(v, axis=1)
    a = read_text_dump(path)
    vpath = os.path.join(os.path.dirname(path), "final_v.txt")
    speed = None
    if os.path.exists(vpath):
        v = read_text_dump(vpath)
        if not np.array_equal(v["id"], a["id"]):
            raise SystemExit(f"powders_compare: {vpath} does not hold the spheres of {path}")
        speed = np.sqrt(v["vx"] ** 2 + v["vy"] ** 2 + v["vz"] ** 2)
    return 2 * a["radius"], a["z"], speed


def quantiles(d):
    """d10, d50, d90 by number and by volume (weight d³): the smallest diameter at which
    the cumulative fraction reaches 10, 50, 90 %; means by number and D[4,3]."""
    d = np.sort(d)
    out = {}
    for label, w in (("number", np.ones_like(d)), ("volume", d ** 3)):
        c = np.cumsum(w) / w.sum()
        out[label] = {f"d{int(p * 100)}_m": float(d[min(np.searchsorted(c, p - 1e-12), len(d) - 1)])
                      for p in (0.1, 0.5, 0.9)}
        out[label]["mean_m"] = float((w * d).sum() / w.sum())
    out["count"] = int(len(d))
    out["min_m"], out["max_m"] = float(d[0]), float(d[-1])
    return out


def profile(d, z, box, dz):
    """Solid fraction of horizontal slabs [k dz, (k+1) dz) from the floor: each sphere by its
    exact volume in the slab (the spheres lie inside the box horizontally)."""
    r = d / 2
    top = float((z + r).max())
    edges = np.arange(0.0, top + dz, dz)
    h = np.clip(edges[None, :] - (z - r)[:, None], 0.0, (2 * r)[:, None])
    below = np.pi * h ** 2 * (3 * r[:, None] - h) / 3  # volume of each sphere below each edge
    vol = np.diff(below, axis=1).sum(axis=0)
    return {"z_m": ((edges[:-1] + edges[1:]) / 2).tolist(), "solid_fraction": (vol / (box[0] * box[1] * dz)).tolist()}


def measure(st, cfg_path, sets, path, box, cfg):
    """granpack analyse's figures of a bed, its sizes, its profile in slabs of a tenth of
    analyse's layers (one mean diameter of the scene: the same slabs in every seed) and the
    spheres still moving."""
    m = analyse(st, cfg_path, sets, path)
    out = {k: m[k] for k in KEEP if k in m}
    d, z, speed = bed_of(path)
    out["sizes"] = quantiles(d)
    layer = m["layers"][0]
    out["fine_profile"] = profile(d, z, box, (layer["z_hi"] - layer["z_lo"]) / 10)
    eq = cfg["equilibrium"]
    if speed is not None:
        out["moving"] = int((speed > eq["max_speed"]).sum())
        out["max_speed_m_s"] = float(speed.max())
    out["particle_file"] = os.path.relpath(path, st.a.work)
    return out, d


def log_lines(log, pattern):
    """The lines of a log that hold pattern (granpack warns of the first short insertion
    only; LIGGGHTS of each)."""
    if not os.path.exists(log):
        return []
    with open(log, errors="replace") as f:
        return [l.strip() for l in f if pattern in l]


# --- the protocols -------------------------------------------------------------------

def same_start(st, case, a, q):
    runs = []
    seeds = case["quick_seeds"] if a.quick else case["seeds"]
    for seed in seeds:
        sets = q + [f"run.seed={seed}"]
        key = f"{case['name']}/seed-{seed}"
        base = os.path.join(a.work, key)
        h5 = st.initial_state(key, case["config"], sets)
        with h5py.File(h5) as f:
            box = [float(b) for b in f.attrs["box_size"]]
            cfg = effective_config(f)
        check_material(cfg, case["config"], case.get("deck_material"))
        gp = os.path.join(base, "granpack")
        wg = run_granpack(st, case["config"], gp, sets, os.path.join(base, "granpack.log"))
        with open(os.path.join(gp, "stats.json")) as f:
            stats = json.load(f)
        steps = stats["steps"]
        lig = os.path.join(base, "liggghts")
        wl = run_liggghts_same_start(st, lig, h5, box, steps)
        g, dg = measure(st, case["config"], sets, os.path.join(gp, "final.h5"), box, cfg)
        l, dl = measure(st, case["config"], sets, os.path.join(lig, "final.txt"), box, cfg)
        d0, _, _ = bed_of(h5)
        runs.append({"seed": seed, "steps_granpack": steps, "steps_liggghts": steps, "box": box,
                     "equilibrium": stats["equilibrium"], "granpack": g, "liggghts": l,
                     "wall_s": {"granpack": wg, "liggghts": wl},
                     "rate_granpack": stats["particle_steps_per_second"],
                     "sizes_identical": bool(np.array_equal(dg, dl) and np.array_equal(dg, d0)),
                     "sizes_max_abs_diff_m": float(np.abs(dg - dl).max()),
                     "sizes_granpack_stats": {k: stats["particles"][k] for k in
                                              ("number_weighted", "volume_weighted", "target") if k in stats["particles"]}})
        report(case, runs[-1])
        yield runs


def poured(st, case, a, q):
    seeds = case["quick_seeds"] if a.quick else case["seeds"]
    lseeds = case["quick_liggghts_seeds"] if a.quick else case["liggghts_seeds"]
    gps = []
    for seed in seeds:
        sets = q + [f"run.seed={seed}"]
        base = os.path.join(a.work, case["name"], f"seed-{seed}")
        gp = os.path.join(base, "granpack")
        wg = run_granpack(st, case["config"], gp, sets, os.path.join(base, "granpack.log"))
        with open(os.path.join(gp, "stats.json")) as f:
            stats = json.load(f)
        gps.append((seed, sets, base, gp, wg, stats))
        print(f"powders_compare: {case['name']}/seed-{seed}: granpack {stats['steps']} steps, {wg:.0f} s", flush=True)
    nsteps = max(s[5]["steps"] for s in gps)
    runs = []
    for (seed, sets, base, gp, wg, stats), lseed in zip(gps, lseeds):
        with h5py.File(os.path.join(gp, "final.h5")) as f:
            box = [float(b) for b in f.attrs["box_size"]]
            cfg = effective_config(f)
        check_material(cfg, case["config"], case.get("deck_material"))
        lig = os.path.join(a.work, case["name"], f"liggghts-seed-{lseed}")
        v = case["liggghts_vars"](cfg, box)
        v.update({"seed": lseed, "nsteps": nsteps})
        wl = run_liggghts_poured(lig, case["deck"], v)
        g, _ = measure(st, case["config"], sets, os.path.join(gp, "final.h5"), box, cfg)
        l, _ = measure(st, case["config"], sets, os.path.join(lig, "final.txt"), box, cfg)
        runs.append({"seed": seed, "liggghts_seed": lseed, "steps_granpack": stats["steps"],
                     "steps_liggghts": nsteps, "box": box, "equilibrium": stats["equilibrium"],
                     "granpack": g, "liggghts": l, "wall_s": {"granpack": wg, "liggghts": wl},
                     "rate_granpack": stats["particle_steps_per_second"], "liggghts_vars": v,
                     "short_insertions": {
                         "granpack_first": (log_lines(os.path.join(base, "granpack.log"), "found no free spot") or [None])[0],
                         "liggghts": len(log_lines(os.path.join(lig, "log.lammps"), "Less insertions than requested"))}})
        report(case, runs[-1])
        yield runs


def report(case, r):
    g, l = r["granpack"], r["liggghts"]
    print(f"powders_compare: {case['name']}/seed-{r['seed']}: porosity core granpack {g['porosity_core']:.4f} "
          f"LIGGGHTS {l['porosity_core']:.4f}, CN core {g['coordination_number_core']:.3f} / "
          f"{l['coordination_number_core']:.3f}; wall {r['wall_s']['granpack']:.0f} s / "
          f"{r['wall_s']['liggghts']:.0f} s", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--ranks", type=int, default=1)
    ap.add_argument("--only", default="", help="comma-separated case names")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    a.work = os.path.abspath(a.work)
    os.makedirs(a.work, exist_ok=True)
    path = os.path.join(a.work, "results.json")
    results = {"quick": a.quick, "granpack_bin": a.bin, "cases": {}}
    if os.path.exists(path):
        with open(path) as f:
            old = json.load(f)
        if old.get("quick") == a.quick:
            results["cases"] = old.get("cases", {})
    try:
        # in the work folder: LIGGGHTS opens log.liggghts where it starts, even for -h
        results["liggghts_version"] = subprocess.run(["liggghts", "-log", "none", "-h"], capture_output=True,
                                                     text=True, timeout=30, cwd=a.work).stdout.splitlines()[0].strip()
    except Exception:  # noqa: BLE001 - a label only
        results["liggghts_version"] = "LIGGGHTS"
    results["granpack_version"] = sh([a.bin, "--version"]).strip()
    only = [s for s in a.only.split(",") if s]
    for case in CASES:
        if only and case["name"] not in only:
            continue
        st = PowderStudy(a, case)
        q = case["quick"] if a.quick else []
        with h5py.File(st.initial_state(f"{case['name']}/config", case["config"], q)) as f:
            cfg = effective_config(f)
        entry = {"title": case["title"], "protocol": case["protocol"], "config": case["config"],
                 "deck": case["deck"], "sets": q, "effective_config": cfg}
        proto = {"same_start": same_start, "poured": poured}[case["protocol"]]
        for runs in proto(st, case, a, q):
            entry["runs"] = runs
            results["cases"][case["name"]] = entry
            with open(path, "w") as f:
                json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
