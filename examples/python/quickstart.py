"""hertzchain from Python: the paper's Fig. 3 and its phase diagram in a few lines.

    pip install ./crates/python matplotlib
    python examples/python/quickstart.py          # writes quickstart_fig3.png, quickstart_tn.png

Fig. 3 of Doney & Sen (2005): the kinetic energy of grain 20 over time for
q = 0, 0.05, 0.1 at omega = 0.05 -- the first arrival shrinks with the taper,
and a later, larger spike comes back from the far wall near 225 us.
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import hertzchain as hc

out = sys.argv[1] if len(sys.argv) > 1 else "quickstart"

# Fig. 3: one series per taper (Verlet at its default step, every 20th step).
fig, ax = plt.subplots(figsize=(7, 4.2))
for q in (0.0, 0.05, 0.1):
    r = hc.run(grains=20, taper=q, omega=0.05, series=True, series_grains=[20], every=20, t_end_us=300.0)
    s = r.series
    ax.plot(s.t_us, s.ke_j[0], lw=1.0, label=f"q = {q:g}  (T_N = {r.t_n:.3g})")
    print(f"q = {q:<5g} T_N = {r.t_n:.6f} at {r.t_out_time_us:.2f} us, F_N = {r.f_n:.6f}")
ax.set_yscale("log")
ax.set_ylim(1e-6, 0.1)
ax.set_xlabel("time (µs)")
ax.set_ylabel("kinetic energy of grain 20 (J)")
ax.set_title("N = 20, ω = 0.05 (Doney & Sen 2005, Fig. 3)")
ax.legend()
fig.tight_layout()
fig.savefig(f"{out}_fig3.png", dpi=150)

# T_N over (q, omega) at N = 20 from a sweep (RK45, both cores), with the fitted law.
df = hc.sweep(grains=20, taper=np.round(np.arange(0, 0.101, 0.01), 2), omega=np.round(np.arange(0, 0.101, 0.01), 2))
law = hc.fit(df, grains=20, form="paper")
print(f"fit (Eq. 17 form): A = {law.a:.5f} (paper 0.35544), RMS ln residual {law.rms_log_residual:.2e}")
grid = df.pivot(index="omega", columns="taper", values="t_n")
fig, ax = plt.subplots(figsize=(5.5, 4.2))
m = ax.pcolormesh(grid.columns, grid.index, grid.values, shading="nearest", cmap="viridis")
fig.colorbar(m, ax=ax, label="T_N")
ax.set_xlabel("taper q")
ax.set_ylabel("restitutive loss ω")
ax.set_title("T_N at N = 20")
fig.tight_layout()
fig.savefig(f"{out}_tn.png", dpi=150)
print(f"wrote {out}_fig3.png and {out}_tn.png")
