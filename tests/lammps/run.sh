#!/bin/bash
# Runs the LAMMPS hooke pair/wall decks for v in {0.01,0.1,1.0} and prints a table.
# Usage: ./run.sh [extra lmp args, e.g. -var gap 0.21e-6]
#        raw per-step output goes to $OUT/<case>_v<v>.txt (OUT defaults to out)
set -euo pipefail
cd "$(dirname "$0")"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
LMP=${LMP:-lmp}
OUT=${OUT:-${TMPDIR:-/tmp}/granpack-lammps}; export OUT
mkdir -p "$OUT"
for c in pair wall; do
  for v in 0.01 0.1 1.0; do
    echo "+ $LMP -in in.hooke_$c -log none -var v $v $* > $OUT/${c}_v$v.txt" >&2
    $LMP -in in.hooke_$c -log none -var v $v "$@" > "$OUT/${c}_v$v.txt"
  done
done
python3 - <<'PY'
import math, re, os
OUT = os.environ["OUT"]
dt = float(re.search(r"Time step\s*:\s*(\S+)", open(f"{OUT}/pair_v1.0.txt").read()).group(1))
R = 25e-6; rho = 2504.0; kn = 10.0; e = 0.95
m = 4.0/3.0*math.pi*R**3*rho
zeta = -math.log(e)/math.sqrt(math.pi**2 + math.log(e)**2)
print("version:", open(f"{OUT}/pair_v1.0.txt").readline().strip())
print(f"dt = {dt:g} s, m = {m:.15g} kg, zeta = {zeta:.15g}")
rows = []
for case in ("pair", "wall"):
    ms = m/2 if case == "pair" else m
    c = 2*zeta*math.sqrt(kn*ms)
    w0 = math.sqrt(kn/ms); wd = w0*math.sqrt(1-zeta**2); tc = math.pi/wd
    # continuous-law max overlap (per unit approach speed): v/wd * exp(-zeta w0 t*) sin(wd t*)
    ts = math.atan2(wd, zeta*w0)/wd
    dmax1 = math.exp(-zeta*w0*ts)*math.sin(wd*ts)/wd
    # eta_n of LAMMPS' later 'coeff_restitution' option, to show it equals c
    eta_cr = math.sqrt(4*ms*kn/(1+(math.pi/math.log(e))**2))
    print(f"{case}: m* = {ms:.15g}  c = {c:.15g}  eta_coeff_restitution = {eta_cr:.15g}  "
          f"omega0 = {w0:.15g}  omega_d = {wd:.15g}  pi/omega_d = {tc:.15g} s ({tc/dt:.6f} steps)")
    for v in ("0.01", "0.1", "1.0"):
        txt = open(f"{OUT}/{case}_v{v}.txt").read()
        cl = re.search(r"CLOSED .*c=(\S+) .*tc=(\S+)", txt)
        assert abs(float(cl.group(1))/c - 1) < 1e-14 and abs(float(cl.group(2))/tc - 1) < 1e-14
        S = [l.split()[1:] for l in txt.splitlines() if l.startswith("S ")]
        step = [int(s[0]) for s in S]; d = [float(s[1]) for s in S]
        vr = [abs(float(s[3]) - float(s[2])) if case == "pair" else float(s[2]) for s in S]
        on = [i for i in range(len(d)) if d[i] > 0]
        assert on == list(range(on[0], on[-1]+1)), "contact not contiguous"
        assert d[-1] < 0 and vr[-1] == vr[on[-1]+1], "not separated / speed not constant after"
        n = len(on); V = float(v)
        rows.append((v, case, n, n*dt, vr[-1]/V, max(d), dmax1*V, tc, step[on[0]], step[on[-1]], d[on[0]-1], d[on[0]]))
print()
print(f"{'v':>5} {'case':>4} {'steps':>5} {'duration (s)':>22} {'rebound ratio':>18} {'max overlap (m)':>22} "
      f"{'cont. max ovl (m)':>22} {'pi/omega_d (s)':>22} {'first,last':>11} {'d(first-1)':>10} {'d(first)':>10}")
for r in rows:
    print(f"{r[0]:>5} {r[1]:>4} {r[2]:>5} {r[3]:>22.15g} {r[4]:>18.15g} {r[5]:>22.15g} {r[6]:>22.15g} "
          f"{r[7]:>22.15g} {str(r[8])+','+str(r[9]):>11} {r[10]:>10.3g} {r[11]:>10.3g}")
PY
