"""Type stubs of the compiled module hertzchain._native (crates/python/src/lib.rs).

The public API is hertzchain/__init__.py; these are the calls it makes.
"""

from typing import List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

def scene_text(json: str) -> str:
    """Scene TOML from a JSON object of the scene file's tables and keys (checked by the parser)."""

def scene_grains(text: str) -> int:
    """Parses scene text and returns its number of grains."""

def paper_scene(inverse: bool) -> str:
    """The base scene of the paper's sweeps."""

def run(
    scene: str,
    run: str,
    energy: bool,
    maxima: bool,
    estimate_error: Optional[bool],
    series: bool,
    every: int,
    grains: Optional[Sequence[int]],
    contacts: Sequence[int],
    sample_us: Optional[float],
    sensors: Sequence[int],
    wave: Optional[Tuple[int, int]],
    restitution: bool,
) -> Tuple[str, Optional[Tuple[List[str], npt.NDArray[np.float64]]], Optional[str]]:
    """One run: the outcome's JSON (the CLI's), the series (columns, rows x columns) when asked, and a
    warning when the run's default error estimate could not be made (estimate_error None)."""

def calibrate(
    scene: str,
    data: str,
    time_column: str,
    signals: Sequence[Tuple[str, str, Optional[float], Optional[Tuple[float, float]]]],
    keys: Sequence[Tuple[str, float, float]],
    time_shift_us: Optional[Tuple[float, float]],
    rtol: float,
    starts: int,
    scan: int,
    max_evaluations: int,
    out: Optional[str],
) -> Tuple[str, List[float], List[Tuple[str, List[float], List[float], List[float]]]]:
    """A scene fitted to the trace in a CSV file: calibration.json's text, the data's times, and per signal
    (data column, data, start, best)."""

def optimize(
    scene: str,
    vary: Optional[Sequence[Tuple[str, float, float]]],
    radius_mm: Tuple[float, float],
    materials: Sequence[str],
    objective: str,
    robust: Sequence[Tuple[str, Sequence[float]]],
    mass_mg: Optional[float],
    length_mm: Optional[float],
    evaluations: int,
    optimizer: str,
    particles: int,
    restarts: int,
    seed: int,
    run: str,
    t_end_us: float,
    out: str,
    resume: bool,
    force: bool,
) -> str:
    """A design search into `out` (checkpoint, best.toml, history.csv); the summary as JSON (`vary` None: the
    radii)."""

def sweep(
    scene: str,
    axes: str,
    run: str,
    t_end_us: float,
    out: str,
    resume: bool,
    force: bool,
    threads: Optional[int],
    kernel: str,
) -> str:
    """A sweep into `out`; the summary as JSON."""

def hardsphere(grains: int, taper: float, loss: float, inverse: bool) -> float:
    """T_N of the hard-sphere model (Eqs. 12, 15, inverse chains)."""

def fit(taper: Sequence[float], omega: Sequence[float], t_n: Sequence[float], form: str) -> str:
    """The Weibull law fitted to the points; its JSON."""

def published_eq17(
    taper: Optional[Sequence[float]] = None,
    omega: Optional[Sequence[float]] = None,
    t_n: Optional[Sequence[float]] = None,
) -> str:
    """Eq. (17) as published, scored on the points when given; its JSON."""

def fit_eval(fit: str, taper: Sequence[float], omega: Sequence[float]) -> List[float]:
    """A fitted law evaluated at (q, omega) pairs."""
