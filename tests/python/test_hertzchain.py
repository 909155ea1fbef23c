"""The Python package against the CLI (the same library through two front
ends: values must be equal bit for bit) and against the physics it reports.
Run by `cargo xtask pytest` (part of `cargo xtask test`)."""

import csv
import math
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import hertzchain as hc

# Chains through both front ends: (python kwargs, CLI flags).
CHAINS = [
    ({}, []),
    ({"grains": 10, "taper": 0.05, "omega": 0.0}, ["--grains", 10, "--taper", 0.05, "--omega", 0]),
    ({"grains": 15, "taper": 0.1, "inverse": True}, ["--grains", 15, "--taper", 0.1, "--inverse"]),
    (
        {"grains": 8, "taper": 0.2, "omega": 0.1, "integrator": "verlet", "energy": True},
        ["--grains", 8, "--taper", 0.2, "--omega", 0.1, "--integrator", "verlet", "--energy"],
    ),
    (
        {"grains": 12, "taper": 0.0, "load_kn": 0.01, "velocity_mm_per_us": 0.02, "maxima": True, "until": "t-end",
         "t_end_us": 150.0},
        ["--grains", 12, "--taper", 0, "--load-kn", 0.01, "--velocity", 0.02, "--maxima", "--until", "t-end",
         "--t-end", 150],
    ),
    (
        {"grains": 6, "taper": 0.1, "exponent": 2.0, "rtol": 1e-11, "estimate_error": True, "right": "free"},
        ["--grains", 6, "--taper", 0.1, "--exponent", 2, "--rtol", 1e-11, "--estimate-error", "--right", "free"],
    ),
    ({"grains": 9, "taper": 0.05, "estimate_error": False}, ["--grains", 9, "--taper", 0.05, "--no-estimate-error"]),
]


def test_an_rk45_run_estimates_its_error_unless_told_not_to():
    assert hc.run().t_n_err is not None and hc.run().error_basis == "tighter-tolerance"
    once = hc.run(estimate_error=False)
    assert "t_n_err" not in once and once.t_n == hc.run().t_n
    assert "t_n_err" not in hc.run(integrator="verlet")


@pytest.mark.parametrize("kwargs,flags", CHAINS)
def test_a_run_equals_the_cli_json(cli, kwargs, flags):
    ours = hc.run(**kwargs)
    theirs = cli.json("run", *flags)
    assert dict(ours) == theirs
    # Every value bit for bit (== on floats is exact; NaN is never there).
    for k, v in theirs.items():
        assert ours[k] == v, k


def test_a_scene_file_a_dict_and_kwargs_are_the_same_run(cli, tmp_path):
    text = 'omega = 0.05\n[chain]\nkind = "tapered"\ngrains = 14\ntaper = 0.07\n[run]\nintegrator = "verlet"\n'
    path = tmp_path / "s.toml"
    path.write_text(text)
    a = hc.run_scene(text)
    b = hc.run_scene(path)
    c = hc.run_scene({"omega": 0.05, "chain": {"kind": "tapered", "grains": 14, "taper": 0.07},
                      "run": {"integrator": "verlet"}})
    d = cli.json("run", "--scene", path)
    assert dict(a) == dict(b) == dict(c) == d
    assert a.integrator == "verlet" and a.t_n is not None
    # The flags override the file's [run], as on the command line.
    e = hc.run_scene(path, integrator="rk45")
    assert e.integrator == "rk45" and dict(e) == cli.json("run", "--scene", path, "--integrator", "rk45")


def test_the_series_equals_the_cli_csv_value_for_value(cli, tmp_path):
    csv_path = tmp_path / "series.csv"
    cli("run", "--grains", 10, "--taper", 0.1, "--series", csv_path, "--every", 50, "--grains-out", "1,4,N",
        "--contacts-out", "0,9", "--energy", "--t-end", 80)
    r = hc.run(grains=10, taper=0.1, series=True, every=50, series_grains=[1, 4, 10], contacts=[0, 9], energy=True,
               t_end_us=80.0)
    with csv_path.open(newline="") as f:
        rows = list(csv.reader(f))
    assert r.series.columns == rows[0]
    ref = np.array([[float(x) for x in row] for row in rows[1:]])
    assert r.series.values.shape == ref.shape
    assert np.array_equal(r.series.values, ref)
    s = r.series
    assert s.u_mm.shape == (3, len(s)) and s.force_kn.shape == (2, len(s)) and s.mode.dtype == np.int8
    assert np.array_equal(s.ke_j[2], ref[:, rows[0].index("ke_j_g10")])
    assert set(np.unique(s.mode)) <= {0, 1, 2, 3}


@pytest.mark.parametrize("integrator", ["verlet", "rk45"])
def test_the_last_grains_kinetic_energy_peaks_at_t_out(integrator):
    """T_out is the first local maximum of the last grain's kinetic energy:
    the series, sampled finely, must peak at T_out (to the interpolation
    between samples) at its time."""
    settings = {"every": 1} if integrator == "verlet" else {"sample_us": 0.002}
    r = hc.run(grains=10, taper=0.1, omega=0.05, integrator=integrator, series=True, series_grains=[10],
               until="first-peaks", **settings)
    ke, t = r.series.ke_j[0], r.series.t_us
    noise = 1e-3 * ke.max()
    i = next(i for i in range(1, len(ke) - 1) if ke[i] > noise and ke[i - 1] <= ke[i] > ke[i + 1])
    assert ke[i] == pytest.approx(r.t_out_j, rel=1e-5)
    assert ke[i] <= r.t_out_j * (1 + 1e-12)
    assert abs(t[i] - r.t_out_time_us) <= t[i + 1] - t[i]
    assert r.t_n == pytest.approx(r.t_out_j / r.t_in_j, rel=1e-15)


BAD = [
    ({"grains": 0}, ["--grains", 0]),
    ({"taper": 1.5}, ["--taper", 1.5]),
    ({"omega": 2.0}, ["--omega", 2]),
    ({"grains": 10, "integrator": "verlet", "rtol": 1e-9}, ["--grains", 10, "--integrator", "verlet", "--rtol", 1e-9]),
    ({"series": True, "integrator": "verlet", "sample_us": 0.01},
     ["--series", "/dev/null", "--integrator", "verlet", "--sample-us", 0.01]),
    ({"radius_mm": -1.0}, ["--radius", -1]),
]


# The flags the CLI's messages name and the keywords Python's name instead
# (both translate the library's `run.rtol`-style names).
FLAG_KWARGS = {"--rtol": "rtol", "--atol": "atol", "--integrator": "integrator", "--dt": "dt_us",
               "--sample-us": "sample_us", "--series": "series", "--every": "every"}


def test_an_rk45_series_without_an_interval_takes_the_verlet_grid(cli, tmp_path):
    # (Was refused; both front ends now sample every K-th default Verlet step.)
    csv_path = tmp_path / "rk45.csv"
    cli("run", "--grains", 10, "--taper", 0.05, "--integrator", "rk45", "--series", csv_path, "--t-end", 40)
    r = hc.run(grains=10, taper=0.05, integrator="rk45", series=True, series_grains=[1, 10], t_end_us=40.0)
    v = hc.run(grains=10, taper=0.05, integrator="verlet", series=True, t_end_us=40.0)
    with csv_path.open(newline="") as f:
        rows = list(csv.reader(f))
    ref = np.array([[float(x) for x in row] for row in rows[1:]])
    assert np.array_equal(r.series.values, ref)
    assert np.allclose(r.series.t_us, v.series.t_us, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kwargs,flags", BAD)
def test_bad_input_raises_the_cli_message(cli, kwargs, flags):
    p = cli("run", *flags, check=False)
    assert p.returncode != 0
    message = p.stderr.strip().splitlines()[0].removeprefix("error: ")
    for flag, kw in FLAG_KWARGS.items():
        message = message.replace(flag, kw)
    with pytest.raises(ValueError) as e:
        hc.run(**kwargs)
    assert str(e.value) == message
    assert "--" not in str(e.value)


def test_bad_scenes_and_arguments_raise_value_errors():
    with pytest.raises(ValueError, match="omgea"):
        hc.run_scene('omgea = 0.1\n[chain]\nkind = "tapered"\ngrains = 3\ntaper = 0.1\n')
    with pytest.raises(ValueError, match="grains"):
        hc.run_scene({"chain": {"kind": "tapered", "grains": 1, "taper": 0.1}})
    with pytest.raises(ValueError, match="contacts"):
        hc.run(series=True, contacts="some")
    with pytest.raises(ValueError, match="grains-out"):
        hc.run(grains=5, series=True, series_grains=[6])
    with pytest.raises(ValueError, match="taper"):
        hc.sweep(grains=[3, 4])
    with pytest.raises(ValueError, match="kernel"):
        hc.sweep(grains=3, taper=0.1, integrator="verlet", kernel="avx9")
    with pytest.raises(TypeError):
        hc.run_scene(42)


def test_a_sweep_equals_the_cli_sweep(cli, tmp_path):
    ours = tmp_path / "py"
    theirs = tmp_path / "cli"
    df = hc.sweep(grains=range(3, 7), taper=[0.0, 0.05, 0.1], omega=[0.0, 0.05], out=ours)
    cli("sweep", "--grains", "3..=6", "--taper", "0,0.05,0.1", "--omega", "0,0.05", "--out", theirs, "--quiet")
    assert (ours / "results.csv").read_bytes() == (theirs / "results.csv").read_bytes()
    import pandas as pd

    ref = pd.read_csv(theirs / "results.csv")
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    assert len(df) == 4 * 3 * 2 and (df.status == "ok").all()
    assert df.attrs["metadata"]["points"] == 24
    # Without pandas: the same columns as numpy arrays.
    cols = hc.load_sweep(ours, pandas=False)
    assert cols["grains"].dtype == np.int64
    assert np.array_equal(cols["t_n"], ref["t_n"].to_numpy())
    assert cols.metadata["points"] == 24
    # Its length is its rows, as a DataFrame's; its columns are the file's.
    assert len(cols) == len(df) == 24 and cols.columns == list(df.columns)
    # A run of one point equals its row.
    row = df[(df.grains == 5) & (df.taper == 0.05) & (df.omega == 0.05)].iloc[0]
    r = hc.run(grains=5, taper=0.05, omega=0.05)
    assert r.t_n == row.t_n and r.f_n == row.f_n


def test_a_sweep_over_any_scene_key_and_a_verlet_grid(cli, tmp_path):
    base = tmp_path / "base.toml"
    base.write_text('[chain]\nkind = "monodisperse"\ngrains = 8\n[load]\nforce_kn = 0.01\n'
                    '[impulse]\nvelocity_mm_per_us = 0.01\n')
    df = hc.sweep(scene=base, set={"load.force_kn": [0.001, 0.01], "chain.grains": [6, 8]}, out=tmp_path / "a",
                  integrator="verlet", dt_us=2e-4)
    cli("sweep", "--scene", base, "--set", "load.force_kn=0.001,0.01", "--set", "chain.grains=6,8", "--dt", 2e-4,
        "--out", tmp_path / "b", "--quiet")
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()
    assert list(df.columns[:2]) == ["load.force_kn", "grains"]


def test_hardsphere_and_fit_equal_the_cli(cli, tmp_path):
    for n, q, e, inv in [(20, 0.1, 0.0, False), (10, 0.05, 0.02, False), (12, 0.08, 0.0, True)]:
        flags = ["hardsphere", "--grains", n, "--taper", q, "--loss", e] + (["--inverse"] if inv else [])
        assert hc.hardsphere(grains=n, taper=q, loss=e, inverse=inv) == cli.json(*flags)["t_n"]
    grid = hc.hardsphere(grains=np.array([5, 10, 20]), taper=0.1)
    assert grid.shape == (3,) and grid[0] == hc.hardsphere(5, 0.1)
    out = tmp_path / "sw"
    df = hc.sweep(grains=[10], taper=[0.0, 0.02, 0.04, 0.06, 0.08, 0.1], omega=[0.0, 0.02, 0.04, 0.06], out=out)
    for form in ["weibull", "paper", "free"]:
        ours = hc.fit(df, grains=10, form=form)
        theirs = cli.json("fit", "--input", out, "--grains", 10, "--form", form)
        for k in ["a", "b", "d", "c_exponent", "e_exponent", "rank", "rms_log_residual", "max_abs_residual"]:
            assert ours[k] == theirs[k], (form, k)
        assert ours.published_eq17["rms_log_residual"] == theirs["published_eq17"]["rms_log_residual"]
    law = hc.fit(out, grains=10, form="weibull")
    fitted = law.eval(df.taper.to_numpy(), df.omega.to_numpy())
    rms = math.sqrt(np.mean((np.log(df.t_n.to_numpy()) - np.log(fitted)) ** 2))
    assert rms == pytest.approx(law.rms_log_residual, rel=1e-9)
    with pytest.raises(ValueError, match="N = 20"):
        hc.fit(df, grains=20)


def test_an_ensemble_scene_reports_its_statistics(cli, tmp_path):
    path = tmp_path / "e.toml"
    path.write_text('[chain]\nkind = "tapered"\ngrains = 8\ntaper = 0.05\n'
                    '[disorder]\nradius_rel = 0.05\ndistribution = "uniform"\nseed = 3\nensemble = 5\n')
    ours = hc.run_scene(path)
    assert dict(ours) == cli.json("run", "--scene", path)
    assert len(ours["realisations"]) == 5
    # An elastic ensemble left to the default is extrapolated Verlet; a named
    # integrator runs as named, as the CLI's.
    assert ours["integration"] == "extrapolated"
    reference = hc.run_scene(path, integrator="rk45")
    assert reference["integration"] == "as-configured"
    assert dict(reference) == cli.json("run", "--scene", path, "--integrator", "rk45")
    assert abs(ours["t_n"]["mean"] - reference["t_n"]["mean"]) < 1e-6 * reference["t_n"]["mean"]
    # A sweep of the scene computes its realisations as the run does.
    swept = hc.sweep(scene=path, out=tmp_path / "sw")
    assert [float(x) for x in swept["t_n"]] == [r["t_n"] for r in ours["realisations"]]
    assert list(swept["integration"]) == ["extrapolated"] * 5
    meta = swept.attrs["metadata"] if hasattr(swept, "attrs") else swept.metadata
    assert meta["integration"] == {"extrapolated": 5, "rk45": 0, "rk45_fallback": 0}


def test_runs_release_the_gil():
    """Another Python thread runs while a run computes."""
    count = 0
    done = threading.Event()

    def work():
        hc.run(grains=200, taper=0.0, omega=0.0, until="t-end", t_end_us=400.0, integrator="verlet")
        done.set()

    t = threading.Thread(target=work)
    t.start()
    while not done.is_set():
        count += 1
    t.join()
    assert count > 1000


INTERRUPTED_RUN = """
import time, hertzchain as hc
t0 = time.time()
try:
    print("start", flush=True)
    hc.run(grains=2000, taper=0.0, omega=0.0, until="t-end", t_end_us=1e6, integrator="verlet")
    print("finished")
except KeyboardInterrupt:
    print("interrupted", round(time.time() - t0, 3))
"""


def _interrupt(script, after_s):
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    time.sleep(after_s)
    sent = time.time()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    return out, time.time() - sent


def test_ctrl_c_interrupts_a_long_run_promptly():
    out, waited = _interrupt(INTERRUPTED_RUN, 1.0)
    assert out.startswith("interrupted"), out
    # The run alone would take hours; it ends within a fraction of a second.
    assert waited < 5.0


def test_ctrl_c_interrupts_a_sweep_and_resume_completes_it(tmp_path):
    out = tmp_path / "sw"
    script = textwrap.dedent(f"""
        import hertzchain as hc
        print("start", flush=True)
        try:
            hc.sweep(grains=list(range(3, 50)), taper=[0.0, 0.02, 0.04, 0.06, 0.08, 0.1],
                     omega=[0.0, 0.05, 0.1], out={str(out)!r}, integrator="rk45", rtol=1e-12, threads=1)
            print("finished")
        except KeyboardInterrupt as e:
            print("interrupted", e)
    """)
    # (About 3 s on one thread of a 2026 server: the interrupt lands well
    # inside it, not at its end, where the sweep may finish first.)
    text, _ = _interrupt(script, 0.6)
    assert text.startswith("interrupted") and "resume=True" in text, text
    assert not (out / "results.csv").exists()
    with pytest.raises(ValueError, match="resume"):
        hc.sweep(grains=list(range(3, 50)), taper=[0.0, 0.02, 0.04, 0.06, 0.08, 0.1], omega=[0.0, 0.05, 0.1],
                 out=out, integrator="rk45", rtol=1e-12)
    resumed = hc.sweep(grains=list(range(3, 50)), taper=[0.0, 0.02, 0.04, 0.06, 0.08, 0.1], omega=[0.0, 0.05, 0.1],
                       out=out, integrator="rk45", rtol=1e-12, resume=True)
    one_go = tmp_path / "one"
    hc.sweep(grains=list(range(3, 50)), taper=[0.0, 0.02, 0.04, 0.06, 0.08, 0.1], omega=[0.0, 0.05, 0.1],
             out=one_go, integrator="rk45", rtol=1e-12)
    assert (out / "results.csv").read_bytes() == (one_go / "results.csv").read_bytes()
    assert len(resumed) == 47 * 18


def test_the_studies_observables_equal_the_cli(cli, tmp_path):
    chain = tmp_path / "chain.toml"
    chain.write_text('[chain]\nkind = "monodisperse"\ngrains = 40\n[right]\nkind = "free"\n')
    r = hc.run_scene(chain, wave=(10, 30))
    assert dict(r) == cli.json("run", "--scene", chain, "--wave", "10,30")
    assert r.wave["speed_mm_per_us"] > 0 and r.wave["time_b_us"] > r.wave["time_a_us"]
    pair = tmp_path / "pair.toml"
    pair.write_text('[chain]\nkind = "monodisperse"\ngrains = 2\n[left]\nkind = "free"\n[right]\nkind = "free"\n')
    e = hc.run_scene(pair, restitution=True)
    assert dict(e) == cli.json("run", "--scene", pair, "--restitution")
    assert abs(e.restitution - 1.0) < 1e-6  # an elastic pair
    csv_path = tmp_path / "sensors.csv"
    cli("run", "--scene", chain, "--series", csv_path, "--grains-out", "1,N", "--sensors", "5,10", "--t-end", 50)
    s = hc.run_scene(chain, series=True, series_grains=[1, 40], sensors=[5, 10], t_end_us=50.0)
    with csv_path.open(newline="") as f:
        rows = list(csv.reader(f))
    assert s.series.columns == rows[0] and "sensor_kn_g10" in rows[0]
    assert np.array_equal(s.series.values, np.array([[float(x) for x in row] for row in rows[1:]]))
    with pytest.raises(ValueError, match="two bodies"):
        hc.run_scene(chain, restitution=True)


def test_calibrate_equals_the_cli(cli, tmp_path):
    import json

    root = pathlib.Path(__file__).resolve().parents[2]
    base, data = root / "data/calibrate/base.toml", root / "data/calibrate/gauge.csv"
    vary = {"material.youngs_modulus_gpa": (150, 250), "dissipation.gamma": (0, 20)}
    c = hc.calibrate(base, data, time_column="time_us", signals={"gauge_kn": "sensor_kn_g5"}, vary=vary,
                     time_shift_us=(-10, 10))
    cli("calibrate", "--scene", base, "--data", data, "--time-column", "time_us", "--signal",
        "gauge_kn=sensor_kn_g5", "--vary", "material.youngs_modulus_gpa=150:250,dissipation.gamma=0:20",
        "--time-shift-us", "-10:10", "--out", tmp_path, "--quiet")
    theirs = json.loads((tmp_path / "calibration.json").read_text())
    assert c.parameters == theirs["parameters"] and c.time_shift_us == theirs["time_shift_us"]
    assert c.converged and c.evaluations == theirs["evaluations"]
    lo, hi = c.ci95("material.youngs_modulus_gpa")
    assert lo < 200.0 < hi and hi - lo < 10.0
    assert c.ci95("time_shift_us")[0] < 3.7 < c.ci95("time_shift_us")[1]
    best = c.traces["gauge_kn"]["best"]
    assert best.shape == c.t_us.shape == c.traces["gauge_kn"]["data"].shape
    assert np.sqrt(np.mean((best - c.traces["gauge_kn"]["data"]) ** 2)) == pytest.approx(
        theirs["residual_rms_by_signal"]["gauge_kn"], rel=1e-12)
    # Columns in memory give the same fit as the file.
    with open(data) as f:
        rows = list(csv.DictReader(f))
    columns = {k: [float(r[k]) for r in rows] for k in rows[0]}
    assert hc.calibrate(base, columns, time_column="time_us", signals={"gauge_kn": "sensor_kn_g5"}, vary=vary,
                        time_shift_us=(-10, 10)).parameters == c.parameters
    with pytest.raises(ValueError, match="no time column `t_us`"):
        hc.calibrate(base, data, signals={"gauge_kn": "sensor_kn_g5"}, vary=vary)
    with pytest.raises(ValueError, match="a series column"):
        hc.calibrate(base, data, time_column="time_us", signals={"gauge_kn": "speed"}, vary=vary)
    with pytest.warns(RuntimeWarning, match="not determined"):
        hc.calibrate(base, data, time_column="time_us", signals={"gauge_kn": "sensor_kn_g5"},
                     vary={**vary, "materials.wall.youngs_modulus_gpa": (100, 300)}, time_shift_us=(-10, 10))


def test_optimize_equals_the_cli(cli, tmp_path):
    base = tmp_path / "base.toml"
    base.write_text('omega = 0.05\n[chain]\nkind = "tapered"\ngrains = 8\ntaper = 0.1\n')
    opts = dict(evaluations=120, particles=20, restarts=1, seed=3)
    o = hc.optimize(base, vary="radii", radius_mm=(1, 6), mass_mg=4000, out=tmp_path / "py", **opts)
    cli("optimize", "--quiet", "--scene", base, "--vary", "radii", "--radius-mm", "1:6", "--mass-mg", "4000",
        "--evaluations", "120", "--particles", "20", "--restarts", "1", "--seed", "3", "--out", tmp_path / "cli")
    for f in ("history.csv", "best.toml"):
        assert (tmp_path / "py" / f).read_bytes() == (tmp_path / "cli" / f).read_bytes(), f
    assert o.best_scene == (tmp_path / "cli" / "best.toml").read_text()
    assert len(o.history) == o.evaluations == 120 and o.reused == 0
    assert o.best["objective"] == min(o.history["objective"])
    assert o.best["objective"] <= o.taper["design"]["objective"]
    assert len(o.best["radii_mm"]) == 8 and sum(r ** 3 for r in o.best["radii_mm"]) > 0
    assert o.best["values"]["f_n"] == o.best["objective"]
    # Scene keys instead of radii; the history without pandas; a resumed
    # search takes every evaluation from its checkpoint.
    k = hc.optimize(base, vary={"chain.taper": (0, 0.3)}, evaluations=40, particles=10, restarts=1, pandas=False,
                    out=tmp_path / "keys")
    # (One parameter: a swarm meets designs it has seen, and the checkpoint
    # runs each once.)
    assert k.parameter_names == ["chain.taper"] and len(k.history) == k.evaluations <= 40
    assert isinstance(k.history["objective"], np.ndarray)
    again = hc.optimize(base, vary={"chain.taper": (0, 0.3)}, evaluations=40, particles=10, restarts=1,
                        out=tmp_path / "keys", resume=True)
    assert again.reused >= k.evaluations == again.evaluations and again.best == k.best
    with pytest.raises(ValueError, match="resume"):
        hc.optimize(base, vary={"chain.taper": (0, 0.3)}, evaluations=40, particles=10, out=tmp_path / "keys")
    with pytest.raises(ValueError, match="vary"):
        hc.optimize(base, vary="taper")
    with pytest.raises(ValueError, match="one of them"):
        hc.optimize(base, mass_mg=4000, length_mm=60)
    with pytest.raises(ValueError, match="objective"):
        hc.optimize(base, objective="speed", evaluations=20)
    with pytest.raises(ValueError, match="optimizer"):
        hc.optimize(base, optimizer="annealing", evaluations=20)


@pytest.mark.skipif("HERTZCHAIN_WHEEL" not in os.environ, reason="run by `cargo xtask pytest`, from the wheel")
def test_the_wheel_runs_without_rust(cli):
    import shutil
    import sys

    # Installed from dist/'s wheel into this environment, with neither
    # cargo nor rustc reachable.
    assert shutil.which("cargo") is None and shutil.which("rustc") is None
    where = pathlib.Path(hc.__file__).resolve()
    assert pathlib.Path(sys.prefix).resolve() in where.parents, where
    assert "abi3" in pathlib.Path(os.environ["HERTZCHAIN_WHEEL"]).name
    # hc.run equals the CLI bit for bit.
    r = hc.run(grains=20, taper=0.1, omega=0.05)
    theirs = cli.json("run", "--grains", "20", "--taper", "0.1", "--omega", "0.05")
    assert dict(r) == theirs and r.t_n == theirs["t_n"] and r.f_n == theirs["f_n"]


EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples" / "python"


def _example(name, tmp_path):
    """Runs examples/python/NAME.py into tmp_path; its `key = value` lines
    and the PNGs it wrote (each checked to be a picture of some size)."""
    pytest.importorskip("matplotlib")
    prefix = tmp_path / name
    p = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), str(prefix)], capture_output=True, text=True,
                       cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr
    values = {}
    for line in p.stdout.splitlines():
        if " = " in line and not line.startswith(("q =", "fit")):
            k, v = line.split(" = ", 1)
            values[k.strip()] = v.strip()
    pngs = sorted(tmp_path.glob(f"{name}*.png"))
    assert pngs, p.stdout
    for png in pngs:
        data = png.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, png
    return values, p.stdout


def test_the_examples_run_and_say_what_the_library_says(tmp_path):
    # Fig. 7's sweep: its corner chain is the paper's, value for value.
    v, _ = _example("fig7_sweep", tmp_path)
    assert int(v["chains"]) == 18 * 11 * 3
    assert float(v["t_n_n20_q0.1_w0.05"]) == pytest.approx(hc.run(grains=20, taper=0.1, omega=0.05).t_n, rel=1e-8)
    assert 0 < float(v["t_n_min"]) < float(v["t_n_max"]) < 1
    # The space-time map's stripe gives the speed the wave observable
    # measures from the velocity peaks (2 %).
    v, _ = _example("spacetime", tmp_path)
    w = hc.run_scene({"omega": 0.0, "chain": {"kind": "monodisperse", "grains": 60, "radius_mm": 5.0},
                      "right": {"kind": "free"}}, wave=(20, 50))["wave"]
    assert float(v["pulse_speed_mm_per_us"]) == pytest.approx(w["speed_mm_per_us"], rel=0.02)
    # The calibration recovers the synthetic truth inside its intervals.
    v, _ = _example("calibration", tmp_path)
    for key, truth in (("material.youngs_modulus_gpa", 200.0), ("dissipation.gamma", 6.0), ("time_shift_us", 3.7)):
        lo, hi = (float(x) for x in v[key].split("[")[1].rstrip("]").split(","))
        assert lo < truth < hi, (key, v[key])
    assert v["converged"] == "True"
    # The quickstart: Fig. 3's three tapers and the fitted law near the
    # paper's A = 0.35544.
    _, out = _example("quickstart", tmp_path)
    assert "T_N = 0.040218" in out and "A = 0.355" in out


def test_dir_shows_the_api_only():
    names = dir(hc)
    assert names == sorted(hc.__all__)
    for helper in ("np", "os", "json", "csv", "math", "tempfile", "pathlib"):
        assert helper not in names
    for api in ("run", "sweep", "calibrate", "load_sweep", "fit"):
        assert api in names
