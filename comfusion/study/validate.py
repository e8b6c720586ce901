"""Error metrics, spectra and method comparison on simulated trials with ground truth; dynamic
consistency checks that need no truth (for real trials).

Metrics follow Masuya & Sugihara eq. (31)-(32) (MAME, RMSE over trials, per axis) and the
paper's Fig. 6 (error spectrum in the bands below f2, between f2 and f1, above f1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..fusion.kalman import mame, rmse
from ..sim import SCENARIOS

__all__ = [
    "BANDS",
    "MethodScore",
    "band_rms",
    "dynamic_consistency",
    "flight_phases",
    "format_validation",
    "mid_flight_acceleration_error",
    "run_case",
    "run_validation",
    "score_method",
    "scores_as_dict",
    "transition_spike",
]

BANDS = ("below_f2", "f2_to_f1", "above_f1")


@dataclass
class MethodScore:
    """One method's errors over several trials (mm), per axis x, y, z."""

    method: str
    rmse_mm: np.ndarray  # (3,)
    mame_mm: np.ndarray  # (3,)
    band_rms_mm: dict[str, np.ndarray] = field(default_factory=dict)  # band -> (3,)
    flight_acc_error_pct_g: float | None = None
    n_trials: int = 0
    complete_rmse_mm: np.ndarray | None = None  # (3,) RMSE on wrench-complete frames only
    transition_spike_mm: float | None = None  # largest error jump at touch-down / take-off


def band_rms(error: np.ndarray, fs: float, f1: float, f2: float) -> dict[str, np.ndarray]:
    """RMS of the error (n, 3) in each band, by Parseval on its FFT (mean removed only for the
    lowest band's bin 0 — a constant bias belongs below f2). Returns band -> (3,) in the error's
    units."""
    error = np.asarray(error, dtype=float)
    valid = np.all(np.isfinite(error), axis=1)
    e = error[valid]
    n = len(e)
    if n < 4:
        return {band: np.full(3, np.nan) for band in BANDS}
    spectrum = np.fft.rfft(e, axis=0)
    freqs = np.fft.rfftfreq(n, 1 / fs)
    power = np.abs(spectrum) ** 2 / n**2
    # one-sided spectrum: every bin but DC (and Nyquist for even n) stands for two
    power[1 : n // 2 + (n % 2)] *= 2
    masks = {
        "below_f2": freqs < f2,
        "f2_to_f1": (freqs >= f2) & (freqs < f1),
        "above_f1": freqs >= f1,
    }
    return {band: np.sqrt(power[mask].sum(axis=0)) for band, mask in masks.items()}


def flight_phases(
    contact: np.ndarray, complete: np.ndarray | None = None, min_frames: int = 5
) -> list[tuple[int, int]]:
    """(start, stop) of each flight phase: a run of frames with a complete wrench and no contact
    that lies between two contact frames (a run cut by the trial's ends or by frames where the
    wrench is incomplete — a foot off the plates — is not a verified flight)."""
    contact = np.asarray(contact, dtype=bool)
    complete = np.ones_like(contact) if complete is None else np.asarray(complete, dtype=bool)
    flight = ~contact & complete
    padded = np.concatenate([[False], flight, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    runs = []
    for start, stop in zip(edges[0::2], edges[1::2], strict=True):
        bounded = start > 0 and stop < len(flight) and contact[start - 1] and contact[stop]
        if bounded and stop - start >= min_frames:
            runs.append((int(start), int(stop)))
    return runs


def mid_flight_acceleration_error(
    height: np.ndarray,
    fs: float,
    contact: np.ndarray,
    gravity: float = 9.80665,
    complete: np.ndarray | None = None,
) -> float | None:
    """Mean |a_up + g| / g in % over flight phases (:func:`flight_phases`), a the vertical
    acceleration of the central 60 % of each phase from a least-squares parabola through
    ``height`` (m, along up).

    In flight the CoM is ballistic, so any deviation is estimator error; no truth is needed.
    None when the trial has no flight phase of at least 5 frames."""
    errors = []
    for start, stop in flight_phases(contact, complete):
        length = stop - start
        a = start + round(0.2 * length)
        b = stop - round(0.2 * length)
        if b - a < 3:
            continue
        t = np.arange(a, b) / fs
        z = height[a:b]
        if not np.all(np.isfinite(z)):
            continue
        curvature = np.polyfit(t - t.mean(), z, 2)[0]
        errors.append(abs(2 * curvature + gravity) / gravity * 100)
    return float(np.mean(errors)) if errors else None


def transition_spike(error: np.ndarray, fs: float, contact: np.ndarray) -> float | None:
    """Largest jump of the error (n, 3) at touch-down and take-off, m: the deviation from its own
    0.1 s centred moving average, within 30 ms of a contact transition. None without
    transitions. A step or spike in the estimate at a transition shows here; a smooth bias not."""
    from scipy.ndimage import uniform_filter1d

    contact = np.asarray(contact, dtype=bool)
    transitions = np.flatnonzero(np.diff(contact.astype(np.int8)) != 0)
    if transitions.size == 0:
        return None
    filled = np.where(np.isfinite(error), error, 0.0)
    residual = np.linalg.norm(
        filled - uniform_filter1d(filled, max(3, round(0.1 * fs)), axis=0), axis=1
    )
    near = np.zeros(len(contact), dtype=bool)
    half = max(1, round(0.03 * fs))
    for t in transitions:
        near[max(0, t - half) : t + half + 2] = True
    near &= np.all(np.isfinite(error), axis=1)
    return float(residual[near].max()) if near.any() else None


def dynamic_consistency(
    height: np.ndarray,
    vertical_force: np.ndarray,
    mass_kg: float,
    fs: float,
    mask: np.ndarray,
    cutoff_hz: float = 6.0,
    gravity: float = 9.80665,
) -> tuple[float | None, float | None]:
    """Correlation and RMS (m/s²) of the CoM's vertical acceleration against F/m - g.

    Both are low-passed at ``cutoff_hz`` (zero-phase 4th-order Butterworth) before comparing, the
    CoM differentiated twice by central differences; only frames in ``mask`` (wrench-complete)
    at least 0.1 s from its edges count, where the filters' edge effects have died out."""
    from scipy.signal import butter, sosfiltfilt

    height = np.asarray(height, dtype=float)
    mask = np.asarray(mask, dtype=bool) & np.isfinite(height) & np.isfinite(vertical_force)
    if mask.sum() < max(10, 0.3 * fs):
        return None, None
    sos = butter(2, min(cutoff_hz, 0.45 * fs), fs=fs, output="sos")
    filled = np.where(
        np.isfinite(height),
        height,
        np.interp(
            np.arange(len(height)), np.flatnonzero(np.isfinite(height)), height[np.isfinite(height)]
        ),
    )
    force = np.where(np.isfinite(vertical_force), vertical_force, 0.0)
    z = sosfiltfilt(sos, filled)
    acc_kin = np.gradient(np.gradient(z, 1 / fs), 1 / fs)
    acc_force = sosfiltfilt(sos, force / mass_kg - gravity)
    edge = int(0.1 * fs)
    keep = mask.copy()
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    for start, stop in zip(edges[0::2], edges[1::2], strict=True):
        keep[start : min(stop, start + edge)] = False
        keep[max(start, stop - edge) : stop] = False
    if keep.sum() < 10:
        return None, None
    a, b = acc_kin[keep], acc_force[keep]
    correlation = float(np.corrcoef(a, b)[0, 1])
    return correlation, float(np.sqrt(np.mean((a - b) ** 2)))


def score_method(
    method: str,
    errors: list[np.ndarray],
    fs: float,
    f1: float,
    f2: float,
    flight_errors: list[float] | None = None,
) -> MethodScore:
    """MAME, RMSE (eq. 31-32) and band RMS of a method's per-trial errors (m), in mm."""
    bands = [band_rms(e, fs, f1, f2) for e in errors]
    band_mean = {
        band: 1000 * np.sqrt(np.nanmean([b[band] ** 2 for b in bands], axis=0)) for band in BANDS
    }
    flights = [f for f in (flight_errors or []) if f is not None]
    return MethodScore(
        method=method,
        rmse_mm=1000 * rmse(errors),
        mame_mm=1000 * mame(errors),
        band_rms_mm=band_mean,
        flight_acc_error_pct_g=float(np.mean(flights)) if flights else None,
        n_trials=len(errors),
    )


# ----------------------------------------------------------------------------------------------
# method comparison on simulated trials (``comfusion validate``)
# ----------------------------------------------------------------------------------------------

VARIANTS = {
    "kinematic": {"method": "kinematic"},
    "complementary": {"method": "complementary", "mode": "zero-phase", "crossover": "fixed"},
    "complementary-auto": {"method": "complementary", "mode": "zero-phase", "crossover": "auto"},
    "complementary-causal": {"method": "complementary", "mode": "causal", "crossover": "fixed"},
    "kalman": {"method": "kalman", "mode": "zero-phase"},
    "masuya": {"method": "masuya", "mode": "zero-phase"},
}


@dataclass(frozen=True)
class CaseResult:
    """Errors of every method on one simulated trial (m), and its flight-phase numbers."""

    scenario: str
    seed: int
    fs: float
    errors: dict[str, np.ndarray]  # variant -> (n, 3) estimate - truth, m
    flight_errors: dict[str, float | None]  # variant -> mid-flight |a + g| / g, %
    complete_errors: dict[str, np.ndarray]  # variant -> errors on wrench-complete frames only
    spikes: dict[str, float | None]  # variant -> transition_spike, m


def run_case(
    scenario: str, seed: int, duration_s: float, workdir: str, variants: dict
) -> CaseResult:
    """Simulate one trial, write it as C3D, run every variant through the normal reader and
    pipeline, and compare with the truth."""
    import warnings
    from pathlib import Path

    from ..errors import DataWarning
    from ..pipeline import GRAVITY, Options, estimate
    from ..sim import SimulationConfig, simulate, write_simulation

    path = Path(workdir) / f"{scenario}_seed{seed}.c3d"
    config = SimulationConfig(scenario=scenario, seed=seed, duration_s=duration_s)
    write_simulation(simulate(config), path)
    truth = np.loadtxt(path.with_suffix(".truth.csv"), delimiter=",", skiprows=1, usecols=(1, 2, 3))
    errors, flights, complete_errors, spikes = {}, {}, {}, {}
    fs = 0.0
    for name, settings in variants.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataWarning)
            result = estimate(path, Options(**settings))
        fs = result.point_rate_hz
        error = result.com - truth[: result.n_frames]
        errors[name] = error
        complete_errors[name] = np.where(result.wrench_complete[:, None], error, np.nan)
        up = "xyz".index(result.vertical_axis[1])
        sign = -1.0 if result.vertical_axis[0] == "-" else 1.0
        flights[name] = mid_flight_acceleration_error(
            sign * result.com[:, up], fs, result.contact, GRAVITY, result.wrench_complete
        )
        spikes[name] = transition_spike(error, fs, result.contact & result.wrench_complete)
    return CaseResult(scenario, seed, fs, errors, flights, complete_errors, spikes)


def run_validation(
    scenarios=SCENARIOS,
    seeds: int = 3,
    duration_s: float = 20.0,
    variants: dict | None = None,
    workdir: str | None = None,
    jobs: int = 1,
    f1: float = 4.0,
    f2: float = 0.4,
) -> dict[str, dict[str, MethodScore]]:
    """Scores per scenario and variant over ``seeds`` simulated trials each (seeds 1..N)."""
    import concurrent.futures as futures
    import tempfile

    variants = variants or VARIANTS
    with tempfile.TemporaryDirectory(prefix="comfusion-validate-") as scratch:
        folder = workdir or scratch
        cases = [(s, seed) for s in scenarios for seed in range(1, seeds + 1)]
        if jobs > 1:
            with futures.ProcessPoolExecutor(jobs) as pool:
                runs = list(
                    pool.map(
                        run_case,
                        [c[0] for c in cases],
                        [c[1] for c in cases],
                        [duration_s] * len(cases),
                        [folder] * len(cases),
                        [variants] * len(cases),
                    )
                )
        else:
            runs = [run_case(s, seed, duration_s, folder, variants) for s, seed in cases]
    scores: dict[str, dict[str, MethodScore]] = {}
    for scenario in scenarios:
        mine = [r for r in runs if r.scenario == scenario]
        scores[scenario] = {}
        for name in variants:
            score = score_method(
                name,
                [r.errors[name] for r in mine],
                mine[0].fs,
                f1,
                f2,
                [r.flight_errors[name] for r in mine],
            )
            score.complete_rmse_mm = 1000 * rmse([r.complete_errors[name] for r in mine])
            found = [r.spikes[name] for r in mine if r.spikes[name] is not None]
            score.transition_spike_mm = 1000 * max(found) if found else None
            scores[scenario][name] = score
    return scores


def format_validation(scores: dict[str, dict[str, MethodScore]]) -> str:
    """Markdown tables: RMSE and MAME per axis (mm), band RMS (mm), mid-flight error (% g)."""
    lines = []
    for scenario, by_method in scores.items():
        any_score = next(iter(by_method.values()))
        lines.append(f"### {scenario} ({any_score.n_trials} seeds)")
        lines.append("")
        lines.append(
            "| method | RMSE x y z (mm) | MAME x y z (mm) | RMSE complete frames x y z | "
            "< f2 | f2-f1 | > f1 (band RMS x y z, mm) | mid-flight % g | contact-transition "
            "jump mm |"
        )
        lines.append("|---|---|---|---|---|---|---|---|---|")
        for name, s in by_method.items():

            def triple(v):
                return " ".join("-" if not np.isfinite(x) else f"{x:.1f}" for x in v)

            flight = "-" if s.flight_acc_error_pct_g is None else f"{s.flight_acc_error_pct_g:.1f}"
            spike = "-" if s.transition_spike_mm is None else f"{s.transition_spike_mm:.1f}"
            lines.append(
                f"| {name} | {triple(s.rmse_mm)} | {triple(s.mame_mm)} | "
                f"{triple(s.complete_rmse_mm)} | "
                + " | ".join(triple(s.band_rms_mm[b]) for b in BANDS)
                + f" | {flight} | {spike} |"
            )
        lines.append("")
    return "\n".join(lines)


def scores_as_dict(scores: dict[str, dict[str, MethodScore]]) -> dict:
    """JSON-ready form of :func:`run_validation`'s result."""
    out: dict = {}
    for scenario, by_method in scores.items():
        out[scenario] = {}
        for name, s in by_method.items():
            out[scenario][name] = {
                "n_trials": s.n_trials,
                "rmse_mm": s.rmse_mm.round(3).tolist(),
                "mame_mm": s.mame_mm.round(3).tolist(),
                "complete_rmse_mm": np.round(s.complete_rmse_mm, 3).tolist(),
                "band_rms_mm": {b: v.round(3).tolist() for b, v in s.band_rms_mm.items()},
                "mid_flight_error_pct_g": s.flight_acc_error_pct_g,
                "transition_jump_mm": s.transition_spike_mm,
            }
    return out
