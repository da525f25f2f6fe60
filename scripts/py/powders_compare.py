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

Scene C, a binary mixture (`[[species]]`), is a same-start scene whose spheres are of two
LIGGGHTS atom types: each sphere's species (granpack's particles/species, read from the
0-step run's step-0 checkpoint latest.h5 where final.h5 does not carry it) becomes its
type and its density goes into the data file; the deck's per-type material and 2x2 pair
matrices are parsed and checked against the config's species and [[pairs]]. granpack
analyse does not split by species yet, so `species_measures` (one function for both codes'
beds) computes the core porosity and each species' solid fraction in analyse's core window
(exact sphere-box volumes, checked against analyse's core porosity), the CN of each species
and per species pair (the paper's criterion |D| < contact_factor (d1+d2)/2, core spheres by
their centre, partners anywhere), the fine number fraction in analyse's layers and the
sizes of each species.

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
import hashlib
import json
import os
import resource
import shutil
import subprocess
import sys
import time
import tomllib

import h5py
import numpy as np

sys.dont_write_bytecode = True  # no __pycache__ in scripts/py
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from liggghts_compare import Study, analyse, divergence, sh  # noqa: E402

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


# --- species (scene C) -----------------------------------------------------------------

def species_of(path):
    """Each sphere's species index (int, in id order) of a granpack final.h5: its own
    particles/species where it has one, else that of the checkpoint latest.h5 beside it
    (every run writes one at its end; a 0-step run's is of step 0), matched by id."""
    with h5py.File(path) as f:
        ids = f["particles/id"][:]
        if "particles/species" in f:
            sp = f["particles/species"][:]
            return np.rint(sp[np.argsort(ids)]).astype(int)
    ck = os.path.join(os.path.dirname(path), "latest.h5")
    if not os.path.exists(ck):
        raise SystemExit(f"powders_compare: {path} carries no species and there is no {ck}")
    with h5py.File(ck) as c:
        cid, sp = c["particles/id"][:], c["particles/species"][:]
    if not np.array_equal(np.sort(cid), np.sort(ids)):
        raise SystemExit(f"powders_compare: {ck} does not hold the spheres of {path}")
    sp = sp[np.argsort(cid)]
    if np.any(sp != np.rint(sp)) or sp.min() < 0:
        raise SystemExit(f"powders_compare: {ck}: particles/species is not a 0-based index")
    return sp.astype(int)


def particle_species(cfg):
    """The particle species of a config (not the "wall"), each with its effective density and
    material ([particles] and [material] under the species' own keys)."""
    out = []
    for sp in cfg["species"]:
        if sp["name"] == "wall":
            continue
        out.append({"name": sp["name"], "fraction": sp.get("fraction"), "mass_fraction": sp.get("mass_fraction"),
                    "particles": {**cfg["particles"], **sp.get("particles", {})},
                    "material": {**cfg["material"], **sp.get("material", {})}})
    return out


def wall_material(cfg):
    w = next((sp for sp in cfg["species"] if sp["name"] == "wall"), None)
    return None if w is None else {**cfg["material"], **w.get("material", {})}


def pair_value(cfg, a, b, key):
    """A pair's restitution or friction as granpack takes it: the [[pairs]] table's where it
    gives it, else the geometric mean of the two bodies' (b may be "wall")."""
    for pr in cfg["pairs"]:
        if sorted(pr["species"]) == sorted([a, b]) and key in pr:
            return pr[key]
    mats = {sp["name"]: sp["material"] for sp in particle_species(cfg)}
    ma = mats[a]
    mb = (wall_material(cfg) or ma) if b == "wall" else mats[b]
    return float(np.sqrt(ma[key] * mb[key]))


def mixed_moduli(y1, n1, y2, n2):
    """Y* and G* of two bodies as LIGGGHTS 3.8 mixes them (global_properties.cpp)."""
    return (1.0 / ((1 - n1 ** 2) / y1 + (1 - n2 ** 2) / y2),
            1.0 / (2 * (2 - n1) * (1 + n1) / y1 + 2 * (2 - n2) * (1 + n2) / y2))


def read_deck_material(deck):
    """The per-type material of a LIGGGHTS deck: youngsModulus and poissonsRatio
    (peratomtype), coefficientRestitution and coefficientFriction (peratomtypepair, row-major)
    and the atom type of the primitive walls."""
    out, walls = {}, set()
    with open(deck) as f:
        for line in f:
            t = line.split("#")[0].split()
            if "property/global" in t:
                k = t.index("property/global")
                name, kind, vals = t[k + 1], t[k + 2], t[k + 3:]
                if kind == "peratomtype":
                    out[name] = [float(v) for v in vals]
                elif kind == "peratomtypepair":
                    n = int(vals[0])
                    out[name] = np.array([float(v) for v in vals[1:1 + n * n]]).reshape(n, n).tolist()
            if "wall/gran" in t and "primitive" in t:
                walls.add(int(t[t.index("type", t.index("primitive")) + 1]))
    if len(walls) != 1:
        raise SystemExit(f"powders_compare: {deck}: the walls are not of one atom type ({sorted(walls)})")
    out["wall_type"] = walls.pop()
    return out


def check_species_deck(cfg, where, deck):
    """The deck's per-type numbers against the config's species (type i = species i-1) and
    pairs, the walls against the "wall" species and the (i, wall type) coefficients. Returns
    the table of every pair: the values both codes use and LIGGGHTS' Y*, G*."""
    dm, sps = read_deck_material(deck), particle_species(cfg)
    n, tw = len(sps), dm["wall_type"]
    bad = []
    for key, dk in (("youngs_modulus", "youngsModulus"), ("poisson_ratio", "poissonsRatio")):
        if len(dm[dk]) != n:
            bad.append(f"{dk} has {len(dm[dk])} types, the config {n} species")
        for i, sp in enumerate(sps):
            if sp["material"][key] != dm[dk][i]:
                bad.append(f"species {sp['name']} {key} {sp['material'][key]!r}, type {i + 1} {dm[dk][i]!r}")
    wm = wall_material(cfg)
    if wm is None:
        bad.append('no "wall" species: the walls would be of each sphere\'s own material')
    else:
        for key, dk in (("youngs_modulus", "youngsModulus"), ("poisson_ratio", "poissonsRatio")):
            if wm[key] != dm[dk][tw - 1]:
                bad.append(f"wall {key} {wm[key]!r}, wall type {tw} {dm[dk][tw - 1]!r}")
    rows = []
    names = [sp["name"] for sp in sps] + ["wall"]
    for i in range(n):
        for j in range(i, n + 1):
            jt = tw if j == n else j + 1
            row = {"pair": [names[i], names[j]], "types": [i + 1, jt]}
            for key, dk in (("restitution", "coefficientRestitution"), ("sliding_friction", "coefficientFriction")):
                g, l = pair_value(cfg, names[i], names[j], key), dm[dk][i][jt - 1]
                if dm[dk][i][jt - 1] != dm[dk][jt - 1][i]:
                    bad.append(f"{dk} not symmetric at ({i + 1},{jt})")
                if g != l:
                    bad.append(f"pair {names[i]}-{names[j]} {key} {g!r}, LIGGGHTS ({i + 1},{jt}) {l!r}")
                row[key] = l
            row["liggghts_Y*"], row["liggghts_G*"] = mixed_moduli(dm["youngsModulus"][i], dm["poissonsRatio"][i],
                                                                  dm["youngsModulus"][jt - 1], dm["poissonsRatio"][jt - 1])
            rows.append(row)
    if bad:
        raise SystemExit(f"powders_compare: {where} against {deck}:\n  " + "\n  ".join(bad))
    return rows


def check_pairs(bin_, cfg_path, sets, rows):
    """granpack check's Y*, G*, e, μ_s of every pair beside the deck's (rows of
    check_species_deck)."""
    out = sh([bin_, "check", cfg_path] + sum([["--set", x] for x in sets], []))
    for row in rows:
        want = f"pair {row['pair'][0]}–{row['pair'][1]}"
        line = next((l for l in out.splitlines() if l.strip().startswith(want + " ")), None)
        if line is None:
            raise SystemExit(f"powders_compare: granpack check prints no '{want}'")
        v = line.split(want, 1)[1]
        grab = lambda tag: float(v.split(tag, 1)[1].split()[0].rstrip(","))  # noqa: E731
        row["granpack_Y*"], row["granpack_G*"] = grab("Y*"), grab("G*")
        row["granpack_restitution"], row["granpack_sliding_friction"] = grab(" e "), grab("μ_s")
    return rows


def species_types(f):
    """LIGGGHTS atom types (1-based) of an open final.h5: the species index + 1."""
    return species_of(f.filename) + 1


def species_densities(f):
    sps = particle_species(effective_config(f))
    return np.array([sps[k]["particles"]["density"] for k in species_of(f.filename)], float)


def _cap_antiderivative(x, rho):
    t = np.clip(x / rho, -1.0, 1.0)
    return 0.5 * rho ** 2 * (t * np.sqrt(1.0 - t * t) + np.arcsin(t))


def _chord_integral(a, b, c, rho):
    """∫ over [a, b] ∩ [-c, c] of sqrt(rho² - x²) dx (c <= rho)."""
    lo, hi = np.maximum(a, -c), np.minimum(b, c)
    return np.where(hi > lo, _cap_antiderivative(hi, rho) - _cap_antiderivative(lo, rho), 0.0)


def _min_integral(u, x0, x1, rho):
    """∫_{x0}^{x1} min(u, s(x)) dx with s = sqrt(rho² - x²) inside the disk, 0 outside; u >= 0."""
    w = np.sqrt(np.maximum(rho ** 2 - u ** 2, 0.0))
    lw = np.maximum(np.minimum(x1, w) - np.maximum(x0, -w), 0.0)
    return u * lw + _chord_integral(x0, x1, rho, rho) - _chord_integral(x0, x1, w, rho)


def disk_rect_area(rho, x0, x1, y0, y1):
    """Area of the disk of radius rho (an array) about the origin inside [x0,x1]×[y0,y1]:
    the chord below y is clamp(y, -s, s) + s, so the area is J(y1) - J(y0) with
    J(y) = sign(y) ∫ min(|y|, s) dx, in closed form."""
    rho = np.maximum(rho, 1e-300)
    J = lambda y: np.sign(y) * _min_integral(abs(y), x0, x1, rho)  # noqa: E731
    return J(y1) - J(y0)


_GL_U, _GL_W = np.polynomial.legendre.leggauss(32)
_GL_U, _GL_W = (_GL_U + 1) / 2, _GL_W / 2


def sphere_box_volume(c, r, lo, hi):
    """Volume of the sphere (centre c, radius r) inside the box [lo, hi]: 0, whole, or
    ∫ A(z) dz with A the exact disk-rectangle area, split at the heights where the disk's
    edge passes a face line or a corner (the kinks of A) and each piece integrated by
    32-point Gauss-Legendre after the map z = p + (q-p)(3u² - 2u³) (as granpack's
    analysis does)."""
    if np.all(c - r >= lo) and np.all(c + r <= hi):
        return 4.0 / 3.0 * np.pi * r ** 3
    if np.any(c + r <= lo) or np.any(c - r >= hi):
        return 0.0
    x0, x1, y0, y1 = lo[0] - c[0], hi[0] - c[0], lo[1] - c[1], hi[1] - c[1]
    za, zb = max(lo[2] - c[2], -r), min(hi[2] - c[2], r)
    ks = [za, zb]
    for d2 in [x0 * x0, x1 * x1, y0 * y0, y1 * y1] + [a * a + b * b for a in (x0, x1) for b in (y0, y1)]:
        if d2 < r * r:
            h = np.sqrt(r * r - d2)
            ks += [h, -h]
    ks = np.unique(np.clip(ks, za, zb))
    v = 0.0
    for p, q in zip(ks[:-1], ks[1:]):
        z = p + (q - p) * (3 * _GL_U ** 2 - 2 * _GL_U ** 3)
        dz = (q - p) * 6 * _GL_U * (1 - _GL_U) * _GL_W
        v += float((disk_rect_area(np.sqrt(np.maximum(r * r - z * z, 0.0)), x0, x1, y0, y1) * dz).sum())
    return v


def bed_xyz(path):
    """(ids, diameters, positions N×3) of a granpack final.h5 or a LIGGGHTS final.txt, in id
    order (LIGGGHTS ids 1..N are granpack's 0..N-1)."""
    if path.endswith(".h5"):
        with h5py.File(path) as f:
            ids = f["particles/id"][:]
            o = np.argsort(ids)
            return ids[o].astype(int), 2 * f["particles/radius"][:][o], f["particles/position"][:][o]
    a = read_text_dump(path)
    return a["id"].astype(int) - 1, 2 * a["radius"], np.stack([a["x"], a["y"], a["z"]], axis=1)


def species_measures(d, x, sp, names, m, factor):
    """Per-species measures of one settled bed (the same function for both codes): d, x, sp
    in id order; m is granpack analyse's output for the bed (its core window and layers),
    factor the contact factor. Core: porosity and each species' solid fraction (exact
    volumes in the window), the spheres of each species centred in it (half-open), their CN
    (partners anywhere, |D| < factor (d1+d2)/2) and per pair (mean number of b-neighbours of
    an a sphere); layers (analyse's): spheres of each species centred in each and the fine
    number fraction; sizes of each species."""
    from scipy.spatial import cKDTree
    ns = len(names)
    lo, hi = np.array(m["core_window"]["lo"]), np.array(m["core_window"]["hi"])
    r = d / 2
    vol = np.array([sphere_box_volume(x[i], r[i], lo, hi) for i in range(len(d))])
    wv = float(np.prod(hi - lo))
    solid = [float(vol[sp == k].sum() / wv) for k in range(ns)]
    pairs = cKDTree(x).query_pairs(factor * 2 * r.max(), output_type="ndarray")
    dist = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    pairs = pairs[dist < factor * (r[pairs[:, 0]] + r[pairs[:, 1]])]
    nb = np.zeros((len(d), ns))
    np.add.at(nb, (pairs[:, 0], sp[pairs[:, 1]]), 1)
    np.add.at(nb, (pairs[:, 1], sp[pairs[:, 0]]), 1)
    core = np.all((x >= lo) & (x < hi), axis=1)
    out = {"names": names, "porosity_core": 1.0 - sum(solid), "solid_fraction_core": solid,
           "porosity_core_analyse": m["porosity_core"],
           "core_spheres": [int((core & (sp == k)).sum()) for k in range(ns)],
           "cn_core": [float(nb[core & (sp == k)].sum(axis=1).mean()) for k in range(ns)],
           "cn_core_pair": [[float(nb[core & (sp == a), b].mean()) for b in range(ns)] for a in range(ns)],
           "cn_core_all": float(nb[core].sum(axis=1).mean()),
           "cn_core_analyse": m["coordination_number_core"],
           "contact_pairs": int(len(pairs)), "contact_pairs_analyse": m["contact_pairs"],
           "cn_all": [float(nb[sp == k].sum(axis=1).mean()) for k in range(ns)],
           "number_fraction_core": [float((core & (sp == k)).sum() / core.sum()) for k in range(ns)]}
    layers = []
    for L in m["layers"]:
        inl = (x[:, 2] >= L["z_lo"]) & (x[:, 2] < L["z_hi"])
        cnt = [int((inl & (sp == k)).sum()) for k in range(ns)]
        layers.append({"z_lo": L["z_lo"], "z_hi": L["z_hi"], "count": cnt,
                       "number_fraction": [c / max(sum(cnt), 1) for c in cnt]})
    out["layers"] = layers
    out["sizes"] = [{"count": int((sp == k).sum()), "min_m": float(d[sp == k].min()), "max_m": float(d[sp == k].max()),
                     "mean_m": float(d[sp == k].mean())} for k in range(ns)]
    return out


# What tests/liggghts/in.packing and in.pouring hard-code (the paper's Table 1, Hertz
# history, its time step; in.pouring takes dt as a variable, in.packing does not): a scene
# must have these values for the comparison to mean anything. in.packing_binary hard-codes
# DECK_RUN and a per-type material, which check_species_deck reads from the deck itself.
DECK_RUN = {("run", "gravity"): [0.0, 0.0, -9.81], ("run", "dt"): 2e-7, ("contact", "model"): "hertz_history",
            ("contact", "walls"): True, ("contact", "lever_arm"): "radius"}
DECK_MATERIAL = {("material", "youngs_modulus"): 1e7, ("material", "poisson_ratio"): 0.3,
                 ("material", "restitution"): 0.95, ("material", "sliding_friction"): 0.3, **DECK_RUN}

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
    {"name": "binary50", "protocol": "same_start",
     "title": "Binary mixture 80/40 µm, two materials, Hertz history, same start",
     "config": "configs/validation/binary50_hertz_history.toml",
     "deck": "tests/liggghts/in.packing_binary",
     "seeds": [20140103, 20140104, 20140105],
     "quick_seeds": [20140103, 20140104],
     "quick": ["particles.count=300", QUICK_BOX, "run.max_steps=30000", "run.stop_at_equilibrium=false"],
     "types": species_types, "densities": species_densities, "atom_types": 2,
     # the deck's material is per type: parsed and checked against the species and pairs
     "deck_material": DECK_RUN, "species_deck": True,
     # early trajectories of the first seed against LIGGGHTS' (both lever arms): checkpoints
     # and dumps every 1000 steps; how long the codes stay together tests the unlike pairs' law
     # and controls: LIGGGHTS with one coefficient 1% off (how sensitive the comparison is)
     "trajectory": {"steps": 30000, "quick_steps": 6000,
                    "controls": [("coarse–fine and fine–wall restitution (1,2), (2,1) × 0.99",
                                  "coefficientRestitution", 1, 2, 0.99),
                                 ("fine E (type 2) × 1.01", "youngsModulus", 2, 2, 1.01)]}},
]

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

    def initial_state(self, case, cfg, sets):
        if not os.path.exists(os.path.join(self.a.work, case, "init", "final.h5")):
            may_run(os.path.join(self.a.work, case, "init"))
        return super().initial_state(case, cfg, sets)

    def divergence(self, case, cfg, sets, lever, ntraj, h5, box, lig, d):
        if not os.path.exists(os.path.join(self.a.work, case, f"traj_{lever}", "divergence.json")):
            may_run(os.path.join(self.a.work, case, f"traj_{lever}"))
        return super().divergence(case, cfg, sets, lever, ntraj, h5, box, lig, d)

    def run_liggghts(self, d, h5, box, ntraj, nrest):
        """The deck (copied under its own name) in a fresh folder d from granpack's initial
        state, as liggghts_compare's Study runs in.packing."""
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        self.data_file(h5, os.path.join(d, "init.data"), box)
        name = os.path.basename(self.a.deck)
        shutil.copy(os.path.abspath(self.a.deck), os.path.join(d, name))
        sh(["mpirun", "-n", "1", "liggghts", "-var", "data", "init.data", "-var", "lx", repr(box[0]),
            "-var", "ly", repr(box[1]), "-var", "lz", repr(box[2]), "-var", "ntraj", str(ntraj),
            "-var", "nrest", str(nrest), "-var", "every", str(self.a.every), "-in", name,
            "-log", "log.lammps"], cwd=d)

    def data_file(self, h5, path, box):
        with h5py.File(h5) as f:
            ids, r, x = f["particles/id"][:], f["particles/radius"][:], f["particles/position"][:]
            types = self.case.get("types", one_type)(f)
            dens = self.case["densities"](f) if "densities" in self.case else \
                np.full(len(ids), effective_config(f)["particles"]["density"])
        with open(path, "w") as o:
            nt = max(int(types.max()), self.case.get("atom_types", 1))
            o.write(f"granpack initial state ({h5})\n\n{len(ids)} atoms\n{nt} atom types\n\n")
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


def cached(folder, what, key, same=None):
    """The wall time of an earlier run in folder that made `what` from the same key (`same`:
    how two keys are compared, default equality)."""
    wall, k = os.path.join(folder, "wall_s"), os.path.join(folder, "run_key.json")
    if all(os.path.exists(p) for p in (os.path.join(folder, what), wall, k)):
        with open(k) as f:
            old = json.load(f)
        if (same or (lambda a, b: a == b))(old, key):
            with open(wall) as f:
                return float(f.read())
    return None


def _busy_s():
    """CPU seconds the whole machine has been busy (all cores, /proc/stat)."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return (sum(v) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


class Timed:
    """The wall time of a block, the CPU time of the processes it waited for and the CPU time
    the rest of the machine used meanwhile (other jobs sharing the 2 cores slow a run)."""

    def __enter__(self):
        self.t0, self.c0, self.b0 = time.monotonic(), resource.getrusage(resource.RUSAGE_CHILDREN), _busy_s()
        self.load0 = os.getloadavg()[0]
        return self

    def __exit__(self, *exc):
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        self.wall = time.monotonic() - self.t0
        self.cpu = (c1.ru_utime - self.c0.ru_utime) + (c1.ru_stime - self.c0.ru_stime)
        self.info = {"wall_s": self.wall, "cpu_s": self.cpu, "other_cpu_s": max(_busy_s() - self.b0 - self.cpu, 0.0),
                     "load1_before": self.load0, "load1_after": os.getloadavg()[0]}
        return False


def done(folder, key, dt, info=None):
    with open(os.path.join(folder, "wall_s"), "w") as f:
        f.write(repr(dt))
    with open(os.path.join(folder, "run_key.json"), "w") as f:
        json.dump(key, f)
    if info is not None:
        with open(os.path.join(folder, "run_info.json"), "w") as f:
            json.dump(info, f)
    return dt


def run_info(folder):
    """What done() kept of a run beyond its wall time (runs before it kept it: None)."""
    p = os.path.join(folder, "run_info.json")
    if not os.path.exists(p):
        return None
    with open(p) as f:
        return json.load(f)


def file_md5(path):
    h = hashlib.md5()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def same_command(old, new):
    """Two `granpack run` commands alike but for the binary's path (index 3 after
    `mpirun -n N`): a run made by another copy of granpack is reused (the run's binary is
    reported with it)."""
    norm = lambda a: a[:3] + ["<granpack>"] + a[4:] if len(a) > 4 else a  # noqa: E731
    return norm(old) == norm(new)


def granpack_of(out):
    """The binary that made the run in out (its run_key.json) and its md5 now."""
    with open(os.path.join(out, "run_key.json")) as f:
        b = json.load(f)[3]
    return {"path": b, "md5": file_md5(b) if os.path.exists(b) else None}


NO_NEW_RUNS = False  # --no-new-runs: every simulation must be one made before


def may_run(what):
    if NO_NEW_RUNS:
        raise SystemExit(f"powders_compare: --no-new-runs, but {what} has not been run (or its inputs changed)")


def run_granpack(st, cfg, out, sets, log):
    """`granpack run` on one rank; returns its wall time (s). An earlier run of the same
    command (by any copy of granpack) into out is reused."""
    args = ["mpirun", "-n", str(st.a.ranks), st.bin, "run", cfg, "--out", out, "--overwrite"]
    for s in sets:
        args += ["--set", s]
    dt = cached(out, "stats.json", args, same_command)
    if dt is not None:
        return dt
    may_run(out)
    os.makedirs(os.path.dirname(log), exist_ok=True)
    with open(log, "w") as lf, Timed() as t:
        r = subprocess.run(args, stdout=lf, stderr=subprocess.STDOUT, env=st.env)
    if r.returncode != 0:
        raise SystemExit(f"powders_compare: granpack run into {out} failed (exit {r.returncode}); see {log}")
    return done(out, args, t.wall, t.info)


def run_liggghts_same_start(st, d, h5, box, steps):
    key = {"deck": st.a.deck, "start": os.path.abspath(h5), "box": box, "steps": steps}
    dt = cached(d, "final.txt", key)
    if dt is not None:
        return dt
    may_run(d)
    with Timed() as t:
        st.run_liggghts(d, h5, box, 0, steps)
    for dump in glob.glob(os.path.join(d, "dump.*.txt")):
        os.remove(dump)
    return done(d, key, t.wall, t.info)


def run_liggghts_poured(d, deck, variables):
    key = {"deck": deck, "vars": variables}
    dt = cached(d, "final.txt", key)
    if dt is not None:
        return dt
    may_run(d)
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    name = os.path.basename(deck)
    shutil.copy(deck, os.path.join(d, name))
    args = ["mpirun", "-n", "1", "liggghts"]
    for k, v in variables.items():
        args += ["-var", k, repr(v) if isinstance(v, float) else str(v)]
    with Timed() as t:
        sh(args + ["-in", name, "-log", "log.lammps"], cwd=d)
    return done(d, key, t.wall, t.info)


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

def by_species(case, cfg, h5, gp, lig, g, l):
    """species_measures of both settled beds into g and l["species"]: the species of each id
    from the initial state's step-0 checkpoint, checked against granpack's final checkpoint
    and the types LIGGGHTS ran (final_type.txt)."""
    sp0 = species_of(h5)
    spg = species_of(os.path.join(gp, "final.h5"))
    if not np.array_equal(sp0, spg):
        raise SystemExit(f"powders_compare: {gp}: the species differ from those of the initial state {h5}")
    t = read_text_dump(os.path.join(lig, "final_type.txt"))
    if not (np.array_equal(t["id"].astype(int), np.arange(1, len(sp0) + 1)) and np.array_equal(t["type"].astype(int) - 1, sp0)):
        raise SystemExit(f"powders_compare: {lig}/final_type.txt: LIGGGHTS' types are not the species + 1")
    names = [sp["name"] for sp in particle_species(cfg)]
    factor = cfg["analysis"]["contact_factor"]
    for m, path in ((g, os.path.join(gp, "final.h5")), (l, os.path.join(lig, "final.txt"))):
        ids, d, x = bed_xyz(path)
        if not np.array_equal(ids, np.arange(len(sp0))):
            raise SystemExit(f"powders_compare: {path} does not hold the {len(sp0)} spheres of the initial state")
        m["species"] = species_measures(d, x, sp0, names, m, factor)
        s = m["species"]
        if m is g:
            s["against_run_stats"] = against_run_stats(s, os.path.join(gp, "stats.json"))
        if abs(s["porosity_core"] - s["porosity_core_analyse"]) > 1e-6:
            raise SystemExit(f"powders_compare: {path}: core porosity {s['porosity_core']:.7f} by species_measures, "
                             f"{s['porosity_core_analyse']:.7f} by granpack analyse")


def perturbed_deck(text, prop, i, j, factor):
    """The deck with one number of a `property/global` line times factor: entry i (1-based)
    of a peratomtype vector, or entries (i, j) and (j, i) of a peratomtypepair matrix."""
    out, hit = [], False
    for line in text.splitlines(keepends=True):
        t = line.split()
        if "property/global" in t and t[t.index("property/global") + 1] == prop:
            k = t.index("property/global")
            vals = t[k + 3:]
            if t[k + 2] == "peratomtype":
                vals[i - 1] = repr(float(vals[i - 1]) * factor)
            else:
                n = int(vals[0])
                for a, b in {(i, j), (j, i)}:
                    vals[1 + (a - 1) * n + (b - 1)] = repr(float(vals[1 + (a - 1) * n + (b - 1)]) * factor)
            line = " ".join(t[:k + 3] + vals) + "\n"
            hit = True
        out.append(line)
    if not hit:
        raise SystemExit(f"powders_compare: the deck has no property/global {prop}")
    return "".join(out)


def controls(st, case, key, sets, ntraj, h5, box, dbar):
    """The sensitivity of the trajectory comparison: LIGGGHTS runs of the same start with one
    coefficient of the deck perturbed (case["trajectory"]["controls"]: label, property, i, j,
    factor), each against granpack's trajectory with LIGGGHTS' lever arm. A law that differs
    by that much parts the codes as soon as such contacts happen."""
    out = []
    for n, (label, prop, i, j, factor) in enumerate(case["trajectory"].get("controls", [])):
        d = os.path.join(st.a.work, key, f"liggghts_control_{n}")
        cache = os.path.join(d, "divergence.json")
        if os.path.exists(cache):
            with open(cache) as f:
                r = json.load(f)
            if r.get("control") == [label, prop, i, j, factor] and r.get("steps") == ntraj:
                out.append(r)
                continue
        may_run(d)
        traj = st.trajectory(key, case["config"], sets, "r_minus_half_overlap", ntraj)
        with open(case["deck"]) as f:
            text = perturbed_deck(f.read(), prop, i, j, factor)
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        st.data_file(h5, os.path.join(d, "init.data"), box)
        with open(os.path.join(d, "in.control"), "w") as f:
            f.write(text)
        sh(["mpirun", "-n", "1", "liggghts", "-var", "data", "init.data", "-var", "lx", repr(box[0]),
            "-var", "ly", repr(box[1]), "-var", "lz", repr(box[2]), "-var", "ntraj", str(ntraj),
            "-var", "nrest", "0", "-var", "every", str(st.a.every), "-in", "in.control",
            "-log", "log.lammps"], cwd=d)
        r = divergence(d, traj, dbar)
        r.update({"control": [label, prop, i, j, factor], "steps": ntraj})
        with open(cache, "w") as f:
            json.dump(r, f)
        for dump in glob.glob(os.path.join(d, "dump.*.txt")):
            os.remove(dump)
        out.append(r)
    return out


def against_run_stats(s, stats_path):
    """The largest differences between species_measures of granpack's bed and the species
    block granpack's own run writes into stats.json (builds since 6393f86; None before)."""
    with open(stats_path) as f:
        sp = json.load(f).get("species")
    if not sp:
        return None
    own = sp["species"]
    return {"solid_fraction_core": max(abs(o["solid_fraction_core"] - v) for o, v in zip(own, s["solid_fraction_core"])),
            "core_particles_equal": all(o["core_particles"] == v for o, v in zip(own, s["core_spheres"])),
            "cn_core": max(abs(o["coordination_number_core"] - v) for o, v in zip(own, s["cn_core"])),
            "cn_core_pair": max(abs(a - b) for o, row in zip(own, s["cn_core_pair"]) for a, b in zip(o["coordination_with"], row))}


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
        if case.get("species_deck"):
            check_species_deck(cfg, case["config"], case["deck"])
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
        if case.get("species_deck"):
            by_species(case, cfg, h5, gp, lig, g, l)
        traj = {}
        if case.get("trajectory") and seed == seeds[0]:
            ntraj = case["trajectory"]["quick_steps" if a.quick else "steps"]
            with h5py.File(h5) as f:
                dbar = 2 * float(f["particles/radius"][:].mean())
            nt = min(ntraj, steps)
            traj["controls"] = controls(st, case, key, sets, nt, h5, box, dbar)
            for lever in ("r_minus_half_overlap", "radius"):
                traj[lever] = st.divergence(key, case["config"], sets, lever, nt, h5, box, lig, dbar)
                traj[lever]["steps"] = nt
            for dump in glob.glob(os.path.join(base, "liggghts_traj", "dump.*.txt")):
                os.remove(dump)
        runs.append({"seed": seed, "steps_granpack": steps, "steps_liggghts": steps, "box": box,
                     "equilibrium": stats["equilibrium"], "granpack": g, "liggghts": l,
                     "wall_s": {"granpack": wg, "liggghts": wl},
                     "rate_granpack": stats["particle_steps_per_second"],
                     "sizes_identical": bool(np.array_equal(dg, dl) and np.array_equal(dg, d0)),
                     "sizes_max_abs_diff_m": float(np.abs(dg - dl).max()),
                     "sizes_granpack_stats": {k: stats["particles"][k] for k in
                                              ("number_weighted", "volume_weighted", "target") if k in stats["particles"]},
                     "run_info": {"granpack": run_info(gp), "liggghts": run_info(lig)},
                     "granpack_bin": granpack_of(gp), **({"trajectory": traj} if traj else {})})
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
                     "run_info": {"granpack": run_info(gp), "liggghts": run_info(lig)},
                     "granpack_bin": granpack_of(gp),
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
    ap.add_argument("--no-new-runs", action="store_true",
                    help="measure and report the runs made before only: stop where one is missing")
    a = ap.parse_args()
    global NO_NEW_RUNS
    NO_NEW_RUNS = a.no_new_runs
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
    results["granpack_md5"] = file_md5(a.bin)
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
        if case.get("species_deck"):
            entry["pairs_table"] = check_pairs(a.bin, case["config"], q,
                                               check_species_deck(cfg, case["config"], case["deck"]))
        proto = {"same_start": same_start, "poured": poured}[case["protocol"]]
        for runs in proto(st, case, a, q):
            entry["runs"] = runs
            results["cases"][case["name"]] = entry
            with open(path, "w") as f:
                json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
