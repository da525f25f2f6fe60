"""docs/validation/: the report of scripts/compare_liggghts.sh (tables and figures).

Fills the placeholders {{impacts}}, {{trajectories}}, {{beds}}, {{seeds}},
{{figure:trajectories}}, {{figure:beds}} and {{v:CASE:PATH}} (a value from results.json)
of the template.
"""

import argparse
import json
import math
import os
import re

import matplotlib.pyplot as plt
import numpy as np


def rel(a, b):
    return abs(a - b) / abs(b) if b else abs(a - b)


def impacts(res):
    rows = ["| impact | v (m/s) | angle | ω₀ (rad/s) | LIGGGHTS v_t, v_n, ω after | granpack R − δ/2: largest relative difference | granpack R (default): v_t, ω relative difference |",
            "|---|---|---|---|---|---|---|"]
    for r in res["impacts"]:
        L = r["liggghts"]
        a, b = r["r_minus_half_overlap"], r["radius"]
        same = max(rel(a[k], L[k]) for k in ("v_n", "spin", "v_t") if L[k] != 0 or a[k] != 0)
        rows.append(f"| {'sphere–wall' if r['wall'] else 'sphere–sphere'} | {r['v']} | {r['angle']}° | {r['spin']} | "
                    f"{L['v_t']:.6g}, {L['v_n']:.6g}, {L['spin']:.6g} | {same:.1e} | "
                    f"{rel(b['v_t'], L['v_t']) if L['v_t'] else 0:.1e}, {rel(b['spin'], L['spin']) if L['spin'] else 0:.1e} |")
    return "\n".join(rows)


def trajectories(res):
    rows = ["| case | lever arm | identical to the bit until step | largest difference > 1e-3 d from step | > 0.1 d from step |",
            "|---|---|---|---|---|"]
    for case, e in res["cases"].items():
        for lever, label in (("r_minus_half_overlap", "R − δ/2 (as LIGGGHTS)"), ("radius", "R (granpack default)")):
            t = e.get(f"trajectory_{lever}")
            if not t:
                continue
            fd = t["first_difference"]
            last_same = max([r["step"] for r in t["rows"] if r["max"] == 0] + [0])
            rows.append(f"| {case} | {label} | {last_same if fd else 'the end (' + str(last_same) + ')'} | "
                        f"{t['parts_1e-3'] or 'never'} | {t['parts_0.1'] or 'never'} |")
    return "\n".join(rows)


def beds(res):
    rows = ["| case | steps | porosity core: granpack | LIGGGHTS | CN core: granpack | LIGGGHTS | porosity bed: granpack | LIGGGHTS | CN all: granpack | LIGGGHTS |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for case, e in res["cases"].items():
        g, l = e["granpack"], e["liggghts"]
        rows.append(f"| {case} | {e['steps']} | {g['porosity_core']:.4f} | {l['porosity_core']:.4f} | "
                    f"{g['coordination_number_core']:.3f} | {l['coordination_number_core']:.3f} | "
                    f"{g['porosity_bed']:.4f} | {l['porosity_bed']:.4f} | "
                    f"{g['coordination_number']:.3f} | {l['coordination_number']:.3f} |")
    return "\n".join(rows)


def seed_stats(res, prefix="mono50/"):
    out = {}
    for code in ("granpack", "liggghts"):
        for key in ("porosity_core", "coordination_number_core", "porosity_bed", "coordination_number"):
            v = [e[code][key] for c, e in res["cases"].items() if c.startswith(prefix)]
            out[(code, key)] = (np.mean(v), np.std(v, ddof=1) if len(v) > 1 else float("nan"), len(v))
    for key in ("porosity_core", "coordination_number_core"):
        d = [e["granpack"][key] - e["liggghts"][key] for c, e in res["cases"].items() if c.startswith(prefix)]
        out[("diff", key)] = (np.mean(d), np.std(d, ddof=1) if len(d) > 1 else float("nan"), len(d))
    return out


def seeds(res):
    s = seed_stats(res)
    n = s[("granpack", "porosity_core")][2]
    rows = [f"| 50 µm monosized, {n} seeds | porosity core | CN core | porosity bed | CN all |",
            "|---|---|---|---|---|"]
    for code, label in (("granpack", "granpack"), ("liggghts", "LIGGGHTS 3.8")):
        cells = [f"{s[(code, k)][0]:.4f} ± {s[(code, k)][1]:.4f}" if "porosity" in k else
                 f"{s[(code, k)][0]:.3f} ± {s[(code, k)][1]:.3f}"
                 for k in ("porosity_core", "coordination_number_core", "porosity_bed", "coordination_number")]
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    dp, dc = s[("diff", "porosity_core")], s[("diff", "coordination_number_core")]
    rows.append(f"| granpack − LIGGGHTS, same start (mean ± scatter of the {n} differences) | "
                f"{dp[0]:+.4f} ± {dp[1]:.4f} | {dc[0]:+.3f} ± {dc[1]:.3f} | | |")
    return "\n".join(rows)


def fig_trajectories(res, out):
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    k = 0
    for case, e in res["cases"].items():
        for lever, ls in (("r_minus_half_overlap", "-"), ("radius", "--")):
            t = e.get(f"trajectory_{lever}")
            if not t:
                continue
            st = np.array([r["step"] for r in t["rows"]])
            mx = np.array([max(r["max"], 1e-17) for r in t["rows"]])
            ax.semilogy(st, mx, ls, color=colors[k % len(colors)],
                        label=f"{case}, lever {'R − δ/2' if lever != 'radius' else 'R'}")
        k += 1
    ax.axhline(1e-3, color="grey", lw=0.8)
    ax.set_xlabel("step")
    ax.set_ylabel("largest |x_granpack − x_LIGGGHTS| / d (1e-17: identical)")
    ax.set_title("Same start, both codes: early trajectories")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "liggghts_trajectories.png"), dpi=90)
    plt.close(fig)
    return "liggghts_trajectories.png"


def fig_beds(res, out):
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    cases = list(res["cases"])
    y = np.arange(len(cases))
    for ax, key, label in ((axes[0], "porosity_core", "porosity, core"),
                           (axes[1], "coordination_number_core", "CN, core (factor 1.01)")):
        ax.plot([res["cases"][c]["granpack"][key] for c in cases], y, "o", label="granpack")
        ax.plot([res["cases"][c]["liggghts"][key] for c in cases], y, "s", mfc="none", label="LIGGGHTS 3.8")
        ax.set_yticks(y, cases, fontsize=7)
        ax.set_xlabel(label)
        ax.invert_yaxis()
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Settled Hertz-history beds from the same start")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "liggghts_beds.png"), dpi=90)
    plt.close(fig)
    return "liggghts_beds.png"


def value(res, path):
    d = res
    for p in path.split("."):
        d = d[int(p)] if isinstance(d, list) else d[p]
    return d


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
    with open(a.template) as f:
        text = f.read()
    figs = {"trajectories": fig_trajectories(res, a.out), "beds": fig_beds(res, a.out)}
    s = seed_stats(res)
    blocks = {"impacts": impacts(res), "trajectories": trajectories(res), "beds": beds(res),
              "seeds": seeds(res)}
    for k, v in blocks.items():
        text = text.replace("{{" + k + "}}", v)
    for k, v in figs.items():
        text = text.replace("{{figure:" + k + "}}", f"![{k}]({v})")

    def sub(m):
        kind, rest = m.group(1), m.group(2)
        if kind == "s":
            code, key, dg = rest.split(":")
            mean, std, _ = s[(code, key)]
            return f"{mean:.{dg}f} ± {std:.{dg}f}" if not math.isnan(std) else f"{mean:.{dg}f}"
        path, dg = rest.rsplit(":", 1)
        return f"{value(res, path):.{dg}g}"

    text = re.sub(r"\{\{(s|v):([^}]+)\}\}", sub, text)
    if a.quick:
        text = "> Quick pipeline check (scripts/compare_liggghts.sh --quick): not a result.\n\n" + text
    with open(os.path.join(a.out, "liggghts.md"), "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
