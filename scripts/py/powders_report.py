"""docs/validation/powders.md: the report of scripts/validate_powders.sh (tables, figures).

Fills the template's {{versions}}, {{cases}} (one section per scene of results.json, in
its order: the scene, the sizes, the per-seed table, mean ± std, the verdict, figures),
{{walltimes}} and {{cfg:KEY.PATH}} (a value of the first scene's effective config; the
material is the same in every scene, powders_compare.py checks it). Figures:
powders_beds.png (every scene), powders_sizes.png (scenes with a size distribution),
powders_profile_<scene>.png (solid fraction and CN against height, both codes, averaged
over seeds).
"""

import argparse
import json
import math
import os
import re
import sys

import matplotlib.pyplot as plt
import numpy as np
from scipy import stats as sstats

sys.dont_write_bytecode = True  # no __pycache__ in scripts/py
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from powders_compare import particle_species, wall_material  # noqa: E402

QUANTITIES = [("porosity_core", "porosity, core", 4), ("coordination_number_core", "CN, core", 3),
              ("porosity_bed", "porosity, bed", 4), ("coordination_number", "CN, all", 3),
              ("bed_height", "bed height (µm)", 1)]
CODES = (("granpack", "granpack"), ("liggghts", "LIGGGHTS 3.8"))
LETTERS = "ABCDEFGHIJ"


def val(run, code, key):
    v = run[code][key]
    return v * 1e6 if key == "bed_height" else v


def fmt(x, dg):
    return f"{x:.{dg}f}" if math.isfinite(x) else "–"


def um(x):
    return f"{x * 1e6:.2f}"


def mean_std(v):
    v = np.asarray(v, float)
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan")


def stats_of(case, key):
    return stats_lists(case, [val(r, "granpack", key) for r in case["runs"]],
                       [val(r, "liggghts", key) for r in case["runs"]])


def stats_lists(case, g, l):
    """Means, stds, Δ, Welch t and the verdict of one quantity's seeds in both codes (and
    the paired differences in a same-start scene)."""
    (mg, sg), (ml, sl) = mean_std(g), mean_std(l)
    out = {"g": (mg, sg, len(g)), "l": (ml, sl, len(l)), "delta": mg - ml}
    if len(g) > 1 and len(l) > 1:
        vg, vl = sg ** 2 / len(g), sl ** 2 / len(l)
        se = math.sqrt(vg + vl)
        out["se"] = se
        out["t"] = out["delta"] / se if se > 0 else float("inf")
        dof = (vg + vl) ** 2 / ((vg ** 2 / (len(g) - 1) if vg else 0) + (vl ** 2 / (len(l) - 1) if vl else 0)) \
            if (vg or vl) else float("inf")
        out["dof"] = dof
        out["t_crit"] = float(sstats.t.ppf(0.975, dof)) if math.isfinite(dof) else 1.96
        lo, hi = min(sg, sl), max(sg, sl)
        a = abs(out["delta"])
        out["verdict"] = ("within the seed scatter of both codes" if a <= lo else
                          "within the scatter of one code only" if a <= hi else
                          "outside the seed scatter of both codes")
    if case["protocol"] == "same_start":
        out["paired"] = mean_std([a - b for a, b in zip(g, l)])
    return out


# --- the scene ----------------------------------------------------------------------

def scene_text(case):
    c = case["effective_config"]
    p, box = c["particles"], case["runs"][0]["box"]
    n = p["count"]
    if p["distribution"] == "lognormal":
        if p.get("median_diameter", 0) > 0:
            size = (f"a lognormal by {p['weighting']} with median {um(p['median_diameter'])} µm and "
                    f"σ_g {p['geometric_std']}, cut at median·σ_g^±{p['truncation_sigmas']}")
        else:
            size = (f"a lognormal by {p['weighting']} through d10/d50/d90 = {um(p['d10'])}/{um(p['d50'])}/"
                    f"{um(p['d90'])} µm, cut at ±{p['truncation_sigmas']} σ")
    elif c.get("species"):
        sz = case["runs"][0]["granpack"]["species"]["sizes"]
        size = "a mixture by number of " + ", ".join(
            f"{sp['name']} {q['count']} × {um(sp['particles']['mean_diameter'])} µm ({q['count'] / n:.0%})"
            for sp, q in zip(particle_species(c), sz)) + f", number mean {um(sum(q['mean_m'] * q['count'] for q in sz) / n)} µm"
    elif p["distribution"] == "monosized":
        size = f"monosized, {um(p['mean_diameter'])} µm"
    else:
        size = p["distribution"]
    t = (f"{n} spheres, {size}; box {box[0] * 1e3:.4g} × {box[1] * 1e3:.4g} × {box[2] * 1e3:.4g} mm "
         f"(`{case['config']}`")
    t += ", with " + ", ".join(f"`--set {s}`" for s in case["sets"]) + ")" if case["sets"] else ")"
    t += f"; LIGGGHTS deck `{case['deck']}`."
    if case["protocol"] == "same_start":
        t += (" **Same start**: granpack draws the initial spheres (random placement without contact in "
              "the whole box, a 0-step run), they are written as a LIGGGHTS data file (positions, "
              "diameters, density, zero velocities) and both codes settle them for the same number of "
              "steps, the number granpack needed to reach static equilibrium with that seed; the seeds "
              "are paired.")
        if c.get("species"):
            t += (" Each sphere's species is read from the 0-step run's step-0 checkpoint (`latest.h5`, "
                  "`particles/species`; final.h5 does not carry it in the build that ran) and becomes its "
                  "LIGGGHTS atom type (species index + 1) with its density per atom in the data file; the "
                  "script checks it against granpack's checkpoint at the end of its run and against the "
                  "types LIGGGHTS ran (`final_type.txt`).")
    else:
        ins = c["insertion"]
        r = ins["region"]
        per = ins["rate"] * ins["every"] * c["run"]["dt"]
        lv = case["runs"][0].get("liggghts_vars", {})
        t += (f" **Poured**: {ins['rate']:.4g} spheres per second, {per:.4g} every {ins['every']} steps, "
              f"into the region x {r[0] * 1e3:.4g}–{r[1] * 1e3:.4g}, y {r[2] * 1e3:.4g}–{r[3] * 1e3:.4g}, "
              f"z {r[4] * 1e3:.4g}–{r[5] * 1e3:.4g} mm at velocity {tuple(ins['velocity'])} m/s, "
              f"until {n} are in; granpack `[insertion] mode = \"{ins['mode']}\"`, LIGGGHTS "
              f"`fix insert/rate/region` with `particlerate {lv.get('rate', ins['rate']):.4g}`, "
              f"`insert_every {lv.get('every', ins['every'])}`, the same region (`all_in yes`), "
              f"`vel constant`, `nparticles {lv.get('n', n)}`, `overlapcheck yes`. Each code pours with its own "
              f"generator (granpack `run.seed`, LIGGGHTS the insertion seed), so the seeds are not paired. "
              f"LIGGGHTS runs a fixed {case['runs'][0]['steps_liggghts']} steps in every seed: the most "
              f"any granpack seed needed to reach static equilibrium.")
    return t


def species_sizes_table(case):
    """The realised sizes of each species in each bed (counted by the species of each id)."""
    names = case["runs"][0]["granpack"]["species"]["names"]
    rows = ["| seed | bed | " + " | ".join(f"{n}: spheres | d min–max (µm) | mean (µm)" for n in names) + " |",
            "|---|---|" + "---|---|---|" * len(names)]
    for r in case["runs"]:
        for code, label in CODES:
            rows.append(f"| {r['seed']} | {label} | " + " | ".join(
                f"{q['count']} | {um(q['min_m'])}–{um(q['max_m'])} | {um(q['mean_m'])}"
                for q in r[code]["species"]["sizes"]) + " |")
    same = all(r.get("sizes_identical") for r in case["runs"])
    return ("Realised sizes by species (each bed's spheres by the species of their id). Both codes have the "
            "same spheres by construction (LIGGGHTS reads granpack's initial diameters and types from the "
            "data file): " +
            ("the diameters of the two settled beds and of the initial state are equal bit for bit in every "
             f"seed (largest difference {max(r['sizes_max_abs_diff_m'] for r in case['runs']):.1e} m), and "
             "LIGGGHTS ran each sphere as the type of its species." if same else
             "**the diameters differ between the beds** (see results.json).") + "\n\n" + "\n".join(rows))


def material_table(case):
    """The species, the walls and every pair: the numbers both codes are given, granpack
    check's Y* and G* beside LIGGGHTS' mixing rule on the deck's per-type moduli."""
    c = case["effective_config"]
    sps, wm = particle_species(c), wall_material(c)
    sz = case["runs"][0]["granpack"]["species"]["sizes"]
    rows = ["| species | LIGGGHTS atom type | spheres | diameter (µm) | density (kg/m³) | E (Pa) | ν |",
            "|---|---|---|---|---|---|---|"]
    for k, (sp, q) in enumerate(zip(sps, sz)):
        rows.append(f"| {sp['name']} | {k + 1} | {q['count']} | {um(sp['particles']['mean_diameter'])} | "
                    f"{sp['particles']['density']:g} | {sp['material']['youngs_modulus']:g} | "
                    f"{sp['material']['poisson_ratio']:g} |")
    tw = next(r["types"][1] for r in case["pairs_table"] if r["pair"][1] == "wall")
    if wm:
        rows.append(f"| wall (the six box walls) | `primitive type {tw}` | | | | {wm['youngs_modulus']:g} | "
                    f"{wm['poisson_ratio']:g} |")
    prow = ["| pair | LIGGGHTS (type, type) | e | μ_s | Y* (Pa): granpack check | LIGGGHTS rule | "
            "G* (Pa): granpack check | LIGGGHTS rule | largest relative difference |", "|---|---|---|---|---|---|---|---|---|"]
    for r in case["pairs_table"]:
        rel = max(abs(r[f"granpack_{k}"] / r[f"liggghts_{k}"] - 1) for k in ("Y*", "G*"))
        prow.append(f"| {r['pair'][0]}–{r['pair'][1]} | ({r['types'][0]}, {r['types'][1]}) | {r['restitution']:g} | "
                    f"{r['sliding_friction']:g} | {r['granpack_Y*']:.5g} | {r['liggghts_Y*']:.5g} | "
                    f"{r['granpack_G*']:.5g} | {r['liggghts_G*']:.5g} | {rel:.0e} |")
    return ("The materials. granpack's species and `[[pairs]]` (every pair's restitution e and sliding "
            "friction μ_s given, no mixing rule for them) and the deck's per-type `youngsModulus`, "
            "`poissonsRatio` and 2×2 `coefficientRestitution` / `coefficientFriction` matrices are the same "
            "numbers (the script parses the deck and checks each against the config before it runs). "
            f"LIGGGHTS gives a primitive wall the material of its atom type ({tw}) and takes a sphere of "
            f"type i against it from the (i, {tw}) entries, so granpack's \"wall\" species is that type's "
            "material and its pairs with the walls have those entries. Both codes mix the moduli of unlike "
            "bodies as 1/Y* = (1−ν₁²)/Y₁ + (1−ν₂²)/Y₂, 1/G* = 2(2−ν₁)(1+ν₁)/Y₁ + 2(2−ν₂)(1+ν₂)/Y₂ "
            "(LIGGGHTS 3.8 `global_properties.cpp`, granpack docs/config.md); granpack check prints them to "
            "5 digits, hence the last column:\n\n" + "\n".join(rows) + "\n\n" + "\n".join(prow))


def species_quantities(case):
    names = case["runs"][0]["granpack"]["species"]["names"]
    q = [("porosity, core", lambda s: s["porosity_core"], 4)]
    q += [(f"solid fraction {n}, core", (lambda k: lambda s: s["solid_fraction_core"][k])(k), 4) for k, n in enumerate(names)]
    q += [(f"{names[-1]} number fraction, core", lambda s: s["number_fraction_core"][-1], 4)]
    q += [(f"CN {n}, core", (lambda k: lambda s: s["cn_core"][k])(k), 3) for k, n in enumerate(names)]
    q += [(f"CN {a}→{b}, core", (lambda i, j: lambda s: s["cn_core_pair"][i][j])(i, j), 3)
          for i, a in enumerate(names) for j, b in enumerate(names)]
    return q


def species_section(case, name, letter, out):
    """granpack analyse does not split by species yet: the per-species measures of
    powders_compare.species_measures (one function for both codes' beds)."""
    runs = case["runs"]
    names = runs[0]["granpack"]["species"]["names"]
    Q = species_quantities(case)
    chk = max(abs(r[c]["species"]["porosity_core"] - r[c]["species"]["porosity_core_analyse"]) for r in runs for c, _ in CODES)
    cnchk = max(abs(r[c]["species"]["cn_core_all"] - r[c]["species"]["cn_core_analyse"]) for r in runs for c, _ in CODES)
    pchk = all(r[c]["species"]["contact_pairs"] == r[c]["species"]["contact_pairs_analyse"] for r in runs for c, _ in CODES)
    txt = [("**By species.** `granpack analyse` has no per-species output yet, so these are computed by "
            "`scripts/py/powders_compare.py` (`species_measures`, the same function on both codes' beds) in "
            "analyse's own core window (at least 2 mean diameters from the side walls, the floor and the free "
            "surface): each species' solid fraction by the exact volume of each sphere inside the window (the "
            "porosity is one minus their sum), and the contacts by the paper's criterion |D| < "
            f"{case['effective_config']['analysis']['contact_factor']:g} (d₁ + d₂)/2 (docs/analysis.md) of the "
            "spheres centred in the window (partners anywhere, no wall contacts). CN of a species is the mean "
            "contact count of its core spheres; CN a→b the mean number of b-neighbours of a core a-sphere (so "
            "CN a = Σ_b CN a→b). The script's core porosity, core CN of all spheres and number of contact pairs "
            f"match granpack analyse's in every bed (largest difference {chk:.1e} in porosity, {cnchk:.1e} in "
            f"CN; pair counts {'equal' if pchk else 'NOT equal'})." + run_stats_note(runs))]
    head = "| seed | bed | core spheres (" + " / ".join(names) + ") | " + " | ".join(l for l, _, _ in Q) + " |"
    rows = [head, "|---|---|---|" + "---|" * len(Q)]
    for r in runs:
        for code, label in CODES:
            sd = r[code]["species"]
            rows.append(f"| {r['seed']} | {label} | {' / '.join(map(str, sd['core_spheres']))} | " +
                        " | ".join(fmt(f(sd), dg) for _, f, dg in Q) + " |")
    txt.append("\n".join(rows))
    srows = [f"| {len(runs)} seeds each | granpack (mean ± std) | LIGGGHTS 3.8 (mean ± std) | Δ = granpack − LIGGGHTS | "
             "Welch t (5% critical) | paired by seed (mean ± std) | verdict |", "|---|---|---|---|---|---|---|"]
    for label, f, dg in Q:
        st = stats_lists(case, [f(r["granpack"]["species"]) for r in runs], [f(r["liggghts"]["species"]) for r in runs])
        if len(runs) > 1:
            sig = abs(st["t"]) > st["t_crit"]
            srows.append(f"| {label} | {fmt(st['g'][0], dg)} ± {fmt(st['g'][1], dg)} | {fmt(st['l'][0], dg)} ± "
                         f"{fmt(st['l'][1], dg)} | {st['delta']:+.{dg}f} | {st['t']:+.2f} ({st['t_crit']:.2f}){' *' if sig else ''} | "
                         f"{st['paired'][0]:+.{dg}f} ± {st['paired'][1]:.{dg}f} | {st['verdict']} |")
        else:
            srows.append(f"| {label} | {fmt(st['g'][0], dg)} | {fmt(st['l'][0], dg)} | {st['delta']:+.{dg}f} | – | – | – |")
    txt.append("Mean ± std over the seeds (verdict rule as above; `*`: significant at 5%):\n\n" + "\n".join(srows))
    # segregation profile
    n = min(min(len(r[c]["species"]["layers"]) for c, _ in CODES) for r in runs)
    fine = len(names) - 1
    lrows = [f"| layer z (µm) | {names[fine]} number fraction: granpack | LIGGGHTS | spheres in the layer: granpack | LIGGGHTS |",
             "|---|---|---|---|---|"]
    for k in range(n):
        L = runs[0]["granpack"]["species"]["layers"][k]
        cells = [f"{L['z_lo'] * 1e6:.0f}–{L['z_hi'] * 1e6:.0f}"]
        for what in ("frac", "count"):
            for code, _ in CODES:
                v = [r[code]["species"]["layers"][k]["number_fraction"][fine] if what == "frac" else
                     sum(r[code]["species"]["layers"][k]["count"]) for r in runs]
                m, sd = mean_std(v)
                dg = 3 if what == "frac" else 0
                cells.append(f"{fmt(m, dg)} ± {fmt(sd, dg)}" if len(v) > 1 else fmt(m, dg))
        lrows.append("| " + " | ".join(cells) + " |")
    tot = runs[0]["granpack"]["species"]["sizes"]
    share = tot[fine]["count"] / sum(q["count"] for q in tot)
    txt.append(f"Segregation profile: the {names[fine]} spheres' share of the spheres centred in each of analyse's "
               f"layers (one mean diameter thick, from the floor; the last one ends at the bed height of the "
               f"first seed's granpack bed), mean ± std over the seeds; the whole bed holds {share:.3f}. A sphere "
               f"counts in the layer of its centre, so the floor and the ragged free surface favour the small "
               f"spheres by geometry (a {names[0]} centre is at least its radius above the floor): the first and "
               f"last layers are no segregation. Both codes settle the same start, so the profile tests whether "
               f"they move the species alike:\n\n" +
               "\n".join(lrows))
    txt.append(f"![species {name}]({fig_species(name, case, letter, out)})")
    return "\n\n".join(txt)


def run_stats_note(runs):
    a = [r["granpack"]["species"].get("against_run_stats") for r in runs]
    if not any(a):
        return (" The granpack build that made these runs writes no per-species figures of its own (stats.json "
                "`species`, since 6393f86), so they are not compared here.")
    a = [x for x in a if x]
    return (f" granpack's own per-species figures of its runs (stats.json `species`, {len(a)} of {len(runs)} runs) "
            f"agree: largest differences {max(x['solid_fraction_core'] for x in a):.1e} in a solid fraction, "
            f"{max(x['cn_core'] for x in a):.1e} in a species' CN, {max(x['cn_core_pair'] for x in a):.1e} per pair; "
            f"core counts {'equal' if all(x['core_particles_equal'] for x in a) else 'NOT equal'}.")


def fig_species(name, case, letter, out):
    runs = case["runs"]
    names = runs[0]["granpack"]["species"]["names"]
    fine = len(names) - 1
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    dd = 1 if len(runs) > 1 else 0
    for k, (code, lab) in enumerate(CODES):
        n = min(len(r[code]["species"]["layers"]) for r in runs)
        L0 = runs[0][code]["species"]["layers"]
        zc = np.array([(L0[i]["z_lo"] + L0[i]["z_hi"]) / 2 for i in range(n)]) * 1e6
        fr = np.array([[r[code]["species"]["layers"][i]["number_fraction"][fine] for i in range(n)] for r in runs])
        axes[0].errorbar(fr.mean(0), zc + (k - 0.5) * 3, xerr=fr.std(0, ddof=dd), fmt="o-" if k == 0 else "s--",
                         mfc=None if k == 0 else "none", color=f"C{k}", capsize=3, label=lab)
    tot = runs[0]["granpack"]["species"]["sizes"]
    axes[0].axvline(tot[fine]["count"] / sum(q["count"] for q in tot), color="k", lw=0.8, ls=":", label="whole bed")
    axes[0].set_xlabel(f"{names[fine]} number fraction of the spheres centred in the layer")
    axes[0].set_ylabel("height above the floor (µm)")
    labels = [f"{a}→{b}" for a in names for b in names] + [f"{a} (all)" for a in names]
    x = np.arange(len(labels))
    for k, (code, lab) in enumerate(CODES):
        v = np.array([[r[code]["species"]["cn_core_pair"][i][j] for i in range(len(names)) for j in range(len(names))] +
                      r[code]["species"]["cn_core"] for r in runs])
        axes[1].bar(x + (k - 0.5) * 0.38, v.mean(0), 0.38, yerr=v.std(0, ddof=dd), capsize=3, color=f"C{k}",
                    alpha=0.85 if k == 0 else 0.55, label=lab)
    axes[1].set_xticks(x, labels, fontsize=8)
    axes[1].set_ylabel("CN of core spheres (|D| < 1.01 (d₁+d₂)/2)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{letter}. {case['title']}: by species, mean ± std of {len(runs)} seed{'s' if len(runs) > 1 else ''}",
                 fontsize=10)
    fig.tight_layout()
    fn = f"powders_species_{name}.png"
    fig.savefig(os.path.join(out, fn), dpi=90)
    plt.close(fig)
    return fn


def trajectory_table(case):
    def row(seed, label, t):
        fd = t["first_difference"]
        last_same = max([x["step"] for x in t["rows"] if x["max"] == 0] + [0])
        big = max(x["max"] for x in t["rows"])
        same = ("the end (" + str(last_same) + ")" if not fd else
                f"none (differ from step {fd})" if last_same == 0 else str(last_same))
        return (f"| {seed} | {label} | {t['steps']} | {same} | "
                f"{t['parts_1e-3'] or 'never'} | {t['parts_0.1'] or 'never'} | {big:.1e} |")
    rows = []
    for r in case["runs"]:
        tr = r.get("trajectory", {})
        for lever, label in (("r_minus_half_overlap", "granpack R − δ/2 (as LIGGGHTS) against the deck"),
                             ("radius", "granpack R (its default) against the deck")):
            if tr.get(lever):
                rows.append(row(r["seed"], label, tr[lever]))
        for c in tr.get("controls", []):
            rows.append(row(r["seed"], f"control: granpack R − δ/2 against the deck with {c['control'][0]}", c))
    if not rows:
        return ""
    return ("Early trajectories from the same start (as docs/validation/liggghts.md does for monosized beds): "
            "every sphere's position in both codes every 1000 steps (granpack checkpoints, LIGGGHTS dumps), "
            "the largest difference in mean diameters d. With LIGGGHTS' lever arm the two codes do the same "
            "arithmetic on a contact, so they stay identical to the bit until the order of the force sums "
            "first matters, and then part as a chaotic pile does. The controls are LIGGGHTS runs of the same "
            "start whose deck has one coefficient 1% off, against the same granpack trajectory: how soon they "
            "part shows how soon a law of the unlike pairs or of the walls that differed by that much would show "
            "(the (2,1) restitution is also the fine–wall one, the fine E enters the fine–fine, coarse–fine and "
            "fine–wall moduli).\n\n"
            "| seed | compared | steps | identical to the bit until step | largest difference > 1e-3 d from step | "
            "> 0.1 d from step | largest difference (d) |\n|---|---|---|---|---|---|---|\n" + "\n".join(rows))


def sizes_table(case):
    if case["effective_config"].get("species"):
        return species_sizes_table(case)
    if case["effective_config"]["particles"]["distribution"] == "monosized":
        same = all(r["granpack"]["sizes"]["min_m"] == r["granpack"]["sizes"]["max_m"] ==
                   r["liggghts"]["sizes"]["min_m"] == r["liggghts"]["sizes"]["max_m"] for r in case["runs"])
        counts = sorted({r[c]["sizes"]["count"] for r in case["runs"] for c in ("granpack", "liggghts")})
        d = case["runs"][0]["granpack"]["sizes"]["min_m"]
        return (f"Sizes: every sphere of every bed of both codes is {um(d)} µm"
                f"{'' if same else ' (NOT: see results.json)'}; spheres in the beds: "
                f"{', '.join(map(str, counts))}.")
    rows = ["| seed | bed | spheres | d10 by number (µm) | d50 | d90 | mean | d10 by volume (µm) | d50 | d90 | D[4,3] |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in case["runs"]:
        for code, label in CODES:
            s = r[code]["sizes"]
            rows.append(f"| {r['seed']} | {label} | {s['count']} | " +
                        " | ".join(um(s["number"][k]) for k in ("d10_m", "d50_m", "d90_m", "mean_m")) + " | " +
                        " | ".join(um(s["volume"][k]) for k in ("d10_m", "d50_m", "d90_m", "mean_m")) + " |")
    tg = case["runs"][0].get("sizes_granpack_stats", {}).get("target")
    if tg:
        rows.append("| target | the distribution asked for (closed form, truncated) | | " +
                    " | ".join(um(tg["number_weighted"][k]) for k in ("d10_m", "d50_m", "d90_m", "mean_m")) + " | " +
                    " | ".join(um(tg["volume_weighted"][k]) for k in ("d10_m", "d50_m", "d90_m", "mean_m")) + " |")
    same = all(r.get("sizes_identical") for r in case["runs"])
    txt = ("Realised sizes (quantiles of the spheres in each settled bed: the smallest diameter at which "
           "the cumulative count, or volume, reaches 10/50/90 %). ")
    if case["protocol"] == "same_start":
        txt += ("Both codes have the same spheres by construction (LIGGGHTS reads granpack's initial "
                "diameters from the data file): " +
                ("the diameters of the two settled beds and of the initial state are equal bit for bit "
                 "in every seed (largest difference " +
                 f"{max(r['sizes_max_abs_diff_m'] for r in case['runs']):.1e} m)." if same else
                 "**the diameters differ between the beds** (see results.json)."))
    return txt + "\n\n" + "\n".join(rows)


def seed_table(case):
    head = ("| seed | steps: granpack | LIGGGHTS | porosity core: granpack | LIGGGHTS | CN core: granpack | "
            "LIGGGHTS | porosity bed: granpack | LIGGGHTS | CN all: granpack | LIGGGHTS | bed height (µm): "
            "granpack | LIGGGHTS | moving at end: granpack | LIGGGHTS |")
    rows = [head, "|" + "---|" * 15]
    for r in case["runs"]:
        seed = f"{r['seed']}" if case["protocol"] == "same_start" else f"{r['seed']} / {r['liggghts_seed']}"
        cells = [seed, str(r["steps_granpack"]), str(r["steps_liggghts"])]
        for key, _, dg in QUANTITIES:
            cells += [fmt(val(r, "granpack", key), dg), fmt(val(r, "liggghts", key), dg)]
        cells += [str(r["granpack"].get("moving", "–")), str(r["liggghts"].get("moving", "–"))]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def summary_table(case):
    n = len(case["runs"])
    rows = [f"| {n} seeds each | " + " | ".join(q[1] for q in QUANTITIES) + " |", "|---|" + "---|" * len(QUANTITIES)]
    st = {k: stats_of(case, k) for k, _, _ in QUANTITIES}
    for code, label in (("g", "granpack"), ("l", "LIGGGHTS 3.8")):
        rows.append(f"| {label} (mean ± std) | " + " | ".join(
            f"{fmt(st[k][code][0], dg)} ± {fmt(st[k][code][1], dg)}" if st[k][code][2] > 1 else fmt(st[k][code][0], dg)
            for k, _, dg in QUANTITIES) + " |")
    rows.append("| Δ = granpack − LIGGGHTS | " + " | ".join(f"{st[k]['delta']:+.{dg}f}" for k, _, dg in QUANTITIES) + " |")
    if n > 1:
        rows.append("| Welch t (two-sided 5% critical value) | " + " | ".join(
            f"{st[k]['t']:+.2f} ({st[k]['t_crit']:.2f})" for k, _, _ in QUANTITIES) + " |")
    if case["protocol"] == "same_start":
        rows.append(f"| granpack − LIGGGHTS paired by seed (mean ± std of the {n} differences) | " + " | ".join(
            f"{st[k]['paired'][0]:+.{dg}f} ± {st[k]['paired'][1]:.{dg}f}" for k, _, dg in QUANTITIES) + " |")
    return "\n".join(rows), st


def verdict(case, st):
    if len(case["runs"]) < 2:
        return "One seed: no scatter, no verdict."
    out = []
    for key, label, dg in QUANTITIES[:4]:
        s = st[key]
        sig = abs(s["t"]) > s["t_crit"]
        out.append(f"- {label}: |Δ| = {abs(s['delta']):.{dg}f} against s = {s['g'][1]:.{dg}f} (granpack) and "
                   f"{s['l'][1]:.{dg}f} (LIGGGHTS): **{s['verdict']}**; t = {s['t']:+.2f}, "
                   f"{'significant' if sig else 'not significant'} at 5%.")
    heads = []
    for key, label, dg in QUANTITIES[:2]:
        q = st[key]
        sig = abs(q["t"]) > q["t_crit"]
        heads.append(f"{label} Δ = {q['delta']:+.{dg}f}, {q['verdict']} (s = {q['g'][1]:.{dg}f} and "
                     f"{q['l'][1]:.{dg}f}), {'significant' if sig else 'not significant'} (|t| "
                     f"{abs(q['t']):.2f} {'>' if sig else '<'} {q['t_crit']:.2f})")
    if case["protocol"] == "same_start":
        n = len(case["runs"])
        for key, label, dg in QUANTITIES[:2]:
            m, sd = st[key]["paired"]
            tc = float(sstats.t.ppf(0.975, n - 1))
            tp = m / (sd / math.sqrt(n)) if sd > 0 else float("inf")
            heads.append(f"{label} paired by seed {m:+.{dg}f} ± {sd:.{dg}f}, "
                         f"{'significant' if abs(tp) > tc else 'not significant'} (|t| {abs(tp):.2f} "
                         f"{'>' if abs(tp) > tc else '<'} {tc:.2f})")
    res = [f"{st[k]['t_crit'] * st[k]['se']:.{dg}f} in {label}" for k, label, dg in QUANTITIES[:2]]
    none = all(abs(st[k]["t"]) <= st[k]["t_crit"] for k, _, _ in QUANTITIES[:2])
    head = ("**Verdict:** " + "; ".join(heads) + ". " +
            (f"No systematic difference between the codes is resolved: with {len(case['runs'])} seeds a code "
             f"the test would flag a shift of the means larger than {' and '.join(res)}."
             if none else "A difference between the codes is resolved (see the rows above)."))
    lim = case["effective_config"]["equilibrium"]["moving_fraction"]
    still = {lab: sum(1 for r in case["runs"] if r[code].get("moving") is not None and
                      r[code]["moving"] > lim * r[code]["sizes"]["count"]) for code, lab in CODES}
    tail = ""
    if any(still.values()):
        tail = (" Note: beds with more than a fraction " + f"{lim:g}" + " of their spheres still moving at the end "
                "(not at rest by granpack's criterion; table above): " +
                ", ".join(f"{lab} {n} of {len(case['runs'])}" for lab, n in still.items()) + ".")
    else:
        tail = (" Every bed of both codes was at rest at the end by granpack's criterion (at most a fraction "
                f"{lim:g} of the spheres faster than the threshold).")
    return head + tail + "\n\n" + "\n".join(out)


def short_insertions(case):
    if case["protocol"] != "poured":
        return ""
    g, l = [], []
    for r in case["runs"]:
        s = r.get("short_insertions", {})
        m = re.search(r"step (\d+): (\d+) of the (\d+)", s.get("granpack_first") or "")
        if m:
            g.append(f"seed {r['seed']} first at step {m.group(1)} ({m.group(2)} of {m.group(3)} waited)")
        if s.get("liggghts", 0):
            l.append(f"seed {r['liggghts_seed']}: {s['liggghts']}")
    return ("Insertions that found no spot for every sphere due (a crowded region; each code warns of them): "
            f"granpack {'; '.join(g) if g else 'none in any seed'}; LIGGGHTS "
            f"{'; '.join(l) if l else 'none in any seed'}.")


def layer_table(case):
    """analyse's layers (one mean diameter thick, from the floor): mean ± std over seeds."""
    n = min(min(len(r[c]["layers"]) for c in ("granpack", "liggghts")) for r in case["runs"])
    rows = ["| layer z (µm) | solid fraction: granpack | LIGGGHTS | CN: granpack | LIGGGHTS |", "|---|---|---|---|---|"]
    for k in range(n):
        L = case["runs"][0]["granpack"]["layers"][k]
        cells = [f"{L['z_lo'] * 1e6:.0f}–{L['z_hi'] * 1e6:.0f}"]
        for what in ("phi", "cn"):
            for code, _ in CODES:
                v = [(1 - r[code]["layers"][k]["porosity"]) if what == "phi" else
                     r[code]["layers"][k].get("coordination_number", float("nan")) for r in case["runs"]]
                m, s = mean_std(v)
                dg = 3 if what == "phi" else 2
                cells.append(f"{fmt(m, dg)} ± {fmt(s, dg)}" if len(v) > 1 else fmt(m, dg))
        rows.append("| " + " | ".join(cells[:1] + [cells[1], cells[2], cells[3], cells[4]]) + " |")
    return "\n".join(rows)


# --- figures ------------------------------------------------------------------------

def fig_beds(res, out):
    names = list(res["cases"])
    fig, axes = plt.subplots(len(names), 2, figsize=(10, 2.6 * len(names)), squeeze=False)
    for i, name in enumerate(names):
        case = res["cases"][name]
        for j, (key, label) in enumerate((("porosity_core", "porosity, core"),
                                          ("coordination_number_core", "CN, core"))):
            ax = axes[i][j]
            for k, (code, lab) in enumerate(CODES):
                v = [val(r, code, key) for r in case["runs"]]
                y = np.full(len(v), k) + np.linspace(-0.15, 0.15, len(v))
                ax.plot(v, y, "o" if k == 0 else "s", mfc=None if k == 0 else "none", color=f"C{k}", label=lab)
                m, s = mean_std(v)
                ax.errorbar([m], [k], xerr=[s if math.isfinite(s) else 0], fmt="|", color=f"C{k}", ms=18, capsize=5)
            ax.set_yticks([0, 1], [c[1] for c in CODES])
            ax.set_ylim(-0.6, 1.6)
            ax.set_xlabel(label)
            ax.set_title(f"{LETTERS[i]}. {case['title']}", fontsize=9)
            ax.grid(alpha=0.3)
    fig.suptitle("Settled beds, every seed (markers) and mean ± std (bars); both measured by granpack analyse", fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "powders_beds.png"), dpi=90)
    plt.close(fig)
    return "powders_beds.png"


def fig_sizes(res, out, work):
    cases = [(n, c) for n, c in res["cases"].items() if c["effective_config"]["particles"]["distribution"] != "monosized"]
    if not cases:
        return None
    fig, axes = plt.subplots(len(cases), 2, figsize=(10, 3.6 * len(cases)), squeeze=False)
    for i, (name, case) in enumerate(cases):
        for j, label in enumerate(("number", "volume")):
            ax = axes[i][j]
            for r in case["runs"]:
                for k, (code, lab) in enumerate(CODES):
                    d = np.sort(read_diameters(os.path.join(work, r[code]["particle_file"])))
                    w = np.ones_like(d) if label == "number" else d ** 3
                    ax.step(d * 1e6, np.cumsum(w) / w.sum(), where="post", color=f"C{k}",
                            ls="-" if k == 0 else "--", lw=1.4 if k == 0 else 1.0,
                            label=f"{lab}" if r is case["runs"][0] else None)
            tg = case["runs"][0].get("sizes_granpack_stats", {}).get("target")
            if tg:
                t = tg[f"{label}_weighted"]
                ax.plot([t["d10_m"] * 1e6, t["d50_m"] * 1e6, t["d90_m"] * 1e6], [0.1, 0.5, 0.9], "k+", ms=12,
                        label="target d10, d50, d90")
            ax.set_xlabel("diameter (µm)")
            ax.set_ylabel(f"cumulative fraction by {label}")
            ax.set_title(f"{LETTERS[list(res['cases']).index(name)]}. {case['title']}: every seed", fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "powders_sizes.png"), dpi=90)
    plt.close(fig)
    return "powders_sizes.png"


def read_diameters(path):
    if path.endswith(".h5"):
        import h5py
        with h5py.File(path) as f:
            return 2 * f["particles/radius"][:]
    with open(path) as f:
        lines = f.read().splitlines()
    k = next(i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
    cols = lines[k].split()[2:]
    return 2 * np.loadtxt(lines[k + 1:], ndmin=2)[:, cols.index("radius")]


def seed_mean(profiles):
    n = max(len(p["solid_fraction"]) for p in profiles)
    a = np.zeros((len(profiles), n))
    for i, p in enumerate(profiles):
        a[i, :len(p["solid_fraction"])] = p["solid_fraction"]  # nothing above a bed's top
    z = max((p["z_m"] for p in profiles), key=len)
    return np.asarray(z), a.mean(axis=0), a.std(axis=0, ddof=1) if len(profiles) > 1 else np.zeros(n)


def fig_profile(name, case, letter, out):
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), sharey=True)
    for k, (code, lab) in enumerate(CODES):
        z, m, s = seed_mean([r[code]["fine_profile"] for r in case["runs"]])
        axes[0].plot(m, z * 1e6, color=f"C{k}", lw=1.2, label=f"{lab}, slabs of d̄/10")
        axes[0].fill_betweenx(z * 1e6, m - s, m + s, color=f"C{k}", alpha=0.2, lw=0)
        nl = min(len(r[code]["layers"]) for r in case["runs"])
        zc = np.array([(case["runs"][0][code]["layers"][i]["z_lo"] + case["runs"][0][code]["layers"][i]["z_hi"]) / 2
                       for i in range(nl)]) * 1e6
        phi = np.array([[1 - r[code]["layers"][i]["porosity"] for i in range(nl)] for r in case["runs"]])
        cn = np.array([[r[code]["layers"][i].get("coordination_number", np.nan) for i in range(nl)] for r in case["runs"]])
        dd = 1 if len(case["runs"]) > 1 else 0
        axes[0].errorbar(phi.mean(0), zc + (k - 0.5) * 3, xerr=phi.std(0, ddof=dd), fmt="o" if k == 0 else "s",
                         mfc=None if k == 0 else "none", color=f"C{k}", capsize=3, label=f"{lab}, layers of d̄ (analyse)")
        axes[1].errorbar(np.nanmean(cn, 0), zc + (k - 0.5) * 3, xerr=np.nanstd(cn, 0, ddof=dd), fmt="o-" if k == 0 else "s--",
                         mfc=None if k == 0 else "none", color=f"C{k}", capsize=3, label=lab)
    axes[0].set_xlabel("solid fraction")
    axes[0].set_ylabel("height above the floor (µm)")
    axes[0].set_xlim(0, 0.85)
    axes[1].set_xlabel("CN of the spheres centred in the layer (analyse)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    n = len(case["runs"])
    fig.suptitle(f"{letter}. {case['title']}: profiles, mean of {n} seed{'s' if n > 1 else ''} (bands, bars: ± std)", fontsize=10)
    fig.tight_layout()
    fn = f"powders_profile_{name}.png"
    fig.savefig(os.path.join(out, fn), dpi=90)
    plt.close(fig)
    return fn


# --- the page -------------------------------------------------------------------------

def cases_md(res, out):
    parts = []
    for i, (name, case) in enumerate(res["cases"].items()):
        letter = LETTERS[i]
        summ, st = summary_table(case)
        prof = fig_profile(name, case, letter, out)
        sec = [f"## {letter}. {case['title']}", scene_text(case)]
        if case.get("pairs_table"):
            sec.append(material_table(case))
        sec += [sizes_table(case), seed_table(case), summ, verdict(case, st)]
        if case["effective_config"].get("species"):
            sec.append(species_section(case, name, letter, out))
        tr = trajectory_table(case)
        if tr:
            sec.append(tr)
        si = short_insertions(case)
        if si:
            sec.append(si)
        if case["protocol"] == "poured":
            sec.append("The poured bed's profile: solid fraction (exact sphere volumes in horizontal slabs, over the "
                       "whole box section) and CN against height, averaged over the seeds of each code. The table has "
                       "the layers of one mean diameter of `granpack analyse`:")
            sec.append(layer_table(case))
        else:
            sec.append("Profiles of the settled beds, averaged over the seeds of each code:")
        sec.append(f"![profile {name}]({prof})")
        parts.append("\n\n".join(sec))
    return "\n\n".join(parts)


def walltimes(res):
    rows = ["| scene | seed (granpack / LIGGGHTS) | spheres | steps: granpack | LIGGGHTS | wall (s): granpack | LIGGGHTS | "
            "CPU / wall: granpack | LIGGGHTS | other jobs' CPU (s) during: granpack | LIGGGHTS | "
            "granpack particle-steps/s | granpack build (md5) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    tot = 0.0
    shared = []
    for i, (name, case) in enumerate(res["cases"].items()):
        for r in case["runs"]:
            seed = f"{r['seed']}" + (f" / {r['liggghts_seed']}" if "liggghts_seed" in r else "")
            w = r["wall_s"]
            tot += w["granpack"] + w["liggghts"]
            info = r.get("run_info") or {}
            cells = []
            for key in ("ratio", "other"):
                for code in ("granpack", "liggghts"):
                    x = info.get(code)
                    if not x:
                        cells.append("–")
                    elif key == "ratio":
                        cells.append(f"{x['cpu_s'] / x['wall_s']:.2f}")
                    else:
                        cells.append(f"{x['other_cpu_s']:.0f}")
                        if x["other_cpu_s"] > 0.1 * x["wall_s"]:
                            shared.append(f"{LETTERS[i]} seed {r['seed']} {code}")
            b = r.get("granpack_bin") or {}
            rows.append(f"| {LETTERS[i]}. {name} | {seed} | {r['granpack']['sizes']['count']} | {r['steps_granpack']} | "
                        f"{r['steps_liggghts']} | {w['granpack']:.0f} | {w['liggghts']:.0f} | " + " | ".join(cells) +
                        f" | {r['rate_granpack']:.3g} | {(b.get('md5') or '?')[:8]} |")
    txt = "\n".join(rows) + f"\n\nAll runs: {tot / 60:.1f} min."
    txt += ("\n\nCPU / wall is the CPU time of the run's processes over its wall time (about 1 on an otherwise idle "
            "core); \"other jobs' CPU\" is the CPU time the rest of the machine used during the run (/proc/stat "
            "less the run's own), on 2 cores; \"–\": a run made before the script recorded them. The build is the md5 "
            "of the binary at the path the run was made with, taken when this page's results were gathered.")
    builds = {}
    for i, (name, case) in enumerate(res["cases"].items()):
        md5 = ((case["runs"][0].get("granpack_bin") or {}).get("md5") or "?")[:8]
        builds.setdefault(md5, []).append(LETTERS[i])
    if len(builds) > 1:
        txt += (f" The granpack runs were made by {len(builds)} builds: " +
                "; ".join(f"{b} scene{'s' if len(v) > 1 else ''} {', '.join(v)}" for b, v in builds.items()) +
                " (a run made before is reused by a later build; its rate is the rate of its own build).")
    if shared:
        txt += (" Runs during which other jobs used more than a tenth of the run's wall time in CPU (their wall "
                "times may be inflated): " + ", ".join(shared) + ".")
    return txt


def cfg_value(res, path):
    d = next(iter(res["cases"].values()))["effective_config"]
    for p in path.split("."):
        d = d[p]
    return f"{d:g}" if isinstance(d, float) else (", ".join(f"{x:g}" for x in d) if isinstance(d, list) else str(d))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--results", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--template", required=True)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    with open(a.results) as f:
        res = json.load(f)
    work = os.path.dirname(os.path.abspath(a.results))
    with open(a.template) as f:
        text = f.read()
    figs = [fig_beds(res, a.out), fig_sizes(res, a.out, work)]
    body = cases_md(res, a.out)
    body += "\n\n" + "\n\n".join(f"![{f[:-4]}]({f})" for f in figs if f)
    text = text.replace("{{cases}}", body)
    text = text.replace("{{walltimes}}", walltimes(res))
    text = text.replace("{{versions}}", f"{res['granpack_version']}; {res['liggghts_version']}")
    text = re.sub(r"\{\{cfg:([^}]+)\}\}", lambda m: cfg_value(res, m.group(1)), text)
    if a.quick:
        text = "> Quick pipeline check (scripts/validate_powders.sh --quick): not a result.\n\n" + text
    with open(os.path.join(a.out, "powders.md"), "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
