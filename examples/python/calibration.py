"""A scene fitted to a measured trace, with 95 % intervals.

    pip install ./crates/python matplotlib            # or the wheel: cargo xtask wheel
    python examples/python/calibration.py              # writes calibration.png

The gauge in bead 5 of data/calibrate/ (a synthetic steel chain with E = 200
GPa, a viscous dashpot gamma = 6 and a recorder 3.7 us late, plus 1 % noise):
E, gamma and the trigger offset fitted back, drawn against the data.
"""

import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import hertzchain as hc

out = sys.argv[1] if len(sys.argv) > 1 else "calibration"
data = pathlib.Path(__file__).resolve().parents[2] / "data" / "calibrate"
c = hc.calibrate(
    data / "base.toml", data / "gauge.csv", time_column="time_us",
    signals={"gauge_kn": "sensor_kn_g5"},
    vary={"material.youngs_modulus_gpa": (150, 250), "dissipation.gamma": (0, 20)},
    time_shift_us=(-10, 10),
)
trace = c.traces["gauge_kn"]
fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
ax.plot(c.t_us, trace["data"], ".", ms=2, color="0.5", label="data")
ax.plot(c.t_us, trace["start"], lw=1, label="start")
ax.plot(c.t_us, trace["best"], lw=1.5, label="fit")
ax.set_xlabel("recorder time (µs)")
ax.set_ylabel("gauge force in bead 5 (kN)")
ax.legend()
fig.savefig(f"{out}.png", dpi=120)
for key in ("material.youngs_modulus_gpa", "dissipation.gamma", "time_shift_us"):
    lo, hi = c.ci95(key)
    print(f"{key} = {c.value(key):.6g} [{lo:.6g}, {hi:.6g}]")
print(f"converged = {c.converged}")
print(f"wrote {out}.png")
