"""docs/validation/size_distributions.png: the sizes granpack draws for the lognormal and
measured-table examples against the distributions asked for, by number and by volume.

The targets are written here from the example files' own numbers (the lognormal's d10,
d50 and d90 by volume; the table's cumulative percent, linear between rows, cut and
renormalised), not from granpack; the number targets are the volume density over d^3,
integrated numerically. The legend gives the Kolmogorov-Smirnov distance of
each sample and the 99% critical value 1.628/sqrt(n) (by volume, n is the effective
count (sum d^3)^2 / sum d^6).
"""

import argparse
import math
import os
import subprocess
import tomllib

import h5py
import matplotlib.pyplot as plt
import numpy as np
from scipy.stats import norm

Z90 = norm.ppf(0.9)


def drawn(binary, cfg, n, work):
    """The diameters a run of 0 steps places for `cfg` at n spheres (box scaled to fit)."""
    out = os.path.join(work, os.path.basename(cfg)[:-5])
    s = (n / 4500) ** (1 / 3)
    box = f"box.size=[{1e-3 * s!r}, {1e-3 * s!r}, {1.2e-3 * s!r}]"
    subprocess.run(["env", "RUST_LOG=warn", binary, "run", cfg, "--out", out, "--overwrite", "--set", f"particles.count={n}",
                    "--set", box, "--set", "run.max_steps=0", "--set", "run.checkpoint_interval=0"],
                   check=True, stdout=subprocess.DEVNULL)
    with h5py.File(os.path.join(out, "final.h5")) as f:
        return np.sort(2 * f["particles/radius"][:])


def lognormal_target(p):
    """The volume cdf of the lognormal through d10/d50/d90, cut at d50 * sg^(+-t)."""
    sigma = math.log(p["d90"] / p["d10"]) / (2 * Z90)
    mu = (math.log(p["d10"]) + math.log(p["d50"]) + math.log(p["d90"])) / 3
    t = p["truncation_sigmas"]
    lo, hi = math.exp(mu - t * sigma), math.exp(mu + t * sigma)
    a, b = norm.cdf(-t), norm.cdf(t)
    return lambda d: np.clip((norm.cdf((np.log(np.clip(d, lo, hi)) - mu) / sigma) - a) / (b - a), 0, 1)


def table_target(p, folder):
    """The table's volume cdf: its percent column linear in d, cut to [min, max]."""
    rows = [l.split(",") for l in open(os.path.join(folder, p["table_file"]))
            if l.strip() and not l.startswith("#")][1:]
    d = np.array([float(r[0]) for r in rows]) * 1e-6
    f = np.array([float(r[1]) for r in rows]) / 100
    lo, hi = p.get("min_diameter", 0) or d[0], p.get("max_diameter", 0) or d[-1]
    at = lambda x: np.interp(x, d, f)
    return lambda x: np.clip((at(np.clip(x, lo, hi)) - at(lo)) / (at(hi) - at(lo)), 0, 1)


def number_cdf(vol_cdf, lo, hi):
    """The number cdf a volume cdf implies: its density over d^3, integrated on a fine grid."""
    g = np.linspace(lo, hi, 20001)
    dens = np.gradient(vol_cdf(g), g) / g ** 3
    c = np.concatenate([[0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(g))])
    return lambda x: np.interp(x, g, c / c[-1])


def ks(d, w, cdf):
    c = np.cumsum(w) / w.sum()
    before = np.concatenate([[0], c[:-1]])
    t = cdf(d)
    n_eff = w.sum() ** 2 / (w ** 2).sum()
    return float(max(np.abs(t - before).max(), np.abs(c - t).max())), n_eff


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--count", type=int, default=100_000)
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    examples = [("lognormal_d10_d50_d90", "lognormal from d10/d50/d90 by volume", lognormal_target),
                ("measured_table", "measured table by volume, cut 40-100 µm", None)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (name, title, target) in zip(axes, examples):
        cfg = f"configs/examples/{name}.toml"
        p = tomllib.load(open(cfg, "rb"))["particles"]
        vol_cdf = target(p) if target else table_target(p, "configs/examples")
        d = drawn(a.bin, cfg, a.count, a.work)
        grid = np.linspace(d[0], d[-1], 400)
        num_cdf = number_cdf(vol_cdf, d[0], d[-1])
        for weight, label, colour, cdf in ((np.ones_like(d), "by number", "tab:blue", num_cdf),
                                           (d ** 3, "by volume", "tab:red", vol_cdf)):
            c = np.cumsum(weight) / weight.sum()
            dist, n = ks(d, weight, cdf)
            ax.plot(grid * 1e6, cdf(grid), color="k", lw=1, ls="--" if weight is not d else ":")
            ax.step(d * 1e6, c, where="post", color=colour, lw=1.2,
                    label=f"drawn {label} (KS {dist:.4f}, 99% critical {1.628 / math.sqrt(n):.4f})")
        ax.plot([], [], color="k", lw=1, ls="--", label="targets (number: volume density / d³)")
        ax.set_title(f"{title}, {a.count} spheres", fontsize=10)
        ax.set_xlabel("diameter (µm)")
        ax.set_ylabel("cumulative fraction")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    fig.savefig(a.out, dpi=120)
    print(f"size_figures: {a.out}")


if __name__ == "__main__":
    main()
