"""How long an MD run takes to forget its initial state: measured, not guessed.

A pilot realisation starts like every production run (uniform random positions,
Maxwellian velocities at T_init) and records, every `interval`, the interval means of
three observables of the whole box:

- `density_mode`: the projection of n onto the potential's shape,
  sum(n (W - <W>)) / sum(n) (how far the gas has fallen into the well);
- `temperature`: the kinetic temperature of the whole gas (it first heats as the gas
  falls, then cools back);
- `flow_mode`: the density-weighted amplitude of the flow along a given shape (noisy).

`relaxation_time(series)` fits c + a exp(-t/tau) to each series after its largest
excursion from its plateau and returns the slowest significant tau together with the
time after which every observable is within exp(-k) of its plateau.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import GrainflowInputError
from ..validation import positive
from .simulation import MDConfig, Simulation

OBSERVABLES = ("density_mode", "temperature", "flow_mode")


def relaxation_series(config: MDConfig, seed: int, duration: float, interval: float,
                      flow_shape: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """One pilot realisation from t = 0: interval means of the observables (a worker task).

    `flow_shape` = (sx, sy) per cell (default: no flow observable)."""
    duration, interval = positive("duration", duration), positive("interval", interval)
    steps = int(math.floor(duration / interval + 1e-9))
    if steps < 8:
        raise GrainflowInputError(f"a relaxation pilot needs at least 8 intervals, got duration {duration:g} "
                                  f"with interval {interval:g}")
    sim = Simulation(config, seed)
    shape = config.grid.shape
    W = np.asarray(config.cell_values(), dtype=float).reshape(shape)
    Wc = W - W.mean()
    sim.start_measuring()
    prev = None
    rows = {"time": [], **{k: [] for k in OBSERVABLES}}
    for _ in range(steps + 1):
        if prev is not None:
            sim.run(interval, progress=False)
        m = sim._engine.measured()
        cur = {k: np.asarray(m[k], dtype=float).reshape(shape) for k in ("count", "px", "py", "kinetic")}
        cur["time"] = float(m["time"])
        if prev is not None:
            span = cur["time"] - prev["time"]
            d = {k: (cur[k] - prev[k]) / span for k in ("count", "px", "py", "kinetic")}
            total = d["count"].sum()
            rows["time"].append(sim.time)
            rows["density_mode"].append(float((d["count"] * Wc).sum() / total))
            # D = 2: <KE per disk> = T + m |u|^2 / 2 summed over the box; the mean flow is negligible
            rows["temperature"].append(float(d["kinetic"].sum() / total))
            if flow_shape is not None:
                sx, sy = flow_shape
                rows["flow_mode"].append(float((d["px"] * sx + d["py"] * sy).sum()
                                               / (d["count"] * (sx**2 + sy**2)).sum() / config.mass))
            else:
                rows["flow_mode"].append(float("nan"))
        prev = cur
    return {k: np.asarray(v) for k, v in rows.items()} | {"seed": int(seed), "events": int(sim.events)}


@dataclass
class Relaxation:
    """The measured relaxation: `tau` (slowest significant exponential time), `settled`
    (the time after which every observable is within exp(-multiple) of its plateau),
    and each observable's fit."""

    tau: float
    settled: float
    multiple: float
    fits: dict = field(default_factory=dict)
    pilot_duration: float = 0.0
    pilot_realisations: int = 0

    def to_dict(self) -> dict:
        return {"tau": self.tau, "settled": self.settled, "multiple": self.multiple, "fits": self.fits,
                "pilot_duration": self.pilot_duration, "pilot_realisations": self.pilot_realisations}


def _fit_tail(t: np.ndarray, s: np.ndarray, noise: np.ndarray | None) -> dict:
    """Fit c + a exp(-(t - t_peak)/tau) from the largest excursion on; significance
    from the fit's covariance."""
    from scipy.optimize import curve_fit

    half = len(s) // 2
    plateau = float(np.mean(s[half:]))
    scatter = float(np.std(s[half:], ddof=1)) if len(s) - half > 1 else 0.0
    k = int(np.argmax(np.abs(s - plateau)))
    tt, ss = t[k:] - t[k], s[k:]
    if len(tt) < 5:
        return {"ok": False, "reason": "peak too late in the pilot"}
    a0 = float(ss[0] - plateau)
    # the first-guess tau: the time to fall to 1/e of the first excursion
    below = np.nonzero(np.abs(ss - plateau) < abs(a0) / math.e)[0]
    tau0 = float(tt[below[0]]) if len(below) and tt[below[0]] > 0 else float(tt[-1] / 4)
    sigma = noise[k:] if noise is not None and np.all(noise[k:] > 0) else None
    span = float(tt[-1])
    tau0 = min(max(tau0, span / 1000), span * 10)
    try:
        popt, pcov = curve_fit(lambda x, c, a, tau: c + a * np.exp(-x / tau), tt, ss, p0=(plateau, a0, tau0),
                               sigma=sigma, absolute_sigma=sigma is not None, maxfev=20000,
                               bounds=([-np.inf, -np.inf, span / 1000], [np.inf, np.inf, span * 10]))
    except (RuntimeError, ValueError) as exc:
        return {"ok": False, "reason": f"fit failed: {exc}"}
    c, a, tau = (float(v) for v in popt)
    err = np.sqrt(np.clip(np.diag(pcov), 0, None))
    significant = bool(np.isfinite(err[1]) and abs(a) > 3 * err[1] and abs(a) > 3 * scatter / math.sqrt(2)
                       and tau > 0 and np.isfinite(err[2]))
    fit = {"ok": significant, "t_peak": float(t[k]), "tau": tau, "tau_err": float(err[2]), "amplitude": a,
           "amplitude_err": float(err[1]), "plateau": c, "scatter": scatter}
    if not significant:
        fit["reason"] = "relaxation not significant against the noise"
    elif tau > (t[-1] - t[k]) / 3:
        fit["ok"] = False
        fit["reason"] = "tau longer than a third of the pilot after the peak"
        fit["too_short"] = True
    return fit


def relaxation_time(series: list[dict], *, multiple: float = 6.0) -> Relaxation:
    """The slowest relaxation of the pilot realisations' mean series (see module doc).

    `settled` = max over significant observables of t_peak + multiple * tau: after it the
    initial excursion has decayed to exp(-multiple) of its size."""
    if not series:
        raise GrainflowInputError("no pilot series given")
    t = np.mean([s["time"] for s in series], axis=0)
    fits, taus, settled = {}, [], []
    for name in OBSERVABLES:
        stack = np.asarray([s[name] for s in series], dtype=float)
        if not np.all(np.isfinite(stack)):
            continue
        mean = stack.mean(axis=0)
        noise = stack.std(axis=0, ddof=1) / math.sqrt(len(series)) if len(series) > 2 else None
        fit = _fit_tail(t, mean, noise)
        fits[name] = fit
        if fit["ok"]:
            taus.append(fit["tau"])
            settled.append(fit["t_peak"] + multiple * fit["tau"])
    if not taus:
        raise GrainflowInputError("the pilot shows no significant relaxation of any observable; "
                                  "give the equilibration time explicitly (equilibrate=...)")
    return Relaxation(tau=float(max(taus)), settled=float(max(settled)), multiple=float(multiple), fits=fits,
                      pilot_duration=float(t[-1]), pilot_realisations=len(series))
