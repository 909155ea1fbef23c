"""The paper's Fig. 7 from a sweep: T_N over (N, q), one panel per omega.

    pip install ./crates/python matplotlib pandas     # or the wheel: cargo xtask wheel
    python examples/python/fig7_sweep.py               # writes fig7_sweep.png

A sweep of 18 x 11 x 3 = 594 chains (RK45 at rtol 1e-9, both cores, about a
second) as a pandas DataFrame, pivoted into one heat map per restitutive loss:
the taper and the loss each lower the energy that reaches the last grain.
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import hertzchain as hc

out = sys.argv[1] if len(sys.argv) > 1 else "fig7_sweep"
omegas = (0.0, 0.05, 0.1)
df = hc.sweep(grains=range(3, 21), taper=np.round(np.arange(0, 0.101, 0.01), 2), omega=omegas)
lo, hi = df["t_n"].min(), df["t_n"].max()
fig, axes = plt.subplots(1, len(omegas), figsize=(12, 4), sharey=True, constrained_layout=True)
for ax, w in zip(axes, omegas):
    grid = df[df["omega"] == w].pivot(index="grains", columns="taper", values="t_n")
    m = ax.pcolormesh(grid.columns, grid.index, grid.values, shading="nearest", cmap="viridis", vmin=lo, vmax=hi)
    ax.set_title(f"ω = {w:g}")
    ax.set_xlabel("taper q")
axes[0].set_ylabel("grains N")
fig.colorbar(m, ax=axes, label="T_N")
fig.savefig(f"{out}.png", dpi=120)
corner = df[(df["grains"] == 20) & (df["taper"] == 0.1) & (df["omega"] == 0.05)]["t_n"].iloc[0]
print(f"chains = {len(df)}")
print(f"t_n_min = {lo:.6g}")
print(f"t_n_max = {hi:.6g}")
print(f"t_n_n20_q0.1_w0.05 = {corner:.9g}")
print(f"wrote {out}.png")
