"""A hand-written velocity Verlet of the Doney & Sen (2005) chain in numba:
the code a researcher writes instead of using hertzchain, and the peer
`cargo xtask peers` times it against (data/bench/peers.md).

Units as hertzchain's: mm, µs, mg, kN, J. N spheres between rigid walls,
r_{i+1} = (1 - q) r_i from R1 = 5 mm, SiC (rho = 3.2 mg/mm^3,
D = 0.003266 mm^2/kN), Hertz contacts F = (sqrt(R_eff)/D) delta^{3/2}
(R_eff = r_i r_j/(r_i + r_j); a wall is a flat of the grain material,
R_eff = r_i), unloading force (1 - omega) x loading (the branch chosen per
step from the sign of d(delta)/dt: the paper's scheme), grain 1 struck at
0.01 mm/µs. The run stops at the first peaks of the last grain's kinetic
energy and of the contact forces 1-2 and (N-1)-N (the largest sample
before the first fall above 1e-6 of the input's scale), as hertzchain's
first-peak stop does.

    python vv_numba.py --dt 1e-3 --chains 3..20 --taper 0,0.05,0.1 --omega 0

prints one JSON object per chain (N, q, omega, t_n, f_n, t_stop_us, steps)
and the wall time of the whole set (after a warm-up compiles the kernel).

    python vv_numba.py --dt 1e-3 --chains-file chains.jsonl

runs explicit chains instead (a disorder ensemble's realisations): one JSON
object per line, {"m": [mg, ...], "k": [kN/mm^1.5, ... N + 1 contacts, the
walls' first and last], "omega": w}, struck at grain 1 as above; the output
rows carry the line's "index" instead of N, q.
"""

import argparse
import json
import math
import sys
import time

import numpy as np
from numba import njit

RHO = 3.2
D = 0.003266
R1 = 5.0
V0 = 0.01


def chain(n, q):
    r = R1 * (1.0 - q) ** np.arange(n)
    m = RHO * 4.0 / 3.0 * math.pi * r**3
    k = np.empty(n + 1)
    k[0] = math.sqrt(r[0]) / D
    k[n] = math.sqrt(r[n - 1]) / D
    for j in range(1, n):
        k[j] = math.sqrt(r[j - 1] * r[j] / (r[j - 1] + r[j])) / D
    return m, k


@njit(cache=True, fastmath=False)
def forces(x, v, k, omega, f, a, m):
    """Contact forces f[0..n] (0 the left wall, n the right wall) and
    accelerations a."""
    n = x.shape[0]
    for j in range(n + 1):
        if j == 0:
            d = -x[0]
            rate = -v[0]
        elif j == n:
            d = x[n - 1]
            rate = v[n - 1]
        else:
            d = x[j - 1] - x[j]
            rate = v[j - 1] - v[j]
        if d > 0.0:
            fj = k[j] * d * math.sqrt(d)
            if rate < 0.0:
                fj *= 1.0 - omega
            f[j] = fj
        else:
            f[j] = 0.0
    for i in range(n):
        a[i] = (f[i] - f[i + 1]) / m[i]


@njit(cache=True, fastmath=False)
def run(m, k, omega, dt, t_end):
    n = m.shape[0]
    x = np.zeros(n)
    v = np.zeros(n)
    v[0] = V0
    a = np.zeros(n)
    f = np.zeros(n + 1)
    forces(x, v, k, omega, f, a, m)
    t_in = 0.5 * m[0] * V0 * V0
    # Noise floors: 1e-6 of the input scale (energy, and the force of a
    # struck pair at 1e-6 of its peak overlap scale).
    ke_floor = 1e-6 * t_in
    f_floor = 1e-9 * k[1] * (V0 * 1.0) ** 1.5
    ke_prev, fin_prev, fout_prev = 0.0, 0.0, 0.0
    t_out = -1.0
    f_in = -1.0
    f_out = -1.0
    steps = 0
    t = 0.0
    while t < t_end:
        for i in range(n):
            v[i] += 0.5 * dt * a[i]
            x[i] += dt * v[i]
        # Rates at the half step for the loss branch.
        forces(x, v, k, omega, f, a, m)
        for i in range(n):
            v[i] += 0.5 * dt * a[i]
        t += dt
        steps += 1
        ke = 0.5 * m[n - 1] * v[n - 1] * v[n - 1]
        if t_out < 0.0 and ke < ke_prev and ke_prev > ke_floor:
            t_out = ke_prev
        ke_prev = ke
        fi = f[1]
        if f_in < 0.0 and fi < fin_prev and fin_prev > f_floor:
            f_in = fin_prev
        fin_prev = fi
        fo = f[n - 1]
        if f_out < 0.0 and fo < fout_prev and fout_prev > f_floor:
            f_out = fout_prev
        fout_prev = fo
        if t_out >= 0.0 and f_in >= 0.0 and f_out >= 0.0:
            break
    return t_out / t_in, f_out / f_in, t, steps


def parse_list(s, kind=float):
    if ".." in s:
        a, b = s.split("..")
        return list(range(int(a), int(b.lstrip("=")) + 1))
    return [kind(x) for x in s.split(",")]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("--chains", default="3..20")
    p.add_argument("--taper", default="0,0.05,0.1")
    p.add_argument("--omega", default="0")
    p.add_argument("--t-end", type=float, default=1000.0)
    p.add_argument("--repeat", type=int, default=1, help="time the whole set this many times; report each")
    p.add_argument("--quiet", action="store_true", help="print only the timings")
    p.add_argument("--chains-file", help="explicit chains, one JSON object a line (see above)")
    a = p.parse_args()
    if a.chains_file:
        with open(a.chains_file) as fh:
            rows = [json.loads(line) for line in fh if line.strip()]
        chains = rows
        built = [(i, None, r.get("omega", 0.0), np.array(r["m"], dtype=float), np.array(r["k"], dtype=float))
                 for i, r in enumerate(rows)]
        for i, _, _, m, k in built:
            if k.shape[0] != m.shape[0] + 1:
                sys.exit(f"chain {i}: {m.shape[0]} masses need {m.shape[0] + 1} stiffnesses, got {k.shape[0]}")
    else:
        chains = [(n, q, w) for n in parse_list(a.chains, int) for q in parse_list(a.taper) for w in parse_list(a.omega)]
        built = [(n, q, w, *chain(n, q)) for (n, q, w) in chains]
    run(*chain(3, 0.0), 0.0, a.dt, 1.0)  # compile (or load the cache) before timing
    times = []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        out = [(n, q, w, *run(m, k, w, a.dt, a.t_end)) for (n, q, w, m, k) in built]
        times.append(time.perf_counter() - t0)
    if not a.quiet:
        for n, q, w, t_n, f_n, t_stop, steps in out:
            key = {"index": n} if a.chains_file else {"grains": n, "taper": q}
            print(json.dumps({**key, "omega": w, "t_n": t_n, "f_n": f_n, "t_stop_us": t_stop, "steps": steps}))
    print(json.dumps({"wall_s": times, "chains": len(chains), "dt_us": a.dt}), file=sys.stderr if not a.quiet else sys.stdout)


if __name__ == "__main__":
    main()
