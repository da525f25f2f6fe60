"""docs/speed-vs-error.md: tables and figures from the results of speed_vs_error.py.

Placeholders of the template: {{two_body:MODEL/MODE/vSPEED}}, {{orders}}, {{beds}},
{{cutoffs}}, {{skins}}, {{components}}, {{figure:NAME}} (two_body, beds, cutoffs, skins),
{{paper:GROUP:KEY}} (a paper-study run of seed 20140103), and {{scatter:KEY}} (the seed scatter of the paper study's 50 µm monosized cases, from
--paper-runs, used as the yardstick of the bed tables).
"""

import argparse
import glob
import json
import math
import os
import re

import matplotlib.pyplot as plt
import numpy as np

T_R = 2.1652e-6
PAPER_FRACTION = 2e-7 / T_R


def fmt(x, spec):
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def fit_order(rows, key, upto=0.1):
    pts = [(math.log(r["dt_over_tr"]), math.log(abs(r[key]))) for r in rows
           if "failed" not in r and r["dt_over_tr"] <= upto and r[key] and r["dt_over_tr"] > 0.003]
    if len(pts) < 3:
        return float("nan")
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def two_body_table(res, key):
    e = res.get("two_body", {}).get(key)
    if e is None:
        return f"({key}: not measured in this run)"
    rows = ["| dt / T_R | dt (s) | rebound ratio e | error of e | of contact time | of peak overlap | of 45° tangential rebound |",
            "|---|---|---|---|---|---|---|"]
    for r in e["rows"]:
        mark = " (paper)" if abs(r["dt_over_tr"] - PAPER_FRACTION) < 1e-3 else ""
        if "failed" in r:
            msg = r["failed"].split("error: ")[-1][:90]
            rows.append(f"| {r['dt_over_tr']:g}{mark} | {r['dt']:.3e} | unstable: {msg}… | | | | |")
            continue
        bad = "" if r["separated"] else " (did not part)"
        rows.append(f"| {r['dt_over_tr']:g}{mark} | {r['dt']:.3e} | {r['e']:.6g}{bad} | {r['err_e']:+.2e} | "
                    f"{r['err_tc']:+.2e} | {r['err_dmax']:+.2e} | {r['err_et']:+.2e} |")
    o = e["ode"]
    rows.append(f"| ODE reference | | {o['e']:.6g} | contact time {o['t_c']:.5e} s | peak overlap {o['d_max']:.5e} m | | |")
    return "\n".join(rows)


def orders(res):
    rows = ["| impact | order of e | of contact time | of peak overlap | of tangential rebound |",
            "|---|---|---|---|---|"]
    for key, e in res["two_body"].items():
        rows.append(f"| {key} | " + " | ".join(fmt(fit_order(e["rows"], k), ".2f")
                                              for k in ("err_e", "err_tc", "err_dmax", "err_et")) + " |")
    return "\n".join(rows)


def fig_two_body(res, out):
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), sharex=True)
    styles = {"hertz_history/stabilised": ("tab:red", "-"), "present/stabilised": ("tab:blue", "-"),
              "present/explicit": ("tab:blue", ":")}
    for key, e in res["two_body"].items():
        model_mode, speed = key.rsplit("/", 1)
        c, ls = styles.get(model_mode, ("k", "-"))
        mk = "o" if speed == "v0.1" else "s"
        rows = [r for r in e["rows"] if "failed" not in r and r["dt_over_tr"] > 0.003]
        x = [r["dt_over_tr"] for r in rows]
        for ax, k in zip(axes, ("err_e", "err_tc", "err_dmax")):
            ax.loglog(x, [max(abs(r[k]), 1e-9) for r in rows], ls, marker=mk, color=c, ms=4,
                      label=f"{model_mode}, {speed[1:]} m/s")
    for ax, t in zip(axes, ("rebound ratio e", "contact time", "peak overlap")):
        ax.axvline(PAPER_FRACTION, color="grey", lw=0.8)
        ax.set_title(f"|relative error| of the {t}")
        ax.set_xlabel("dt / T_R (grey: the paper's dt)")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    fig.suptitle("Two-body head-on impacts against the ODE reference")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "two_body.png"), dpi=90)
    plt.close(fig)
    return "two_body.png"


def bed_rows(res):
    out = {}
    for name, b in res.get("beds", {}).items():
        out.setdefault((b["model"], b["mode"]), []).append(b)
    for v in out.values():
        v.sort(key=lambda b: b["dt_over_tr"])
    return out


def beds_table(res):
    rows = ["| model | dashpot | dt / T_R | steps to equilibrium | wall time (s) | porosity core | CN core | Δ porosity vs smallest dt | Δ CN | max dt·Σc/m |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for (model, mode), bs in bed_rows(res).items():
        ref = next((b["stats"] for b in bs if "failed" not in b["stats"]), None)
        for b in bs:
            s = b["stats"]
            mark = " (paper)" if abs(b["dt_over_tr"] - PAPER_FRACTION) < 1e-3 else ""
            if "failed" in s:
                msg = (s.get("error") or ["?"])[-1].split("error: ")[-1][:80]
                rows.append(f"| {model} | {mode} | {b['dt_over_tr']:g}{mark} | failed: {msg}… | | | | | | |")
                continue
            eq = s["equilibrium"].get("step")
            rows.append(f"| {model} | {mode} | {b['dt_over_tr']:g}{mark} | {eq if eq else 'not reached (' + str(s['steps']) + ')'} | "
                        f"{s['wall_time_s']:.0f} | {s['porosity_core']:.4f} | {s['coordination_number_core']:.3f} | "
                        f"{s['porosity_core'] - ref['porosity_core']:+.4f} | "
                        f"{s['coordination_number_core'] - ref['coordination_number_core']:+.3f} | "
                        f"{s['damping']['max_stability_number']:.3g} |")
    return "\n".join(rows)


def fig_beds(res, out, scatter):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    colors = {"hertz_history": "tab:red", "present": "tab:blue"}
    for (model, mode), bs in bed_rows(res).items():
        ok = [b for b in bs if "failed" not in b["stats"]]
        if not ok:
            continue
        ref = ok[0]["stats"]
        w = [b["stats"]["wall_time_s"] for b in ok]
        for ax, k in zip(axes, ("porosity_core", "coordination_number_core")):
            ax.plot(w, [b["stats"][k] - ref[k] for b in ok], "o-" if mode == "stabilised" else "s:",
                    color=colors[model], label=f"{model}, {mode}")
            for b in ok:
                ax.annotate(f"{b['dt_over_tr']:g}", (b["stats"]["wall_time_s"], b["stats"][k] - ref[k]),
                            fontsize=6, xytext=(3, 3), textcoords="offset points")
    for ax, k, t in zip(axes, ("porosity_core", "coordination_number_core"), ("porosity (core)", "CN (core)")):
        for model, c in colors.items():
            sd = scatter.get((model, k))
            if sd:
                ax.axhspan(-sd, sd, color=c, alpha=0.1)
        ax.axhline(0, color="grey", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("wall time of the run (s); labels: dt / T_R")
        ax.set_ylabel(f"{t} − value at the smallest dt")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Settled bed against the time step (bands: ±1 seed scatter of the paper study)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "beds.png"), dpi=90)
    plt.close(fig)
    return "beds.png"


def ranks_of(entries):
    """'N ranks' of a set of runs (their stats.json say), for the speed labels."""
    n = sorted({e["stats"].get("ranks") for e in entries if "failed" not in e["stats"]} - {None})
    return ", ".join(map(str, n)) + (" rank" if n == [1] else " ranks") if n else "ranks unknown"


def vdw_force(h, r=25e-6, ha=6.5e-20):
    a = h * h + 4 * r * h
    b = a + 4 * r * r
    return ha / 6 * 64 * r**6 * (h + 2 * r) / (a * a * b * b)


def cutoffs_table(res):
    rows = [f"| vdW cutoff (µm) | F(h_cut) / F(h_min) | F(h_cut) / weight | particle-steps/s ({ranks_of(res.get('cutoffs', {}).values())}) | wall time (s) | porosity core | CN core | vdW per particle (E/L) |",
            "|---|---|---|---|---|---|---|---|"]
    weight = 4 / 3 * math.pi * 25e-6**3 * 2504 * 9.81
    for name, c in sorted(res.get("cutoffs", {}).items(), key=lambda kv: kv[1]["cutoff"]):
        s = c["stats"]
        f = vdw_force(c["cutoff"])
        mark = " (default)" if abs(c["cutoff"] - 2.5e-6) < 1e-12 else ""
        rows.append(f"| {c['cutoff'] * 1e6:g}{mark} | {f / vdw_force(10e-9):.1e} | {f / weight:.1e} | "
                    f"{s['particle_steps_per_second']:.3e} | {s['wall_time_s']:.0f} | {s['porosity_core']:.4f} | "
                    f"{s['coordination_number_core']:.3f} | {s['forces']['vdw']['mean']:.4f} |")
    return "\n".join(rows)


def fig_cutoffs(res, out):
    cs = sorted(res.get("cutoffs", {}).values(), key=lambda c: c["cutoff"])
    if not cs:
        return None
    fig, ax = plt.subplots(figsize=(6, 4))
    x = [c["stats"]["particle_steps_per_second"] for c in cs]
    y = [vdw_force(c["cutoff"]) / vdw_force(10e-9) for c in cs]
    ax.loglog(x, y, "o-")
    for c, xi, yi in zip(cs, x, y):
        ax.annotate(f"{c['cutoff'] * 1e6:g} µm", (xi, yi), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel(f"particle-steps per second ({ranks_of(cs)})")
    ax.set_ylabel("truncated force F(h_cut) / F(h_min)")
    ax.set_title("vdW cutoff: truncation error against speed")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "cutoffs.png"), dpi=90)
    plt.close(fig)
    return "cutoffs.png"


def skins_table(res):
    rows = [f"| model | skin (µm) | list rebuilds | particle-steps/s ({ranks_of(res.get('skins', {}).values())}) | wall time (s) | final state bit-identical to the 10 µm skin |",
            "|---|---|---|---|---|---|"]
    for name, s in sorted(res.get("skins", {}).items(), key=lambda kv: (kv[1]["model"], kv[1]["skin"])):
        st = s["stats"]
        if "failed" in st:
            rows.append(f"| {s['model']} | {s['skin'] * 1e6:g} | failed | | | |")
            continue
        rows.append(f"| {s['model']} | {s['skin'] * 1e6:g}{' (default)' if abs(s['skin'] - 10e-6) < 1e-12 else ''} | "
                    f"{st['neighbor_rebuilds']} | {st['particle_steps_per_second']:.3e} | {st['wall_time_s']:.0f} | "
                    f"{'yes' if s.get('bit_identical') else 'NO'} |")
    return "\n".join(rows)


def fig_skins(res, out):
    fig, ax = plt.subplots(figsize=(6, 4))
    for model, c in (("hertz_history", "tab:red"), ("present", "tab:blue")):
        ss = sorted([s for s in res.get("skins", {}).values() if s["model"] == model and "failed" not in s["stats"]],
                    key=lambda s: s["skin"])
        if ss:
            ax.plot([s["skin"] * 1e6 for s in ss], [s["stats"]["particle_steps_per_second"] for s in ss], "o-",
                    color=c, label=model)
    ax.set_xscale("log")
    ax.set_xlabel("neighbor skin (µm)")
    ax.set_ylabel(f"particle-steps per second ({ranks_of(res.get('skins', {}).values())})")
    ax.set_title("Skin: speed only (results bit-identical)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "skins.png"), dpi=90)
    plt.close(fig)
    return "skins.png"


def components_table(res, paper):
    comps = res.get("components", {})
    base = {"present": None, "hertz_history": None}
    for c in comps.values():
        if c["label"] == "present, all components (the paper)":
            base["present"] = c["stats"]["particle_steps_per_second"]
        if c["label"] == "hertz_history":
            base["hertz_history"] = c["stats"]["particle_steps_per_second"]
    effect = {"present, vdW off": "control/present_no_vdw", "present, rolling friction off": "control/present_no_rolling",
              "present, tangential off": "control/present_no_tangential",
              "hertz_history, tangential off": "control/hh_no_tangential"}
    rows = [f"| scene (reference: 4500 spheres, 50 µm, 200 000 steps) | particle-steps/s ({ranks_of(comps.values())}) | speed against all on | Δ porosity core (paper-study control, same seeds) | Δ CN core |",
            "|---|---|---|---|---|"]
    for c in comps.values():
        s = c["stats"]
        if "failed" in s:
            continue
        ref = base["hertz_history" if c["label"].startswith("hertz") else "present"]
        ratio = f"{s['particle_steps_per_second'] / ref:.2f}×" if ref else "—"
        g = effect.get(c["label"])
        dp = dc = "—"
        if g and paper:
            b = "mono50_hertz_history" if c["label"].startswith("hertz") else "mono50_present"
            dp = diff(paper, g, b, "porosity_core", 4)
            dc = diff(paper, g, b, "coordination_number_core", 3)
        rows.append(f"| {c['label']} | {s['particle_steps_per_second']:.3e} | "
                    f"{ratio} | {dp} | {dc} |")
    return "\n".join(rows)


def paper_values(root):
    """Seed values of the paper study: group -> key -> {seed: value}."""
    out = {}
    for path in glob.glob(os.path.join(root, "**", "stats.json"), recursive=True):
        rel = os.path.relpath(os.path.dirname(path), root)
        seed = os.path.basename(rel)
        if not seed.startswith("seed-") or not os.path.exists(os.path.join(os.path.dirname(path), "final.h5")):
            continue
        with open(path) as f:
            s = json.load(f)
        g = out.setdefault(os.path.dirname(rel), {})
        for k in ("porosity_core", "coordination_number_core"):
            g.setdefault(k, {})[seed] = s[k]
    return out


def diff(paper, g, base, key, dg):
    """g − base paired by seed (same sizes and start): mean ± scatter of the differences."""
    a, b = paper.get(g, {}).get(key, {}), paper.get(base, {}).get(key, {})
    d = [a[k] - b[k] for k in sorted(a) if k in b]
    if not d:
        return "—"
    sd = f" ± {np.std(d, ddof=1):.{dg}f}" if len(d) > 1 else ""
    return f"{np.mean(d):+.{dg}f}{sd} ({len(d)} seed{'s' if len(d) > 1 else ''})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--results", required=True)
    ap.add_argument("--out", required=True, help="the report file (figures go beside it, in a folder of its name)")
    ap.add_argument("--template", required=True)
    ap.add_argument("--paper-runs", default="")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    with open(a.results) as f:
        res = json.load(f)
    figdir = os.path.splitext(a.out)[0]
    os.makedirs(figdir, exist_ok=True)
    rel = os.path.basename(figdir)
    paper = paper_values(a.paper_runs) if a.paper_runs and os.path.isdir(a.paper_runs) else {}
    scatter = {}
    for model in ("present", "hertz_history"):
        for k in ("porosity_core", "coordination_number_core"):
            v = list(paper.get(f"mono50_{model}", {}).get(k, {}).values())
            if len(v) > 1:
                scatter[(model, k)] = float(np.std(v, ddof=1))
    figs = {"two_body": fig_two_body(res, figdir)} if "two_body" in res else {}
    if "beds" in res:
        figs["beds"] = fig_beds(res, figdir, scatter)
    if "cutoffs" in res:
        figs["cutoffs"] = fig_cutoffs(res, figdir)
    if "skins" in res:
        figs["skins"] = fig_skins(res, figdir)
    with open(a.template) as f:
        text = f.read()
    text = re.sub(r"\{\{two_body:([^}]+)\}\}", lambda m: two_body_table(res, m.group(1)), text)
    blocks = {"orders": lambda: orders(res), "beds": lambda: beds_table(res), "cutoffs": lambda: cutoffs_table(res),
              "skins": lambda: skins_table(res), "components": lambda: components_table(res, paper)}
    for k, f in blocks.items():
        if "{{" + k + "}}" in text:
            text = text.replace("{{" + k + "}}", f() if k in res or (k == "orders" and "two_body" in res) else "(not measured)")
    for k, v in figs.items():
        text = text.replace("{{figure:" + k + "}}", f"![{k}]({rel}/{v})" if v else "(no data)")
    text = re.sub(r"\{\{figure:[^}]+\}\}", "(not measured)", text)
    # {{paper:GROUP:KEY}}: a paper-study run of the first seed (the seed of the beds here).
    text = re.sub(r"\{\{paper:([^}:]+):([^}]+)\}\}",
                  lambda m: fmt(paper.get(m.group(1), {}).get(m.group(2), {}).get("seed-20140103"),
                                ".4f" if "porosity" in m.group(2) else ".3f"), text)
    text = re.sub(r"\{\{scatter:([^}:]+):([^}]+)\}\}",
                  lambda m: fmt(scatter.get((m.group(1), m.group(2))), ".4f"), text)
    if a.quick:
        text = "> Quick pipeline check (scripts/speed_vs_error.sh --quick): not a result.\n\n" + text
    with open(a.out, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
