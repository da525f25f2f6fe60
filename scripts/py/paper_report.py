"""docs/paper/: the report of scripts/paper.sh (tables, figures, control runs).

Reads every run's stats.json and final.h5 under --runs (one folder per run, grouped as
<group>/seed-<seed>), fills the placeholders of --template and draws the figures.
Placeholders: {{table:MODEL}} {{table_bed:MODEL}} {{sizes}} {{settling}} {{controls}}
{{factors}} {{layers}} {{hold}} {{figure:NAME}}, and numbers in the text:
{{pm:GROUP:KEY}} (mean ± seed scatter), {{m:GROUP:KEY}} (mean), {{d:GROUP:BASE:KEY}}
(mean difference GROUP - BASE with its error), {{p:GROUP:BASE:KEY}} (GROUP - BASE paired
by seed: mean ± scatter of the differences, and their number), where KEY is a dotted path into
stats.json (e.g. porosity_core, equilibrium.step) and the scatter is the sample standard
deviation over seeds.
"""

import argparse
import glob
import json
import math
import os
import re

import h5py
import matplotlib.pyplot as plt
import numpy as np

UNIT_FORCE = 1e-12 / 5e-5  # E/L (N)
DIAMETERS = [50, 60, 70]
DISTS = [("mono", "monosized"), ("uniform", "uniform"), ("gauss", "Gaussian")]
MODELS = [("present", "present model"), ("hertz_history", "Hertz History")]
# Tables 2 and 3 of the paper: (porosity, coordination number) per diameter and distribution.
PAPER = {
    "present": {
        50: [(0.395, 6.25), (0.392, 6.29), (0.329, 6.34)],
        60: [(0.398, 6.15), (0.388, 6.28), (0.378, 6.25)],
        70: [(0.416, 6.21), (0.354, 6.31), (0.316, 6.26)],
    },
    "hertz_history": {
        50: [(0.384, 6.61), (0.365, 6.72), (0.345, 6.74)],
        60: [(0.392, 6.75), (0.322, 6.68), (0.319, 6.69)],
        70: [(0.394, 6.58), (0.353, 6.76), (0.382, 6.77)],
    },
}
# Fig. 1 of the paper (monosized RDF): (r in L, g) of the first three peaks.
PAPER_RDF_PEAKS = {
    50: [(1.045, 10.699), (1.925, 2.913), (2.695, 2.358)],
    60: [(1.176, 12.096), (2.296, 2.920), (3.192, 2.437)],
    70: [(1.425, 13.935), (2.451, 2.908), (3.705, 2.340)],
}
COLORS = {"present": "tab:blue", "hertz_history": "tab:red"}


def get(d, key):
    for part in key.split("."):
        if d is None:
            return None
        d = d[int(part)] if isinstance(d, list) else d.get(part)
    return d


class Runs:
    """All finished runs, by group (the folder above seed-*)."""

    def __init__(self, root):
        self.root = root
        self.groups = {}
        for path in sorted(glob.glob(os.path.join(root, "**", "stats.json"), recursive=True)):
            run = os.path.dirname(path)
            if not os.path.exists(os.path.join(run, "final.h5")):
                continue
            rel = os.path.relpath(run, root)
            group = os.path.dirname(rel) if os.path.basename(rel).startswith("seed-") else rel
            with open(path) as f:
                self.groups.setdefault(group, []).append((run, json.load(f)))

    def values(self, group, key):
        return [float(v) for _, s in self.groups.get(group, []) for v in [get(s, key)]
                if v is not None and not (isinstance(v, float) and math.isnan(v))]

    def stat(self, group, key):
        v = self.values(group, key)
        if not v:
            return None
        mean = float(np.mean(v))
        std = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
        return mean, std, len(v)


def fmt(x, digits):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def pm(st, digits):
    if st is None:
        return "—"
    mean, std, n = st
    if n < 2:
        return f"{fmt(mean, digits)}"
    return f"{fmt(mean, digits)} ± {fmt(std, digits)}"


def digits_for(key):
    return 3 if "porosity" in key else 2


# ---- tables -----------------------------------------------------------------------------

def table(runs, model, por_key, cn_key, with_paper=True):
    head = ("| d | porosity monosized | uniform | Gaussian | CN monosized | uniform | Gaussian |\n"
            "|---|---|---|---|---|---|---|")
    rows = [head]
    for d in DIAMETERS:
        cells = []
        for key, k in [(por_key, 0), (cn_key, 1)]:
            for j, (short, _) in enumerate(DISTS):
                st = runs.stat(f"{short}{d}_{model}", key)
                txt = f"**{pm(st, 3 if k == 0 else 2)}**" if st else "—"
                if with_paper:
                    txt += f" ({PAPER[model][d][j][k]})"
                cells.append(txt)
        rows.append(f"| {d} µm | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def sizes(runs):
    rows = ["| case | N | mean d (µm) | σ_d (µm) | min d (µm) | max d (µm) | paper's target |",
            "|---|---|---|---|---|---|---|"]
    target = {"mono": "d", "uniform": "d ± 15 µm, 1 µm classes, equal counts",
              "gauss": "σ = 15 µm (truncation ± 2σ is ours)"}
    for d in DIAMETERS:
        for short, name in DISTS:
            g = f"{short}{d}_present"
            if g not in runs.groups:
                continue
            p = runs.groups[g][0][1]["particles"]
            # Sizes differ between seeds only for the Gaussian draws: show the seed mean.
            m = runs.stat(g, "particles.mean_diameter_m")
            s = runs.stat(g, "particles.std_diameter_m")
            rows.append(f"| {name} {d} µm | {p['count']} | {m[0]*1e6:.3f} | {s[0]*1e6:.3f} | "
                        f"{p['min_diameter_m']*1e6:.2f} | {p['max_diameter_m']*1e6:.2f} | "
                        f"{target[short].replace('d', str(d) + ' µm', 1) if short == 'mono' else target[short]} |")
    return "\n".join(rows)


def settling(runs):
    # No wall times: the study runs side by side, so they measure the load, not the code
    # (docs/speed-vs-error.md and docs/performance.md time runs one at a time).
    rows = ["| case | steps to equilibrium | simulated time (ms) |",
            "|---|---|---|"]
    for model, _ in MODELS:
        for d in DIAMETERS:
            for short, name in DISTS:
                g = f"{short}{d}_{model}"
                if g not in runs.groups:
                    continue
                st = runs.stat(g, "equilibrium.step")
                t = runs.stat(g, "simulated_time_s")
                rows.append(f"| {g} | {pm(st, 0)} | {pm((t[0]*1e3, t[1]*1e3, t[2]), 1)} |")
    return "\n".join(rows)


CONTROLS = [
    ("mono50_present", "present model, as the paper (baseline)"),
    ("control/present_no_vdw", "vdW off"),
    ("control/present_no_rolling", "rolling friction off"),
    ("control/present_no_tangential", "tangential force off"),
    ("control/present_clipped", "normal force clipped at zero (no tensile dashpot)"),
    ("control/present_no_cohesion", "vdW off and normal force clipped"),
    ("control/present_explicit", "explicit dashpot, paper's dt"),
    ("control/present_explicit_dt5e-8", "explicit dashpot, dt = 5e-8 s (never limited)"),
    ("control/present_damping_2e-6", "damping time γ = 2e-6 s, a tenth of the paper's (ζ 0.17)"),
    ("control/present_damping_1.7e-7", "damping time γ = 1.7e-7 s (ζ 0.015, as Hertz History's)"),
    ("control/present_like_hh", "γ = 1.7e-7 s, vdW off, clipped, rolling off: only the tangential law differs from Hertz History"),
    ("mono50_hertz_history", "Hertz History, as the paper (baseline)"),
    ("control/hh_no_tangential", "Hertz History, tangential off"),
    ("control/hh_clipped", "Hertz History, normal force clipped"),
    ("control/hh_lever_r_minus_half_overlap", "Hertz History, lever arm R − δ/2 (as LIGGGHTS)"),
    ("gauss50_hertz_history", "Gaussian 50 µm, Hertz History, truncated at ± 2σ (baseline)"),
    ("control/gauss50_hh_truncated_3sigma", "Gaussian 50 µm, Hertz History, truncated at ± 3σ"),
]


def base_of(group):
    """The case a control switches one thing off of (None for the baselines)."""
    if not group.startswith("control/"):
        return None
    if group.startswith("control/gauss50_hh"):
        return "gauss50_hertz_history"
    return "mono50_hertz_history" if group.startswith("control/hh_") else "mono50_present"


def paired(runs, group, base, key):
    """GROUP − BASE over the seeds both ran (same seed: same sizes and start), as
    (mean, scatter of the differences, number of pairs), or None."""
    def by_seed(g):
        return {os.path.basename(r): get(s, key) for r, s in runs.groups.get(g, [])}
    a, b = by_seed(group), by_seed(base)
    d = [a[k] - b[k] for k in sorted(a) if k in b and a[k] is not None and b[k] is not None]
    if not d:
        return None
    return float(np.mean(d)), (float(np.std(d, ddof=1)) if len(d) > 1 else float("nan")), len(d)


def signed(st, digits):
    if st is None:
        return "—"
    mean, std, n = st
    return f"{mean:+.{digits}f}" + (f" ± {std:.{digits}f}" if n > 1 else "")


def controls(runs):
    rows = ["| run (50 µm monosized unless named) | seeds | porosity core | CN core | "
            "Δ porosity core, same seeds | Δ CN core | porosity bed | CN all | "
            "CN core, factor 1.0 | max dt·Σc/m | steps to equilibrium |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for g, label in CONTROLS:
        if g not in runs.groups:
            continue
        n = len(runs.groups[g])
        f10 = runs.stat(g, "coordination_vs_contact_factor.0.core")
        b = base_of(g)
        dp = signed(paired(runs, g, b, "porosity_core"), 4) if b else ""
        dc = signed(paired(runs, g, b, "coordination_number_core"), 3) if b else ""
        rows.append(
            f"| {label} | {n} | {pm(runs.stat(g, 'porosity_core'), 3)} | "
            f"{pm(runs.stat(g, 'coordination_number_core'), 2)} | {dp} | {dc} | "
            f"{pm(runs.stat(g, 'porosity_bed'), 3)} | {pm(runs.stat(g, 'coordination_number'), 2)} | "
            f"{pm(f10, 2)} | {fmt(max(runs.values(g, 'damping.max_stability_number') or [float('nan')]), 2)} | "
            f"{pm(runs.stat(g, 'steps'), 0)} |")
    return "\n".join(rows)


def factor_rows(runs, group):
    out = {}
    for _, s in runs.groups.get(group, []):
        for row in s["coordination_vs_contact_factor"]:
            out.setdefault(row["factor"], []).append(row)
    return out


def factors(runs):
    rows = ["| contact factor | present: core | all | all + walls | Hertz History: core | all | all + walls |",
            "|---|---|---|---|---|---|---|"]
    fp = factor_rows(runs, "mono50_present")
    fh = factor_rows(runs, "mono50_hertz_history")
    for f in sorted(set(fp) | set(fh)):
        cells = []
        for tab in (fp, fh):
            for k in ("core", "all", "all_with_walls"):
                v = [r[k] for r in tab.get(f, []) if r[k] is not None]
                cells.append(pm((np.mean(v), np.std(v, ddof=1) if len(v) > 1 else float("nan"), len(v)), 2)
                             if v else "—")
        rows.append(f"| {f:g} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def hold(runs):
    rows = ["| bed held for | model | steps | porosity core | CN core | kinetic energy at the end (J) | "
            "largest KE while held (J) | move since equilibrium (d): largest | 99th percentile | rms |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for model in ("present", "hertz_history"):
        # The chain holds the first seed of the case (paper.sh).
        if f"mono50_{model}" not in runs.groups:
            continue
        base_dir = runs.groups[f"mono50_{model}"][0][0]
        with h5py.File(os.path.join(base_dir, "final.h5")) as f:
            x0 = f["particles/position"][:]
            d = 2 * f["particles/radius"][:].mean()
        with open(os.path.join(base_dir, "stats.json")) as f:
            s0 = json.load(f)
        entries = [("0 (at equilibrium)", base_dir, s0)]
        for k in (1, 3, 6):
            g = f"hold/{model}_x{k}"
            if g in runs.groups:
                held = {1: 1, 3: 4, 6: 10}[k]
                entries.append((f"{held}× its settling time", runs.groups[g][0][0], runs.groups[g][0][1]))
        for label, run, s in entries:
            with h5py.File(os.path.join(run, "final.h5")) as f:
                x = f["particles/position"][:]
            move = np.linalg.norm(x - x0, axis=1) / d
            ke_max = "—"
            series = os.path.join(run, "series.csv")
            if run != base_dir and os.path.exists(series):
                a = np.genfromtxt(series, delimiter=",", names=True)
                held = a["kinetic_energy_j"][a["step"] > s0["steps"]]
                ke_max = f"{held.max():.3e}" if len(held) else "—"
            rows.append(f"| {label} | {model} | {s['steps']} | {s['porosity_core']:.4f} | "
                        f"{s['coordination_number_core']:.3f} | {s['kinetic_energy_j']:.3e} | {ke_max} | "
                        f"{move.max():.2e} | {np.percentile(move, 99):.2e} | {np.sqrt((move**2).mean()):.2e} |")
    return "\n".join(rows)


def layers_table(runs):
    rows = ["| layer (d from the floor) | present: porosity | CN | Hertz History: porosity | CN |",
            "|---|---|---|---|---|"]
    prof = {}
    for model in ("present", "hertz_history"):
        for _, s in runs.groups.get(f"mono50_{model}", []):
            for k, l in enumerate(s["layers"]):
                prof.setdefault((model, k), []).append(l)
    nmax = max([k for (_, k) in prof] + [-1]) + 1
    for k in range(nmax):
        cells = []
        for model in ("present", "hertz_history"):
            ls = prof.get((model, k), [])
            for key, dg in (("porosity", 3), ("coordination_number", 2)):
                v = [l[key] for l in ls if l[key] is not None]
                cells.append(pm((np.mean(v), np.std(v, ddof=1) if len(v) > 1 else float("nan"), len(v)), dg)
                             if v else "—")
        rows.append(f"| {k}–{k + 1} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


# ---- figures ----------------------------------------------------------------------------

def savefig(fig, out, name):
    path = os.path.join(out, name)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return name


def mean_rdf(runs, group):
    gs = [np.array(s["rdf"]["g"]) for _, s in runs.groups.get(group, [])]
    if not gs:
        return None, None, None
    r = np.array(runs.groups[group][0][1]["rdf"]["r"])
    return r, np.mean(gs, axis=0), (np.std(gs, axis=0, ddof=1) if len(gs) > 1 else None)


def fig_rdf(runs, out, short, name, number):
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    for ax, d in zip(axes, DIAMETERS):
        for model, label in MODELS:
            r, g, e = mean_rdf(runs, f"{short}{d}_{model}")
            if r is None:
                continue
            n = len(runs.groups[f"{short}{d}_{model}"])
            ax.plot(r, g, color=COLORS[model], lw=1.2, label=f"{label} ({n} seeds)")
            if e is not None:
                ax.fill_between(r, g - e, g + e, color=COLORS[model], alpha=0.25, lw=0)
        if short == "mono":
            pk = np.array(PAPER_RDF_PEAKS[d])
            ax.plot(pk[:, 0], pk[:, 1], "k^", ms=7, label="paper's peaks (Fig. 1)")
        ax.set_title(f"({'abc'[DIAMETERS.index(d)]}) d = {d} µm")
        ax.set_xlabel("r / L (L = 50 µm)")
        ax.set_xlim(0, 5)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("g(r), Eq. 15 (bins 0.02 L)")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Fig. {number}: RDF, {name} size distribution (mean over seeds, band ±1 scatter)")
    fig.tight_layout()
    return savefig(fig, out, f"fig{number}_rdf_{short}.png")


def forces_of(run, what):
    with h5py.File(os.path.join(run, "final.h5")) as f:
        if what == "per_contact":
            return f["contacts/normal_force"][:] / UNIT_FORCE
        v = f[f"particles/{what}_force"][:] if what != "resultant" else (
            f["particles/vdw_force"][:] + f["particles/contact_force"][:])
        return np.linalg.norm(v, axis=1) / UNIT_FORCE


def pooled(runs, group, what):
    vals = [forces_of(run, what) for run, _ in runs.groups.get(group, [])]
    return np.concatenate(vals) if vals else None


def fig_forces(runs, out, what, short, name, number, models, xlabel, log=False):
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, d in zip(axes, DIAMETERS):
        data = {m: pooled(runs, f"{short}{d}_{m}", what) for m, _ in models}
        top = max([np.percentile(v, 99.5) for v in data.values() if v is not None and len(v)] + [1e-9])
        bins = np.linspace(0, top, 41)
        for m, label in models:
            v = data[m]
            if v is None or not len(v):
                continue
            ax.hist(v, bins=bins, density=True, histtype="step", lw=1.4, color=COLORS[m],
                    label=f"{label}: μ = {v.mean():.3f}, σ = {v.std():.3f}")
        ax.set_title(f"({'abc'[DIAMETERS.index(d)]}) d = {d} µm")
        ax.set_xlabel(xlabel)
        if log:
            ax.set_yscale("log")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("probability density")
    fig.suptitle(f"Fig. {number}: {name}")
    fig.tight_layout()
    return savefig(fig, out, f"fig{number}_{what}_{short}.png")


def fig_resultant(runs, out):
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, (short, name) in zip(axes, DISTS):
        for m, label in MODELS:
            for d, ls in zip(DIAMETERS, ["-", "--", ":"]):
                v = pooled(runs, f"{short}{d}_{m}", "resultant")
                if v is None:
                    continue
                ax.hist(v, bins=np.linspace(0, 0.5, 51), density=True, histtype="step", lw=1.2,
                        ls=ls, color=COLORS[m], label=f"{label}, {d} µm: μ = {v.mean():.3f}")
        ax.set_title(name)
        ax.set_xlabel("|ΣF_vdW + ΣF_contact| per particle (E/L)")
        ax.legend(fontsize=6)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("probability density")
    fig.suptitle("Fig. 10: resultant force distributions (balance the weight, 0.08–0.22 E/L, at equilibrium)")
    fig.tight_layout()
    return savefig(fig, out, "fig10_resultant.png")


def fig_controls(runs, out):
    labels, por, pe, cn, ce = [], [], [], [], []
    for g, label in CONTROLS:
        a, b = runs.stat(g, "porosity_core"), runs.stat(g, "coordination_number_core")
        if a is None:
            continue
        labels.append(label)
        por.append(a[0]); pe.append(0 if math.isnan(a[1]) else a[1])
        cn.append(b[0]); ce.append(0 if math.isnan(b[1]) else b[1])
    if not labels:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(13, 0.45 * len(labels) + 1.5), sharey=True)
    y = np.arange(len(labels))
    axes[0].errorbar(por, y, xerr=pe, fmt="o", capsize=3)
    axes[0].axvline(0.395, color="tab:blue", ls="--", lw=1, label="paper, present (0.395)")
    axes[0].axvline(0.384, color="tab:red", ls="--", lw=1, label="paper, Hertz History (0.384)")
    axes[0].set_xlabel("porosity, core window")
    axes[1].errorbar(cn, y, xerr=ce, fmt="o", capsize=3)
    axes[1].axvline(6.25, color="tab:blue", ls="--", lw=1, label="paper, present (6.25)")
    axes[1].axvline(6.61, color="tab:red", ls="--", lw=1, label="paper, Hertz History (6.61)")
    axes[1].set_xlabel("coordination number, core window (factor 1.01)")
    axes[0].set_yticks(y, labels, fontsize=8)
    axes[0].invert_yaxis()
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Control runs, 50 µm monosized (mean ± seed scatter)")
    fig.tight_layout()
    return savefig(fig, out, "controls.png")


def fig_factor(runs, out):
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for model, label in MODELS:
        tab = factor_rows(runs, f"mono50_{model}")
        if not tab:
            continue
        f = sorted(tab)
        for key, ls in (("core", "-"), ("all", "--")):
            m = [np.mean([r[key] for r in tab[x]]) for x in f]
            ax.plot(f, m, ls, marker="o", color=COLORS[model], label=f"{label}, {key}")
    ax.axhline(6.25, color="tab:blue", ls=":", label="paper, present")
    ax.axhline(6.61, color="tab:red", ls=":", label="paper, Hertz History")
    ax.axvline(1.01, color="grey", lw=0.8)
    ax.set_xlabel("contact factor k (contact when |D| < k (d1 + d2)/2)")
    ax.set_ylabel("coordination number")
    ax.set_title("CN against the contact criterion, 50 µm monosized")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return savefig(fig, out, "cn_vs_contact_factor.png")


def fig_layers(runs, out):
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for model, label in MODELS:
        for _, s in runs.groups.get(f"mono50_{model}", [])[:1]:
            d = s["particles"]["mean_diameter_m"]
            z = [0.5 * (l["z_lo"] + l["z_hi"]) / d for l in s["layers"]]
            axes[0].plot([l["porosity"] for l in s["layers"]], z, "o-", color=COLORS[model], label=label)
            axes[1].plot([l["coordination_number"] for l in s["layers"]], z, "o-", color=COLORS[model],
                         label=label)
    axes[0].set_xlabel("porosity of the layer")
    axes[1].set_xlabel("CN of the particles in the layer")
    axes[0].set_ylabel("height of the layer centre (d)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Layers of one diameter, 50 µm monosized (one seed)")
    fig.tight_layout()
    return savefig(fig, out, "layers.png")


def fig_settling(runs, out):
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for model, label in MODELS:
        for run, s in runs.groups.get(f"mono50_{model}", [])[:1]:
            path = os.path.join(run, "series.csv")
            if not os.path.exists(path):
                continue
            a = np.genfromtxt(path, delimiter=",", names=True)
            ax.semilogy(a["time_s"] * 1e3, a["kinetic_energy_j"], color=COLORS[model], label=label)
            eq = s["equilibrium"].get("step")
            if eq:
                ax.axvline(eq * 2e-7 * 1e3, color=COLORS[model], ls=":", lw=1)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("kinetic energy (J)")
    ax.set_title("Pouring and settling, 50 µm monosized (dotted: equilibrium met)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return savefig(fig, out, "settling.png")


# ---- placeholders -----------------------------------------------------------------------

def fill(text, runs, figures):
    def number(m):
        kind, rest = m.group(1), m.group(2).split(":")
        if kind == "d":
            g, base, key = rest
            a, b = runs.stat(g, key), runs.stat(base, key)
            if a is None or b is None:
                return "n/a"
            err = math.sqrt(np.nan_to_num(a[1]) ** 2 / a[2] + np.nan_to_num(b[1]) ** 2 / b[2])
            dg = digits_for(key) + (1 if "porosity" in key else 0)
            return f"{a[0] - b[0]:+.{dg}f} ± {err:.{dg}f}"
        g, key = rest[0], rest[1]
        st = runs.stat(g, key)
        dg = int(rest[2]) if len(rest) > 2 else digits_for(key)
        if st is None:
            return "n/a"
        return pm(st, dg) if kind == "pm" else fmt(st[0], dg)

    def pair(m):
        g, base, key = m.group(1).split(":")
        st = paired(runs, g, base, key)
        dg = digits_for(key) + (1 if "porosity" in key else 0)
        return "n/a" if st is None else signed(st, dg) + f" ({st[2]} seed{'s' if st[2] > 1 else ''})"

    text = re.sub(r"\{\{p:([^}]+)\}\}", pair, text)
    text = re.sub(r"\{\{(pm|m|d):([^}]+)\}\}", number, text)
    blocks = {
        "table:present": lambda: table(runs, "present", "porosity_core", "coordination_number_core"),
        "table:hertz_history": lambda: table(runs, "hertz_history", "porosity_core", "coordination_number_core"),
        "table_bed:present": lambda: table(runs, "present", "porosity_bed", "coordination_number"),
        "table_bed:hertz_history": lambda: table(runs, "hertz_history", "porosity_bed", "coordination_number"),
        "sizes": lambda: sizes(runs),
        "settling": lambda: settling(runs),
        "controls": lambda: controls(runs),
        "factors": lambda: factors(runs),
        "layers": lambda: layers_table(runs),
        "hold": lambda: hold(runs),
    }
    for k, f in blocks.items():
        if "{{" + k + "}}" in text:
            text = text.replace("{{" + k + "}}", f())
    for k, name in figures.items():
        text = text.replace("{{figure:" + k + "}}", f"![{k}]({name})" if name else "(no data)")
    return text


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--template", required=True)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    runs = Runs(a.runs)
    if not runs.groups:
        raise SystemExit(f"paper_report: no finished runs under {a.runs}")
    figures = {}
    for i, (short, name) in enumerate(DISTS):
        figures[f"rdf_{short}"] = fig_rdf(runs, a.out, short, name, i + 1)
        figures[f"vdw_{short}"] = fig_forces(
            runs, a.out, "vdw", short, f"van der Waals force per particle, {name} (present model)",
            i + 4, MODELS[:1], "|ΣF_vdW| per particle (E/L)")
        figures[f"contact_{short}"] = fig_forces(
            runs, a.out, "per_contact", short, f"normal contact force per contact, {name}",
            i + 7, MODELS, "|F_n| per contact (E/L)", log=True)
        figures[f"contact_particle_{short}"] = fig_forces(
            runs, a.out, "contact", short, f"contact force per particle (vector sum), {name}",
            f"{i + 7}b", MODELS, "|ΣF_contact| per particle (E/L)")
    figures["resultant"] = fig_resultant(runs, a.out)
    figures["controls"] = fig_controls(runs, a.out)
    figures["factor"] = fig_factor(runs, a.out)
    figures["layers"] = fig_layers(runs, a.out)
    figures["settling"] = fig_settling(runs, a.out)
    with open(a.template) as f:
        text = f.read()
    if a.quick:
        text = ("> Quick pipeline check (scripts/paper.sh --quick): 300 particles, 20000 steps, "
                "not a result.\n\n" + text)
    with open(os.path.join(a.out, "README.md"), "w") as f:
        f.write(fill(text, runs, figures))


if __name__ == "__main__":
    main()
