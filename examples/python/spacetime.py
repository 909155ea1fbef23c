"""A space-time map of a solitary wave: every grain's kinetic energy against time.

    pip install ./crates/python matplotlib            # or the wheel: cargo xtask wheel
    python examples/python/spacetime.py                # writes spacetime.png

60 touching SiC grains (R = 5 mm) struck at one end at 10 m/s: the Hertz chain carries the
impulse as a single compact pulse at constant speed (Nesterenko's solitary
wave), a straight stripe across the map. The speed is read off the stripe.
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import hertzchain as hc

out = sys.argv[1] if len(sys.argv) > 1 else "spacetime"
n = 60
r = hc.run_scene(
    {"omega": 0.0, "chain": {"kind": "monodisperse", "grains": n, "radius_mm": 5.0}, "right": {"kind": "free"}},
    series=True, sample_us=0.5, t_end_us=400.0, until="t-end",
)
s = r.series
ke = np.log10(np.maximum(s.ke_j, s.ke_j.max() * 1e-6))
fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
m = ax.pcolormesh(s.t_us, np.arange(1, n + 1), ke, shading="nearest", cmap="viridis")
fig.colorbar(m, ax=ax, label="log10 kinetic energy (J)")
ax.set_xlabel("time (µs)")
ax.set_ylabel("grain")
ax.set_title(f"{n} SiC grains struck at 10 m/s: the solitary wave")
fig.savefig(f"{out}.png", dpi=120)
# The pulse's speed: grain i's kinetic-energy peak time against its position.
g = np.arange(20, 50)
t_peak = s.t_us[np.argmax(s.ke_j[g - 1], axis=1)]
slope = np.polyfit(t_peak, 2 * 5.0 * g, 1)[0]
print(f"pulse_speed_mm_per_us = {slope:.6g}")
print(f"wrote {out}.png")
