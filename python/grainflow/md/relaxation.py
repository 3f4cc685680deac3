"""How long an MD run takes to forget its initial state: measured, not guessed.

A pilot realisation starts like every production run (uniform random positions,
Maxwellian velocities at T_init) and records, every `interval`, the interval means of
three observables of the whole box:

- `density_mode`: the projection of n onto the potential's shape,
  sum(n (W - <W>)) / sum(n) (how far the gas has fallen into the well);
- `temperature`: the kinetic temperature of the whole gas (it first heats as the gas
  falls, then cools back);
- `flow_mode`: the density-weighted amplitude of the flow along a given shape (noisy).

`relaxation_time(series)` finds, for each observable of the pilots' mean series, the
time after which it stays within the noise band of its plateau, and the e-folding time
of the envelope of its relaxation (damped oscillations included: the gas sloshes in the
well before it settles); it returns the slowest of them and the equilibration to discard.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GrainflowInputError
from ..io import write_json
from ..potentials import two_mode_shape
from ..validation import positive
from .simulation import MDConfig, Simulation

OBSERVABLES = ("density_mode", "temperature", "flow_mode")
PILOT_REALISATIONS = 4
PILOT_FIRST_DURATION = 2000.0  # the first pilot is max(this, PILOT_LENGTH_PER_LY x Ly): only a start
PILOT_LENGTH_PER_LY = 32.0
PILOT_DOUBLINGS = 5
PILOT_SEED_OFFSET = 1_000_000  # pilot k uses realisation seed index 1e6 + k: never a production one
SETTLE_MULTIPLE = 2.0


def relaxation_series(config: MDConfig, seed: int, duration: float, interval: float,
                      flow_shape: tuple[np.ndarray, ...] | None = None) -> dict:
    """One pilot realisation from t = 0: interval means of the observables (a worker task).

    `flow_shape` = (sx, sy[, sz]) per cell, one array per axis (default: no flow observable)."""
    duration, interval = positive("duration", duration), positive("interval", interval)
    steps = int(math.floor(duration / interval + 1e-9))
    if steps < 8:
        raise GrainflowInputError(f"a relaxation pilot needs at least 8 intervals, got duration {duration:g} "
                                  f"with interval {interval:g}")
    grid = config.grid
    axes, shape, D = grid.axes, grid.shape, grid.dim
    if flow_shape is not None:
        flow_shape = tuple(np.asarray(s, dtype=float) for s in flow_shape)
        if len(flow_shape) != D or any(s.shape != shape for s in flow_shape):
            raise GrainflowInputError(f"flow_shape must hold {D} arrays of the grid's shape {shape}")
    sim = Simulation(config, seed)
    W = np.asarray(config.cell_values(), dtype=float).reshape(shape)
    Wc = W - W.mean()
    keys = ("count", *(f"p{a}" for a in axes), "kinetic")
    sim.start_measuring()
    prev = None
    rows: dict[str, list[float]] = {"time": [], **{k: [] for k in OBSERVABLES}}
    for _ in range(steps + 1):
        if prev is not None:
            sim.run(interval, progress=False)
        m = sim.measured()
        cur: dict[str, Any] = {k: np.asarray(m[k], dtype=float).reshape(shape) for k in keys}
        cur["time"] = float(m["time"])
        if prev is not None:
            span = cur["time"] - prev["time"]
            d = {k: (cur[k] - prev[k]) / span for k in keys}
            total = d["count"].sum()
            rows["time"].append(sim.time)
            rows["density_mode"].append(float((d["count"] * Wc).sum() / total))
            # (2/D) <KE per particle> = T + m |u|^2 / D over the box; the mean flow is negligible
            rows["temperature"].append(float(2 / D * d["kinetic"].sum() / total))
            if flow_shape is not None:
                num = sum((d[f"p{a}"] * s).sum() for a, s in zip(axes, flow_shape, strict=True))
                den = (d["count"] * sum(s**2 for s in flow_shape)).sum()
                rows["flow_mode"].append(float(num / den / config.mass))
            else:
                rows["flow_mode"].append(float("nan"))
        prev = cur
    return {k: np.asarray(v) for k, v in rows.items()} | {"seed": int(seed), "events": int(sim.events)}


@dataclass
class Relaxation:
    """The measured relaxation: `tau` (the slowest envelope e-folding time), `settled`
    (the latest settling time plus `multiple` x tau: the equilibration to discard), and
    each observable's settling record (`_settling`)."""

    tau: float
    settled: float
    multiple: float
    fits: dict = field(default_factory=dict)
    pilot_duration: float = 0.0
    pilot_realisations: int = 0

    def to_dict(self) -> dict:
        return {"tau": self.tau, "settled": self.settled, "multiple": self.multiple, "fits": self.fits,
                "pilot_duration": self.pilot_duration, "pilot_realisations": self.pilot_realisations}


def _settling(t: np.ndarray, s: np.ndarray, *, batch: int = 5, band: float = 3.0) -> dict:
    """When a series stops relaxing, without assuming the form of the relaxation.

    Batch means of `batch` intervals; the plateau and the noise sigma from the second half.
    The settling time is the start of the first batch after which no batch leaves the
    band |s - plateau| <= band x sigma (as in control theory: robust to the damped
    oscillations that the density and flow show, which a single exponential misses).
    The envelope relaxation time is tau = (t_settle - t_peak) / ln(excursion / (band sigma)),
    the e-folding time of the envelope between the largest excursion and the band."""
    nb = len(s) // batch
    if nb < 6:
        return {"ok": False, "reason": "series too short"}
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    tb = t[: nb * batch].reshape(nb, batch).mean(1)
    sb = s[: nb * batch].reshape(nb, batch).mean(1)
    half = nb // 2
    plateau = float(sb[half:].mean())
    sigma = float(sb[half:].std(ddof=1))
    excess = np.abs(sb - plateau)
    future_max = np.maximum.accumulate(excess[::-1])[::-1]
    inside = np.nonzero(future_max <= band * sigma)[0]
    i_settle = int(inside[0]) if len(inside) else nb
    t_settle = float(tb[i_settle] - batch * dt / 2) if i_settle < nb else float(t[-1])
    i_peak = int(np.argmax(excess[: max(i_settle, 1)]))
    peak = float(excess[i_peak])
    fit: dict[str, Any] = {"plateau": plateau, "sigma": sigma, "t_peak": float(tb[i_peak]), "excursion": peak,
           "t_settle": t_settle, "batch_width": batch * dt}
    if peak <= band * sigma or i_settle == 0:
        fit.update(ok=False, reason="no excursion beyond the noise band", tau=0.0)
        return fit
    tau = (t_settle - fit["t_peak"]) / math.log(peak / (band * sigma))
    fit.update(ok=True, tau=float(tau))
    if i_settle > half:
        fit.update(ok=False, too_short=True, reason="still outside the band in the second half of the pilot")
    return fit


def relaxation_time(series: list[dict], *, multiple: float = 2.0) -> Relaxation:
    """The slowest relaxation of the pilot realisations' mean series (see `_settling`).

    `tau` = the largest envelope relaxation time of the observables that leave the noise
    band; `settled` = max over them of t_settle + multiple x tau: `multiple` further
    e-foldings beyond the time at which the pilot stops seeing the relaxation (the pilot's
    noise band is wider than a production ensemble's error bar)."""
    if not series:
        raise GrainflowInputError("no pilot series given")
    t = np.mean([s["time"] for s in series], axis=0)
    fits, taus, settled = {}, [], []
    for name in OBSERVABLES:
        stack = np.asarray([s[name] for s in series], dtype=float)
        if not np.all(np.isfinite(stack)):
            continue
        fit = _settling(t, stack.mean(axis=0))
        fits[name] = fit
        if fit["ok"] or fit.get("too_short"):
            taus.append(fit["tau"])
            settled.append(fit["t_settle"] + multiple * fit["tau"])
    if not taus:
        raise GrainflowInputError("the pilot shows no relaxation of any observable beyond its noise; "
                                  "give the equilibration time explicitly (equilibrate=...)")
    return Relaxation(tau=float(max(taus)), settled=float(max(settled)), multiple=float(multiple), fits=fits,
                      pilot_duration=float(t[-1]), pilot_realisations=len(series))


def rounded_up(value: float) -> float:
    """Up to two significant figures (a readable equilibration time, never shorter)."""
    if value <= 0:
        return 0.0
    p = 10 ** (math.floor(math.log10(value)) - 1)
    return math.ceil(value / p) * p


def measure_relaxation(config: MDConfig, *, seed: int, executor: cf.Executor | None = None,
                       workers: int | None = None, first_duration: float = PILOT_FIRST_DURATION,
                       multiple: float = SETTLE_MULTIPLE, store: Path | None = None,
                       progress: bool = False, flow_shape=None) -> Relaxation:
    """Pilot realisations from t = 0 (seeds 1e6 + k of `seed`), doubled in length until
    every observable has settled within the first half of the pilot (`md.relaxation`).
    `flow_shape`: the flow the pilot's flow observable projects on, one array per axis
    (default: the two-mode shape of a 2D box)."""
    from .ensemble import _default_executor, realisation_seed  # ensemble does not import this module

    if flow_shape is None:
        if config.dim != 2:
            raise GrainflowInputError("a 3D relaxation pilot needs flow_shape (one array per axis)")
        x, y = config.grid.centres()
        flow_shape = two_mode_shape(x, y, config.lengths)
    shape = tuple(flow_shape)
    duration = positive("first_duration", first_duration)
    cache = store / "pilot.json" if store is not None else None
    identity = {"config": _jsonable(config.to_dict()), "seed": int(seed), "first_duration": duration,
                "multiple": float(multiple), "realisations": PILOT_REALISATIONS}
    if cache is not None and cache.exists():
        try:
            old = json.loads(cache.read_text())
        except ValueError:
            old = {}
        if old.get("identity") == identity:  # the pilot is deterministic: reuse it
            r = old["relaxation"]
            return Relaxation(tau=r["tau"], settled=r["settled"], multiple=r["multiple"], fits=r["fits"],
                              pilot_duration=r["pilot_duration"], pilot_realisations=r["pilot_realisations"])
    own = executor is None
    pool: cf.Executor = executor if executor is not None else _default_executor(workers)
    try:
        for _ in range(PILOT_DOUBLINGS + 1):
            interval = duration / 100
            futures = [pool.submit(relaxation_series, config, realisation_seed(seed, PILOT_SEED_OFFSET + k),
                                   duration, interval, shape) for k in range(PILOT_REALISATIONS)]
            series = [f.result() for f in futures]
            try:
                rel = relaxation_time(series, multiple=multiple)
            except GrainflowInputError:
                rel = None
            too_short = rel is None or any(f.get("too_short") for f in rel.fits.values())
            if progress:
                print(f"  pilot {duration:g}: " + ("no relaxation seen" if rel is None else
                      f"tau = {rel.tau:.3g}, settled at {rel.settled:.3g}") + (" -> longer" if too_short else ""))
            if not too_short:
                break
            duration *= 2
        else:
            raise GrainflowInputError(f"the pilot did not see the relaxation end within {duration / 2:g} time "
                                      "units; give equilibrate explicitly")
    finally:
        if own:
            pool.shutdown(wait=True)
    assert rel is not None  # the loop above breaks only with a relaxation, else raises
    if cache is not None:
        write_json(cache, {"identity": identity, "relaxation": rel.to_dict(),
                           "series": [{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in s.items()}
                                      for s in series]})
    return rel


def _jsonable(obj):
    return json.loads(json.dumps(obj, default=float))
