"""hertzchain from Python: impulses through chains of elastic spheres.

The same library as the ``hertzchain`` command, with keyword arguments
named after its flags and scene keys, and the same units (mm, µs, mg, kN,
J)::

    import hertzchain as hc

    r = hc.run(grains=20, taper=0.1, omega=0.05)      # the paper's chain
    r.t_n, r.f_n, r.t_out_time_us                     # the CLI's JSON keys

    s = hc.run(grains=20, taper=0.1, series=True, contacts=[1, 19]).series
    s.t_us, s.ke_j[-1], s.force_kn[1]                 # numpy arrays

    df = hc.sweep(grains=range(3, 21), taper=[0, 0.05, 0.1], omega=0.0)
    law = hc.fit(df, grains=20)                       # Eq. (16)-(17)
    hc.hardsphere(grains=20, taper=0.1)               # Eq. (12)

Runs release the GIL and stop on Ctrl-C (``KeyboardInterrupt``); bad input
raises ``ValueError`` with the CLI's message (in keywords where the CLI
names flags). A run's dictionary equals the
CLI's ``run --format json`` for the same chain, value for value.
"""

from __future__ import annotations

import csv
import json
import math
import os
import pathlib
import tempfile
import warnings as _warnings
from typing import Any, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native

__version__ = _native.__version__

__all__ = [
    "RunResult",
    "Series",
    "Fit",
    "run",
    "run_scene",
    "scene_text",
    "calibrate",
    "Calibration",
    "sweep",
    "load_sweep",
    "optimize",
    "Optimization",
    "hardsphere",
    "fit",
    "published_eq17",
]

SceneLike = Union[str, "os.PathLike[str]", Mapping[str, Any]]


class RunResult(dict):
    """The outcome of one run: the CLI's JSON object as a dictionary.

    Keys are readable as attributes (``r.t_n``, ``r.f_out_time_us``); a
    value the run did not reach is ``None``. ``series`` holds the time
    series when one was asked for, ``scene`` the scene text that was run.
    """

    series: Optional["Series"]
    scene: str

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(
                f"RunResult has no {name!r}; its keys are {sorted(self)}"
            ) from None

    def __repr__(self) -> str:
        keys = ("t_n", "f_n", "integrator", "stop_reason")
        inner = ", ".join(f"{k}={self.get(k)!r}" for k in keys if k in self)
        return f"RunResult({inner})"


class Series:
    """A time series as numpy arrays, one row per grain or contact.

    ``t_us`` has shape (T,). Per grain (numbers in ``grains``, from 1):
    ``u_mm``, ``v_mm_per_us``, ``ke_j``, ``f_net_kn`` of shape (G, T). Per
    contact (``contacts``: 0 the left end, j between grains j and j + 1, N
    the right end): ``delta_mm``, ``rate_mm_per_us``, ``force_kn`` (as
    applied) and ``mode`` (0 open, 1 loading, 2 unloading, 3 sliding) of
    shape (C, T). With ``energy=True`` also ``ke_total_j``, ``pe_j``,
    ``e_total_j``, ``work_in_j``, ``dissipated_omega_j``,
    ``dissipated_dashpot_j``, ``dissipated_drag_j`` of shape (T,).
    ``columns`` and ``values`` are the table as the CLI's series CSV has it.
    """

    GRAIN_COLUMNS = ("u_mm", "v_mm_per_us", "ke_j", "f_net_kn")
    CONTACT_COLUMNS = ("delta_mm", "rate_mm_per_us", "force_kn", "mode")
    ENERGY_COLUMNS = (
        "ke_total_j",
        "pe_j",
        "e_total_j",
        "work_in_j",
        "dissipated_omega_j",
        "dissipated_dashpot_j",
        "dissipated_drag_j",
    )

    def __init__(self, columns: Sequence[str], values: np.ndarray, grains, contacts):
        self.columns = list(columns)
        self.values = values
        self.grains = list(grains)
        self.contacts = list(contacts)
        index = {c: i for i, c in enumerate(self.columns)}
        self.t_us = values[:, index["t_us"]].copy()
        t = len(self.t_us)
        for name in self.GRAIN_COLUMNS:
            self.__dict__[name] = (
                np.stack([values[:, index[f"{name}_g{g}"]] for g in self.grains])
                if self.grains
                else np.empty((0, t))
            )
        for name in self.CONTACT_COLUMNS:
            a = (
                np.stack([values[:, index[f"{name}_c{c}"]] for c in self.contacts])
                if self.contacts
                else np.empty((0, t))
            )
            self.__dict__[name] = a.astype(np.int8) if name == "mode" else a
        for name in self.ENERGY_COLUMNS:
            if name in index:
                self.__dict__[name] = values[:, index[name]].copy()

    def __len__(self) -> int:
        return len(self.t_us)

    def __repr__(self) -> str:
        return (
            f"Series({len(self)} rows, t = {self.t_us[0] if len(self) else 0}…"
            f"{self.t_us[-1] if len(self) else 0} µs, grains {self.grains}, contacts {self.contacts})"
        )

    def to_frame(self):
        """The series as a pandas DataFrame with the CLI's CSV columns."""
        import pandas as pd

        return pd.DataFrame(self.values, columns=self.columns)


def _drop_none(d: Mapping[str, Any]) -> dict:
    return {k: v for k, v in d.items() if v is not None}


def _plain(x: Any) -> Any:
    """numpy scalars and ranges as JSON-ready Python values."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, (list, tuple, range, np.ndarray)):
        return [_plain(v) for v in x]
    if isinstance(x, Mapping):
        return {k: _plain(v) for k, v in x.items()}
    return x


def scene_text(scene: SceneLike) -> str:
    """Scene-file TOML for a scene: TOML text (returned as it is once it
    parses), a path to a scene file (``pathlib.Path``), or a dictionary of
    the file's tables and keys (``{"omega": 0.05, "chain": {"kind":
    "tapered", "grains": 20, "taper": 0.1}}``). Raises ``ValueError`` when
    the scene parser refuses it, with its message."""
    if isinstance(scene, os.PathLike):
        scene = pathlib.Path(scene).read_text()
    if isinstance(scene, str):
        _native.scene_grains(scene)
        return scene
    if isinstance(scene, Mapping):
        return _native.scene_text(json.dumps(_plain(_drop_none_deep(scene))))
    raise TypeError(f"scene: give TOML text, a pathlib.Path or a dict, not {type(scene).__name__}")


class Calibration(dict):
    """A calibration's result: ``calibration.json`` as a dictionary (keys
    readable as attributes: ``c.parameters``, ``c.time_shift_us``,
    ``c.converged``, ``c.warnings``), with ``t_us`` (the data's times) and
    ``traces`` ({data column: {"data", "start", "best"}} as numpy arrays).
    ``value(key)`` and ``ci95(key)`` read one fitted scene key."""

    t_us: "np.ndarray"
    traces: dict

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"Calibration has no {name!r}; its keys are {sorted(self)}") from None

    def value(self, key: str) -> float:
        """The fitted value of scene key ``key`` (or "time_shift_us")."""
        return self._estimate(key)["value"]

    def ci95(self, key: str) -> Tuple[float, float]:
        """The 95 % interval of ``key`` (the whole box where undetermined)."""
        lo, hi = self._estimate(key)["ci95"]
        return (lo, hi)

    def _estimate(self, key: str) -> dict:
        if key == "time_shift_us" and self.get("time_shift_us") is not None:
            return self["time_shift_us"]
        try:
            return self["parameters"][key]
        except KeyError:
            raise KeyError(f"{key!r} was not fitted; the fitted keys are {sorted(self['parameters'])}") from None

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v['value']!r}" for k, v in self["parameters"].items())
        return f"Calibration({inner}, converged={self.get('converged')!r})"


def calibrate(
    scene: SceneLike,
    data: Union[str, "os.PathLike[str]", Mapping[str, Any]],
    *,
    signals: Mapping[str, str],
    vary: Optional[Mapping[str, Tuple[float, float]]] = None,
    time_column: str = "t_us",
    time_shift_us: Optional[Tuple[float, float]] = None,
    weights: Optional[Mapping[str, float]] = None,
    signal_scales: Optional[Mapping[str, Tuple[float, float]]] = None,
    rtol: float = 1e-10,
    starts: int = 3,
    scan: Optional[int] = None,
    max_evaluations: int = 2000,
    out: Union[None, str, "os.PathLike[str]"] = None,
) -> Calibration:
    """Fits ``scene`` to a measured trace, as ``hertzchain calibrate`` does
    (docs/calibrate.md).

    ``data`` is a CSV file (a path) or a mapping of columns (a dict of
    sequences or a pandas DataFrame) with the time column ``time_column``
    (µs). ``signals`` maps data columns to the series columns they are
    compared with (``{"gauge_kn": "sensor_kn_g5"}``); ``vary`` maps scene
    keys to their bounds (``{"material.youngs_modulus_gpa": (150, 250)}``);
    ``time_shift_us`` fits a trigger offset (t_data = t_sim + shift);
    ``weights`` and ``signal_scales`` map data columns to a weight and to the
    bounds of a fitted amplitude factor. With ``out``, the files of the CLI
    are written there (all but ``fit.png``: plot ``traces``). Ctrl-C raises
    ``KeyboardInterrupt``.
    """
    text = scene_text(scene)
    weights = dict(weights or {})
    scales = dict(signal_scales or {})
    for name, m in (("weights", weights), ("signal_scales", scales)):
        for col in m:
            if col not in signals:
                raise ValueError(f"{name}: {col!r} is not a data column of signals ({sorted(signals)})")
    sig = [
        (str(d), str(s), None if d not in weights else float(weights[d]),
         None if d not in scales else (float(scales[d][0]), float(scales[d][1])))
        for d, s in signals.items()
    ]
    keys = [(str(k), float(lo), float(hi)) for k, (lo, hi) in (vary or {}).items()]
    shift = None if time_shift_us is None else (float(time_shift_us[0]), float(time_shift_us[1]))

    def fit(path: str) -> Tuple[str, Any, Any]:
        return _native.calibrate(
            text, path, time_column, sig, keys, shift, float(rtol), int(starts),
            0 if scan is None else int(scan), int(max_evaluations), None if out is None else os.fspath(out),
        )

    if isinstance(data, (str, os.PathLike)):
        js, t_us, traces = fit(os.fspath(data))
    else:
        columns = {str(k): np.asarray(v, dtype=float) for k, v in data.items()}
        rows = {len(v) for v in columns.values()}
        if len(rows) != 1:
            raise ValueError(f"data: the columns have different lengths ({sorted(rows)})")
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "data.csv")
            with open(path, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(list(columns))
                for row in zip(*columns.values()):
                    w.writerow([repr(float(x)) for x in row])
            js, t_us, traces = fit(path)
    result = Calibration(json.loads(js))
    result.t_us = np.asarray(t_us)
    result.traces = {
        col: {"data": np.asarray(d), "start": np.asarray(s), "best": np.asarray(b)} for col, d, s, b in traces
    }
    for w in result.get("warnings", []):
        _warnings.warn(w, RuntimeWarning, stacklevel=2)
    return result


def _drop_none_deep(d: Mapping[str, Any]) -> dict:
    out = {}
    for k, v in d.items():
        if v is None:
            continue
        out[k] = _drop_none_deep(v) if isinstance(v, Mapping) else v
    return out


def _run_settings(**kw: Any) -> str:
    return json.dumps(_plain(_drop_none(kw)))


def run_scene(
    scene: SceneLike,
    *,
    integrator: Optional[str] = None,
    dt_us: Optional[float] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    t_end_us: Optional[float] = None,
    until: Optional[str] = None,
    max_steps: Optional[int] = None,
    energy: bool = False,
    maxima: bool = False,
    estimate_error: Optional[bool] = None,
    series: bool = False,
    every: int = 100,
    series_grains: Optional[Iterable[int]] = None,
    contacts: Union[None, str, Iterable[int]] = None,
    sample_us: Optional[float] = None,
    sensors: Optional[Iterable[int]] = None,
    wave: Optional[Tuple[int, int]] = None,
    restitution: bool = False,
) -> RunResult:
    """Runs a scene (TOML text, a ``pathlib.Path`` or a dict; see
    ``scene_text``) as ``hertzchain run --scene`` does.

    The settings override the scene's ``[run]`` as the CLI's flags do:
    ``integrator`` ("rk45", "verlet" or "verlet-plain"; default RK45 at
    rtol 1e-9, Verlet when a step or an un-sampled series is asked),
    ``dt_us``, ``rtol``, ``atol``, ``t_end_us`` (default 1000),
    ``until`` ("auto", "first-peaks", "t-end"), ``max_steps``; ``energy``,
    ``maxima`` and ``estimate_error`` add the CLI's keys of the same names.
    As the CLI's, an RK45 run estimates its error by default
    (``estimate_error=None``: ``t_n_err``, ``f_n_err``; a ratio beyond what
    the tolerance promises comes from a tighter rerun, ``rtol_used``, or is
    flagged ``unconverged`` with a ``RuntimeWarning``); ``False`` runs once.

    ``series=True`` records every ``every``-th Verlet step (or, with
    ``sample_us``, samples of RK45's dense output) of the grains
    ``series_grains`` (default all, numbered from 1) and the contacts
    ``contacts`` (a list, "all", or none) into ``result.series``; a run
    with a series goes to ``t_end_us`` unless ``until`` says otherwise.
    ``sensors`` (grains, numbered from 1) add the series columns
    ``sensor_kn_gI``, the mean of grain I's two contact forces.

    ``wave=(A, B)`` measures the leading pulse between grains A < B
    (``result["wave"]``: speed, peak force, width); ``restitution=True`` the
    coefficient of restitution of a two-body scene (``result["restitution"]``),
    as the CLI's ``--wave`` and ``--restitution``.

    A scene with ``[disorder] ensemble = M`` returns the ensemble's
    dictionary (``realisations``, ``t_n``/``f_n`` statistics) instead.
    """
    text = scene_text(scene)
    run_json = _run_settings(
        integrator=integrator,
        dt_us=dt_us,
        rtol=rtol,
        atol=atol,
        t_end_us=t_end_us,
        until=until,
        max_steps=max_steps,
    )
    if isinstance(contacts, str):
        if contacts != "all":
            raise ValueError(f'contacts = {contacts!r} is not allowed: a list of contact numbers or "all"')
        contact_list = None
    else:
        contact_list = [int(c) for c in contacts] if contacts is not None else []
    grain_list = [int(g) for g in series_grains] if series_grains is not None else None
    if contact_list is None:
        # "all": 0 … N, N from the scene (a run with no steps would also do).
        contact_list = list(range(_native.scene_grains(text) + 1))
    out, table, warning = _native.run(
        text,
        run_json,
        bool(energy),
        bool(maxima),
        None if estimate_error is None else bool(estimate_error),
        bool(series),
        int(every),
        grain_list,
        contact_list,
        sample_us,
        [int(g) for g in sensors] if sensors is not None else [],
        (int(wave[0]), int(wave[1])) if wave is not None else None,
        bool(restitution),
    )
    result = RunResult(json.loads(out))
    if warning is not None:
        _warnings.warn(warning, RuntimeWarning, stacklevel=2)
    for which in ("t_n", "f_n"):
        if result.get(f"{which}_flag") == "unconverged":
            _warnings.warn(
                f"{which} is not converged: its error estimate stays above the promise down to rtol 1e-14; "
                "do not quote it as a number",
                RuntimeWarning,
                stacklevel=2,
            )
    result.scene = text
    result.series = None
    if table is not None:
        columns, values = table
        grains = grain_list if grain_list is not None else list(range(1, result["grains"] + 1))
        result.series = Series(columns, values, grains, contact_list)
    return result


def run(
    grains: int = 20,
    taper: float = 0.1,
    omega: float = 0.05,
    *,
    inverse: bool = False,
    radius_mm: Optional[float] = None,
    velocity_mm_per_us: Optional[float] = None,
    density_mg_per_mm3: Optional[float] = None,
    d_coef_mm2_per_kn: Optional[float] = None,
    youngs_modulus_gpa: Optional[float] = None,
    poisson_ratio: Optional[float] = None,
    exponent: Optional[float] = None,
    stiffness_kn_per_mm_n: Optional[float] = None,
    load_kn: Optional[float] = None,
    left: Optional[str] = None,
    right: Optional[str] = None,
    **settings: Any,
) -> RunResult:
    """One tapered (or inverse) chain, as ``hertzchain run`` with its chain
    flags: N = ``grains``, q = ``taper``, ω = ``omega`` (defaults: the
    paper's N = 20, q = 0.1, ω = 0.05), SiC grains of radius 5 mm at grain 1
    (``radius_mm``), struck at 0.01 mm/µs (``velocity_mm_per_us``), walls of
    the grain material (``left``/``right`` = "wall" or "free").

    Material: ``density_mg_per_mm3`` and ``d_coef_mm2_per_kn`` (or
    ``youngs_modulus_gpa`` with ``poisson_ratio``); contact law F = k δ^n:
    ``exponent``, ``stiffness_kn_per_mm_n``; ``load_kn`` precompresses every
    contact. Run settings (``integrator``, ``rtol``, ``dt_us``, ``series``,
    …) are those of ``run_scene``. Returns a ``RunResult``.
    """
    material = None
    if any(x is not None for x in (density_mg_per_mm3, d_coef_mm2_per_kn, youngs_modulus_gpa, poisson_ratio)):
        material = _drop_none(
            {
                "density_mg_per_mm3": 3.2 if density_mg_per_mm3 is None else density_mg_per_mm3,
                "d_coef_mm2_per_kn": d_coef_mm2_per_kn
                if youngs_modulus_gpa is None and poisson_ratio is None
                else None,
                "youngs_modulus_gpa": youngs_modulus_gpa,
                "poisson_ratio": poisson_ratio,
            }
        )
        if "d_coef_mm2_per_kn" not in material and "youngs_modulus_gpa" not in material:
            material["d_coef_mm2_per_kn"] = 0.003266
    scene = {
        "omega": omega,
        "chain": {
            "kind": "inverse" if inverse else "tapered",
            "grains": grains,
            "taper": taper,
            "radius_mm": radius_mm,
        },
        "material": material,
        "impulse": {"velocity_mm_per_us": velocity_mm_per_us} if velocity_mm_per_us is not None else None,
        "contact": _drop_none({"exponent": exponent, "stiffness_kn_per_mm_n": stiffness_kn_per_mm_n}) or None,
        "load": {"force_kn": load_kn} if load_kn is not None else None,
        "left": {"kind": left} if left is not None else None,
        "right": {"kind": right} if right is not None else None,
    }
    return run_scene(scene, **settings)


def _axis(key: str, values: Any) -> dict:
    if isinstance(values, (str, bytes)):
        raise ValueError(f"{key}: give a number or a list of numbers, not the string {values!r}")
    if np.isscalar(values):
        values = [values]
    values = _plain(list(values))
    if not values:
        raise ValueError(f"{key} = [] is not allowed: every axis needs at least one value")
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return {"key": key, "values": {"Int": values}}
    try:
        return {"key": key, "values": {"Real": [float(v) for v in values]}}
    except (TypeError, ValueError):
        raise ValueError(f"{key}: every value must be a number, got {values!r}") from None


def sweep(
    grains: Any = None,
    taper: Any = None,
    omega: Any = None,
    *,
    scene: Optional[SceneLike] = None,
    set: Optional[Mapping[str, Any]] = None,
    inverse: bool = False,
    integrator: Optional[str] = None,
    dt_us: Optional[float] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    t_end_us: float = 1000.0,
    out: Union[None, str, "os.PathLike[str]"] = None,
    resume: bool = False,
    force: bool = False,
    threads: Optional[int] = None,
    kernel: str = "auto",
):
    """A sweep, as ``hertzchain sweep``: every combination of the axes,
    run in parallel, written to ``out`` (``results.csv``, ``metadata.json``,
    a checkpoint; a temporary folder when ``out`` is None), returned as
    ``load_sweep(out)``.

    Axes: ``grains``, ``taper``, ``omega`` (numbers or sequences; without
    ``scene`` the paper's chain, N and q required, ω = 0 unless given) and
    ``set``, a dict of any dotted scene keys to values
    (``{"load.force_kn": [0.01, 0.1]}``), outermost first. Integer values
    make an integer axis. ``integrator`` "rk45" (default) or "verlet"
    (default with ``dt_us``); ``kernel`` picks Verlet's SIMD lanes ("auto",
    "scalar", "portable", "avx2", "avx512", "avx512-fast"). A scene with
    ``[disorder] ensemble = M`` sweeps its realisations (``disorder.seed``);
    with no integrator named they are computed as ``run_scene`` computes
    them (an elastic chain's by extrapolated Verlet in the lanes, the
    ``integration`` column says which), the same numbers bit for bit.

    Ctrl-C stops the sweep and keeps its checkpoint: call again with the
    same ``out`` and ``resume=True`` to compute only the rest.
    """
    if inverse and scene is not None:
        raise ValueError('inverse with scene: say kind = "inverse" in the scene\'s [chain]')
    base = scene_text(scene) if scene is not None else _native.paper_scene(bool(inverse))
    axes = []
    for key, values in (("grains", grains), ("taper", taper), ("omega", omega)):
        if values is not None:
            axes.append(_axis(key, values))
    for key, values in (set or {}).items():
        axes.append(_axis(key, values))
    if scene is None:
        given = {a["key"] for a in axes}
        for key in ("grains", "taper"):
            if key not in given and f"chain.{key}" not in given:
                raise ValueError(f"give {key}= (or set={{'chain.{key}': …}}), or a base scene with scene=")
        if "omega" not in given:
            axes.append(_axis("omega", [0.0]))
    if out is None:
        out = tempfile.mkdtemp(prefix="hertzchain-sweep-")
    out = os.fspath(out)
    run_json = _run_settings(integrator=integrator, dt_us=dt_us, rtol=rtol, atol=atol)
    try:
        _native.sweep(
            base,
            json.dumps(axes),
            run_json,
            float(t_end_us),
            out,
            bool(resume),
            bool(force),
            threads,
            kernel,
        )
    except KeyboardInterrupt:
        raise KeyboardInterrupt(
            f"sweep interrupted: the checkpoint in {out} keeps every finished point; "
            f"call sweep(..., out={out!r}, resume=True) to compute the rest"
        ) from None
    return load_sweep(out)


class Columns(dict):
    """A sweep as a dict of numpy arrays (when pandas is not installed),
    with the folder's ``metadata``. ``len()`` is the number of rows (as a
    DataFrame's), ``columns`` the column names."""

    metadata: dict

    def __len__(self) -> int:
        return len(next(iter(self.values()))) if dict.__len__(self) else 0

    @property
    def columns(self) -> list:
        """The column names, in the file's order."""
        return list(self.keys())


def _column(values: list) -> np.ndarray:
    try:
        ints = [int(v) for v in values]
        if all(str(i) == v for i, v in zip(ints, values)):
            return np.array(ints, dtype=np.int64)
    except ValueError:
        pass
    try:
        return np.array([float(v) if v != "" else math.nan for v in values])
    except ValueError:
        return np.array(values, dtype=object)


def load_sweep(folder: Union[str, "os.PathLike[str]"], *, pandas: Optional[bool] = None):
    """Reads a sweep folder: ``results.csv`` as a pandas DataFrame (its
    ``attrs["metadata"]`` the folder's ``metadata.json``), or, without
    pandas (or with ``pandas=False``), a ``Columns`` dict of numpy arrays
    with ``.metadata``. Empty cells (no peak, a failed point) are NaN."""
    folder = pathlib.Path(folder)
    results = folder / "results.csv"
    if not results.exists():
        raise ValueError(f"{folder}: no results.csv (not a finished sweep folder)")
    meta_path = folder / "metadata.json"
    metadata = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    return _read_table(results, metadata, pandas)


def _read_table(path: pathlib.Path, metadata: dict, pandas: Optional[bool]):
    """A CSV file as a DataFrame (``attrs["metadata"]``) or, without pandas,
    a ``Columns`` dict of numpy arrays (``.metadata``)."""
    if pandas is None:
        try:
            import pandas as _pd  # noqa: F401

            pandas = True
        except ImportError:
            pandas = False
    if pandas:
        import pandas as pd

        df = pd.read_csv(path)
        df.attrs["metadata"] = metadata
        return df
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    cols = Columns({name: _column([r[i] for r in body]) for i, name in enumerate(header)})
    cols.metadata = metadata
    return cols


class Optimization(dict):
    """A design search's result (keys readable as attributes): ``best`` (its
    ``objective``, ``radii_mm``, ``materials``, ``mass_mg``, ``length_mm``,
    ``parameters`` and ``values`` — t_n, f_n, t_n_max, f_n_max,
    wall_force_kn under the first condition), ``taper`` (the best uniform
    taper: ``q`` and its ``design``), ``objective`` (its text),
    ``parameter_names``, ``evaluations``, ``reused`` (taken from the
    checkpoint), ``best_scene`` (the scene text of the best design, as
    ``best.toml``), and ``history``: every evaluation in order (the CLI's
    ``history.csv``) as a DataFrame, or a ``Columns`` dict without pandas."""

    history: Any

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"Optimization has no {name!r}; its keys are {sorted(self)}") from None

    def __repr__(self) -> str:
        return (
            f"Optimization({self['objective']} = {self['best']['objective']!r}, "
            f"{self['evaluations']} evaluations)"
        )


def optimize(
    scene: SceneLike,
    *,
    vary: Union[str, Mapping[str, Tuple[float, float]]] = "radii",
    radius_mm: Tuple[float, float] = (1.0, 6.0),
    materials: Optional[Sequence[str]] = None,
    objective: str = "f_n",
    robust: Optional[Mapping[str, Sequence[float]]] = None,
    mass_mg: Optional[float] = None,
    length_mm: Optional[float] = None,
    evaluations: int = 4000,
    optimizer: str = "auto",
    particles: int = 40,
    restarts: int = 2,
    seed: int = 1,
    integrator: Optional[str] = None,
    dt_us: Optional[float] = None,
    rtol: Optional[float] = None,
    t_end_us: float = 300.0,
    out: Union[None, str, "os.PathLike[str]"] = None,
    resume: bool = False,
    force: bool = False,
    pandas: Optional[bool] = None,
) -> Optimization:
    """Searches the chain that lets the least through, as ``hertzchain
    optimize`` does (docs/design.md), with its options as keywords.

    ``vary`` is ``"radii"`` (every grain's radius within ``radius_mm``, with
    ``materials`` a material per grain chosen from those names) or a mapping
    of scene keys to bounds (``{"chain.taper": (0, 0.3)}``). ``objective``:
    f_n, t_n, f_n_max, t_n_max, wall_force or a weighted sum
    (``"0.7*f_n_max+0.3*t_n_max"``); ``robust`` maps keys to the conditions
    the worst of which counts; ``mass_mg`` or ``length_mm`` holds the
    chain's mass or length fixed. ``optimizer``: "auto" (the particle
    swarm, ``particles`` per swarm), "swarm" or "cmaes" (CMA-ES). With ``out`` the search keeps its
    checkpoint, ``best.toml`` and ``history.csv`` there (``resume=True``
    goes on after an interruption, ``force=True`` starts over); without, in
    a temporary folder. The same options and seed give the CLI's
    evaluations, value for value. Ctrl-C raises ``KeyboardInterrupt``.
    """
    text = scene_text(scene)
    if isinstance(vary, str):
        if vary.strip() != "radii":
            raise ValueError(f'vary = {vary!r}: give "radii" or a mapping of scene keys to (min, max)')
        keys = None
    else:
        keys = [(str(k), float(lo), float(hi)) for k, (lo, hi) in vary.items()]
    cond = [(str(k), [float(v) for v in vs]) for k, vs in (robust or {}).items()]
    run = _run_settings(integrator=integrator, dt_us=dt_us, rtol=rtol)

    def search(folder: str) -> Optimization:
        try:
            js = _native.optimize(
                text, keys, (float(radius_mm[0]), float(radius_mm[1])), [str(m) for m in (materials or [])],
                str(objective), cond, None if mass_mg is None else float(mass_mg),
                None if length_mm is None else float(length_mm), int(evaluations), str(optimizer), int(particles),
                int(restarts),
                int(seed), run, float(t_end_us), folder, bool(resume), bool(force),
            )
        except KeyboardInterrupt:
            where = (
                f"the checkpoint in {folder} keeps every evaluation; call optimize(..., out={folder!r}, "
                "resume=True) to go on"
                if out is not None
                else "pass out= to keep a checkpoint that resume=True can go on from"
            )
            raise KeyboardInterrupt(f"search interrupted: {where}") from None
        result = Optimization(json.loads(js))
        result.history = _read_table(pathlib.Path(folder) / "history.csv", {}, pandas)
        return result

    if out is not None:
        return search(os.fspath(out))
    with tempfile.TemporaryDirectory() as tmp:
        return search(tmp)


def hardsphere(grains: Any = 20, taper: Any = 0.1, loss: Any = 0.0, inverse: bool = False):
    """T_N of the hard-sphere model: Eq. (12) (``loss`` = 0), Eq. (15) with
    E_L = ``loss``, or the inverse chain. Arrays broadcast (a numpy array
    back); plain numbers give a float."""
    if all(np.isscalar(x) for x in (grains, taper, loss)):
        return _native.hardsphere(int(grains), float(taper), float(loss), bool(inverse))
    g, q, e = np.broadcast_arrays(np.asarray(grains), np.asarray(taper, dtype=float), np.asarray(loss, dtype=float))
    out = np.empty(g.shape)
    for i in np.ndindex(g.shape):
        out[i] = _native.hardsphere(int(g[i]), float(q[i]), float(e[i]), bool(inverse))
    return out


class Fit(dict):
    """A fitted law ln T_N = ln A + B(s) s^C + D(s) ω^E (s = 100 q): the
    keys of ``hertzchain fit --format json`` (``a``, ``b``, ``d``,
    ``c_exponent``, ``e_exponent``, residuals, ``rank``, ``condition``),
    and ``eval(taper, omega)``."""

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    def eval(self, taper: Any, omega: Any):
        """T_N of the law at q = ``taper`` (a fraction), ω = ``omega``;
        arrays broadcast."""
        # (The published law's residual fields are NaN, None in JSON.)
        core = {k: (0.0 if v is None else v) for k, v in self.items() if k not in ("published_eq17", "grains")}
        if np.isscalar(taper) and np.isscalar(omega):
            return _native.fit_eval(json.dumps(core), [float(taper)], [float(omega)])[0]
        q, w = np.broadcast_arrays(np.asarray(taper, dtype=float), np.asarray(omega, dtype=float))
        v = _native.fit_eval(json.dumps(core), q.ravel().tolist(), w.ravel().tolist())
        return np.asarray(v).reshape(q.shape)


def _points(data: Any, grains: int):
    if isinstance(data, (str, os.PathLike)):
        data = load_sweep(data)
    if hasattr(data, "to_dict") and hasattr(data, "columns"):
        cols = {c: np.asarray(data[c]) for c in data.columns}
    else:
        cols = {k: np.asarray(v) for k, v in data.items()}
    for key in ("taper", "omega", "t_n"):
        if key not in cols:
            raise ValueError(f"the data have no {key!r} column (a sweep over N, q and ω has)")
    mask = np.ones(len(cols["t_n"]), dtype=bool)
    if "grains" in cols:
        mask &= cols["grains"] == grains
        if not mask.any():
            raise ValueError(
                f"the data hold no points with N = {grains} (grains in the sweep: {sorted(set(cols['grains'].tolist()))})"
            )
    t_n = cols["t_n"][mask].astype(float)
    missing = int(np.isnan(t_n).sum())
    if missing:
        raise ValueError(
            f"{missing} points with N = {grains} have no T_N (see status in results.csv); the fit needs all"
        )
    return cols["taper"][mask].astype(float), cols["omega"][mask].astype(float), t_n


def fit(data: Any = None, *, grains: int = 20, form: str = "paper", taper=None, omega=None, t_n=None) -> Fit:
    """Fits the Weibull law to T_N(q, ω) at one N, as ``hertzchain fit``:
    ``data`` a sweep (DataFrame, ``Columns``, or its folder) filtered to
    N = ``grains``, or the arrays ``taper``, ``omega``, ``t_n``. ``form``:
    "paper" (Eq. 17: B and D quartic in q), "weibull" (Eq. 16, C = 3/2,
    E = 1) or "free" (C and E fitted too). The result also carries
    ``published_eq17``: Eq. (17)'s coefficients scored on the same data."""
    if data is not None:
        q, w, t = _points(data, grains)
    else:
        if taper is None or omega is None or t_n is None:
            raise ValueError("give a sweep (data=) or the arrays taper=, omega= and t_n=")
        q, w, t = (np.asarray(x, dtype=float).ravel() for x in (taper, omega, t_n))
    f = Fit(json.loads(_native.fit(q.tolist(), w.tolist(), t.tolist(), form)))
    f["grains"] = grains
    f["published_eq17"] = published_eq17(taper=q, omega=w, t_n=t)
    return f


def published_eq17(taper=None, omega=None, t_n=None) -> Fit:
    """Eq. (17) as published (N = 20), with its residuals on the points
    given (NaN without)."""
    if taper is None:
        return Fit(json.loads(_native.published_eq17()))
    q, w, t = (np.asarray(x, dtype=float).ravel().tolist() for x in (taper, omega, t_n))
    return Fit(json.loads(_native.published_eq17(q, w, t)))


def __dir__() -> list:
    """The API only (PEP 562): not the modules this one imports."""
    return sorted(__all__)
