"""Speed against error: what each knob of granpack costs in accuracy (scripts/speed_vs_error.sh).

Four studies, each a table and a figure in the report:
- time step: two-body impacts (rebound ratio, contact time, peak overlap, tangential
  rebound) of both models against references: an independent ODE solution of the head-on
  impact (scipy Radau, rtol 1e-11) for the normal measures, granpack at dt = 0.002 T_R for
  the tangential rebound of a 45° impact; with the measured order of convergence; and the settled bed (porosity, coordination number) against the smallest dt,
  with the wall time of each run;
- the dashpot integration (stabilised, explicit) on the same impacts and beds;
- the vdW cutoff (force truncated at the cutoff against cost and the bed);
- the neighbor skin (rebuilds and wall time; the result must be bit-identical).
Runs are cached in --work: a finished run is not repeated.
"""

import argparse
import functools
import json
import math
import os
import subprocess

import h5py
import matplotlib.pyplot as plt
import numpy as np
from scipy.integrate import solve_ivp

T_R = 2.1652e-6  # Rayleigh time of a 50 µm sphere of the Table 1 material (granpack check)
PAPER_DT = 2e-7


class Granpack:
    def __init__(self, binary, config, ranks, work):
        self.bin, self.config, self.ranks, self.work = binary, config, ranks, work

    def collide(self, sets, speed, angle=0.0, wall=False, max_steps=3_000_000):
        args = [self.bin, "collide", self.config, "--speed", str(speed), "--angle", str(angle),
                "--max-steps", str(max_steps)] + (["--wall"] if wall else [])
        for s in sets:
            args += ["--set", s]
        r = subprocess.run(args, capture_output=True, text=True)
        if r.returncode != 0:
            # The run stopped itself (explicit dashpot past its limit, non-finite state).
            return {"failed": (r.stderr.strip().splitlines() or ["?"])[-1]}
        return json.loads(r.stdout)

    def run(self, name, sets):
        """A settling run (cached): its stats.json."""
        out = os.path.join(self.work, name)
        if os.path.exists(os.path.join(out, "stats.json")) and os.path.exists(os.path.join(out, "final.h5")):
            with open(os.path.join(out, "stats.json")) as f:
                return json.load(f)
        args = ["mpirun", "-n", str(self.ranks), self.bin, "run", self.config, "--out", out, "--overwrite"]
        for s in sets:
            args += ["--set", s]
        env = dict(os.environ, RUST_LOG="warn")
        r = subprocess.run(args, capture_output=True, text=True, env=env)
        if r.returncode != 0:
            # granpack's one-line error, not the banner mpirun prints after it.
            lines = [l for l in r.stderr.splitlines() if l.strip() and not set(l.strip()) <= set("-")]
            err = next((l for l in lines if "error" in l.lower()), lines[-1] if lines else "?")
            return {"failed": True, "exit_code": r.returncode, "error": [err]}
        print(f"speed_vs_error: {name} done", flush=True)
        with open(os.path.join(out, "stats.json")) as f:
            return json.load(f)


# ---- independent reference: the head-on impact as an ODE ----------------------------------

def ode_impact(model, v, wall):
    """Relative normal motion of a head-on Hertz impact (Table 1 material, 50 µm), solved
    with scipy's Radau at rtol 1e-11: (e, contact time, peak overlap)."""
    Y, nu, rho, R, e_in, gamma = 1e7, 0.3, 2504.0, 25e-6, 0.95, 2e-5
    y_eff = Y / (2 * (1 - nu * nu))
    m = 4 / 3 * math.pi * R**3 * rho
    m_eff, r_eff = (m, R) if wall else (m / 2, R / 2)
    beta = math.log(e_in) / math.sqrt(math.log(e_in) ** 2 + math.pi**2)

    def force(d, dd):  # d = overlap, dd = d'(t) (= -v_n)
        root = math.sqrt(r_eff * max(d, 0.0))
        kn = 4 / 3 * y_eff * root
        if model == "present":
            return kn * d + 1.5 * gamma * kn * dd
        gn = -2 * math.sqrt(5 / 6) * beta * math.sqrt(2 * y_eff * root * m_eff)
        return kn * d + gn * dd

    def rhs(t, y):
        return [y[1], -force(y[0], y[1]) / m_eff]

    def out(t, y):
        return y[0]

    out.terminal, out.direction = True, -1
    sol = solve_ivp(rhs, [0, 1.0], [0.0, v], method="Radau", rtol=1e-11, atol=[1e-20, 1e-14],
                    events=out, dense_output=True, first_step=1e-12, max_step=1e-7)
    t_end = sol.t_events[0][0]
    d_end = sol.y_events[0][0]
    ts = np.linspace(0, t_end, 20001)
    return -d_end[1] / v, t_end, float(sol.sol(ts)[0].max())


# ---- studies ------------------------------------------------------------------------------

DT_FRACTIONS = [0.02, 0.035, 0.05, 0.0924, 0.15, 0.2, 0.3, 0.5]
MODELS = {
    "hertz_history": ["contact.model=hertz_history"],
    # Two-body present-model impacts without vdW, so that the spheres part again.
    "present": ["contact.model=present", "contact.van_der_waals=false"],
}


def order(dts, errs):
    """Slope of log|err| against log dt over the points with a finite non-zero error."""
    pts = [(math.log(d), math.log(abs(e))) for d, e in zip(dts, errs) if e and math.isfinite(e)]
    if len(pts) < 2:
        return float("nan")
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def two_body(gp, quick):
    fractions = [0.05, 0.0924, 0.2] if quick else DT_FRACTIONS
    res = {}
    for model, sets in MODELS.items():
        for mode in ("stabilised",) if quick else ("stabilised", "explicit"):
            if model == "hertz_history" and mode == "explicit":
                continue  # identical: the Hertz-history dashpot never reaches the limiter
            for v in (0.1,) if quick else (0.1, 1.0):
                key = f"{model}/{mode}/v{v}"
                ref_dt = 0.002 * T_R
                base = sets + [f"contact.damping_integration={mode}"]
                ref = gp.collide(base + [f"run.dt={ref_dt:e}"], v)
                ref_t = gp.collide(base + [f"run.dt={ref_dt:e}"], v, angle=45.0)
                ode = ode_impact(model, v, wall=False)
                rows = []
                for f in [0.002] + fractions:
                    dt = f * T_R
                    r = gp.collide(base + [f"run.dt={dt:e}"], v)
                    t = gp.collide(base + [f"run.dt={dt:e}"], v, angle=45.0)
                    if "failed" in r or "failed" in t:
                        rows.append({"dt_over_tr": f, "dt": dt, "failed": r.get("failed") or t["failed"]})
                        continue
                    rows.append({
                        "dt_over_tr": f, "dt": dt,
                        "separated": r["separated"],
                        "e": r["normal_restitution"], "t_c": r["contact_time_s"],
                        "d_max": r["max_overlap_m"], "e_t": t["tangential_ratio"],
                        # Head-on measures against the ODE solution (independent of
                        # granpack); the tangential rebound against granpack at 0.002 T_R.
                        "err_e": r["normal_restitution"] / ode[0] - 1,
                        "err_tc": r["contact_time_s"] / ode[1] - 1,
                        "err_dmax": r["max_overlap_m"] / ode[2] - 1,
                        "err_et": t["tangential_ratio"] / ref_t["tangential_ratio"] - 1,
                    })
                res[key] = {
                    "reference": {"dt": ref_dt, "e": ref["normal_restitution"],
                                  "t_c": ref["contact_time_s"], "d_max": ref["max_overlap_m"],
                                  "e_t": ref_t["tangential_ratio"]},
                    "ode": {"e": ode[0], "t_c": ode[1], "d_max": ode[2]},
                    "rows": rows,
                }
    return res


def bed_sets(dt, model, extra=()):
    # Hold the equilibrium for the same time (2 ms) at every dt; enough steps to settle.
    hold = int(round(2e-3 / dt))
    return [f"contact.model={model}", f"run.dt={dt:e}", f"equilibrium.hold_steps={hold}",
            f"run.max_steps={int(0.2 / dt)}", "run.checkpoint_interval=0"] + list(extra)


BED_FRACTIONS = [0.023, 0.046, 0.0924, 0.185, 0.37, 0.5, 0.75, 1.0]


def beds(gp, quick, fractions=None):
    fr = [0.05, 0.0924] if quick else (fractions or BED_FRACTIONS)
    q = ["particles.count=300", "box.size=[4.05e-4, 4.05e-4, 4.86e-4]", "run.max_steps=3000",
         "run.stop_at_equilibrium=false"] if quick else []
    out = {}
    for model in ("hertz_history", "present"):
        for mode in (("stabilised", "explicit") if model == "present" else ("stabilised",)):
            for f in fr:
                dt = f * T_R
                name = f"bed/{model}/{mode}/dt{f:g}"
                out[name] = {"dt_over_tr": f, "dt": dt, "model": model, "mode": mode,
                             "stats": gp.run(name, bed_sets(dt, model, [f"contact.damping_integration={mode}"] + q))}
    return out


def cutoffs(gp, quick):
    cs = [1e-6, 2.5e-6] if quick else [0.25e-6, 0.5e-6, 1e-6, 2.5e-6, 5e-6, 10e-6]
    q = ["particles.count=300", "box.size=[4.05e-4, 4.05e-4, 4.86e-4]", "run.max_steps=3000",
         "run.stop_at_equilibrium=false"] if quick else []
    out = {}
    for c in cs:
        name = f"cutoff/{c:g}"
        out[name] = {"cutoff": c, "stats": gp.run(name, ["contact.model=present", f"contact.vdw_cutoff={c:e}",
                                                         "run.checkpoint_interval=0"] + q)}
    return out


def skins(gp, quick):
    sk = [5e-6, 10e-6] if quick else [2.5e-6, 5e-6, 10e-6, 20e-6, 40e-6]
    q = ["particles.count=300", "box.size=[4.05e-4, 4.05e-4, 4.86e-4]", "run.max_steps=3000",
         "run.stop_at_equilibrium=false"] if quick else ["run.max_steps=200000", "run.stop_at_equilibrium=false"]
    out = {}
    for model in ("hertz_history", "present"):
        for s in sk:
            name = f"skin/{model}/{s:g}"
            out[name] = {"skin": s, "model": model,
                         "stats": gp.run(name, [f"contact.model={model}", f"neighbor.skin={s:e}",
                                                "run.checkpoint_interval=0"] + q)}
        # Bit-identity against the default skin (10 µm).
        ref = os.path.join(gp.work, f"skin/{model}/{10e-6:g}", "final.h5")
        for name, row in out.items():
            if row["model"] != model or "failed" in row["stats"]:
                continue
            row["bit_identical"] = same_bits(ref, os.path.join(gp.work, name, "final.h5"))
    return out


COMPONENTS = [
    ("present, all components (the paper)", ["contact.model=present"]),
    ("present, vdW off", ["contact.model=present", "contact.van_der_waals=false"]),
    ("present, rolling friction off", ["contact.model=present", "contact.rolling_friction=false"]),
    ("present, tangential off", ["contact.model=present", "contact.tangential=false"]),
    ("present, vdW and rolling off", ["contact.model=present", "contact.van_der_waals=false",
                                      "contact.rolling_friction=false"]),
    ("hertz_history", ["contact.model=hertz_history"]),
    ("hertz_history, tangential off", ["contact.model=hertz_history", "contact.tangential=false"]),
]


def components(gp, quick):
    """Speed of the reference scene with each component off, the same 200 000 steps
    (pouring and settling), one after the other."""
    q = ["particles.count=300", "box.size=[4.05e-4, 4.05e-4, 4.86e-4]", "run.max_steps=3000"] if quick \
        else ["run.max_steps=200000"]
    out = {}
    for label, sets in COMPONENTS:
        name = "components/" + label.replace(", ", "_").replace(" ", "_")
        out[name] = {"label": label, "stats": gp.run(name, sets + q + ["run.stop_at_equilibrium=false",
                                                                         "run.checkpoint_interval=0"])}
    return out


def same_bits(a, b):
    with h5py.File(a) as fa, h5py.File(b) as fb:
        for k in ("position", "velocity", "angular_velocity"):
            x, y = fa[f"particles/{k}"][:], fb[f"particles/{k}"][:]
            if x.shape != y.shape or not np.array_equal(x.view(np.uint64), y.view(np.uint64)):
                return False
    return True


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--config", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--ranks", type=int, default=1)
    ap.add_argument("--only", default="two_body,beds,cutoffs,skins,components")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--fractions", default="", help="beds: dt / T_R values to run (default: all)")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    fractions = [float(x) for x in a.fractions.split(",") if x]
    parts = {"two_body": two_body, "beds": functools.partial(beds, fractions=fractions),
             "cutoffs": cutoffs, "skins": skins, "components": components}
    gp = Granpack(a.bin, a.config, a.ranks, a.work)
    path = os.path.join(a.work, "results.json")
    results = json.load(open(path)) if os.path.exists(path) else {}
    for part in a.only.split(","):
        results[part] = parts[part](gp, a.quick)
        with open(path, "w") as f:
            json.dump(results, f, indent=1)
    print(f"speed_vs_error: results in {path}")


if __name__ == "__main__":
    main()
