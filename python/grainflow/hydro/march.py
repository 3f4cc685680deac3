"""The conservative IMEX Euler march to steady state (CFL-limited; exact mass
conservation at every step), for checks and for models with extra neutral directions."""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from .conservative import ConservativeForm, State
from .errors import SolverError
from .record import SolveRecord


def _scaled_rate(old: State, new: State, dt: float, scale) -> float:
    """The scheme's own d/dt, scaled: zero exactly at its fixed point (the steady state)."""
    rates = np.array([float(np.max(np.abs(b - a))) / (dt * c) for a, b, c in
                      zip((old.n, old.jx, old.jy, old.T), (new.n, new.jx, new.jy, new.T), scale, strict=True)])
    # np.max, not Python's max: a NaN anywhere is NaN (never "below tol"), and dt > 0 always
    return float(np.max(rates)) if np.all(np.isfinite(rates)) else math.inf


def _check_physical(new: State, where: str, record: SolveRecord, last_good: State) -> None:
    if not (np.all(np.isfinite(new.n)) and np.all(np.isfinite(new.T))
            and np.all(np.isfinite(new.jx)) and np.all(np.isfinite(new.jy))):
        raise SolverError(f"the march blew up (NaN) {where}", record.dataset(last_good, False))
    if new.n.min() <= 0 or new.T.min() <= 0:
        what = "n" if new.n.min() <= 0 else "T"
        raise SolverError(f"{what} <= 0 {where}: the state left the physical domain; the last good state "
                          "is in .result", record.dataset(last_good, False))


def _cfl_step(form: ConservativeForm, st: State, cfl: float) -> float:
    sp, m = form.sp, form.m
    dx = min(sp.Lx / sp.nx, sp.Ly / sp.ny)
    ux, uy = st.jx / (m * st.n), st.jy / (m * st.n)
    return cfl * dx / float(np.max(np.sqrt(ux**2 + uy**2) + np.sqrt(2 * st.T / m)))


def march(record: SolveRecord, state: State, *, n0: float, T0: float, tol: float, t_max: float | None, cfl: float,
          cg_rtol: float, max_steps: int, progress: bool) -> xr.Dataset:
    """IMEX Euler steps (explicit rates, implicit diffusion with frozen coefficients) until
    max(|dn/dt|/n0, |dj/dt|/(n0 c), |dT/dt|/T0) < tol; raises SolverError otherwise."""
    from rich.progress import Progress

    form = record.form
    c = math.sqrt(T0 / form.m)
    scale = (n0, n0 * c, n0 * c, T0)
    with Progress(transient=True, disable=not progress) as bar:
        task = bar.add_task("hydro", total=None)
        while True:
            dt = _cfl_step(form, state, cfl)
            if t_max is not None:
                dt = min(dt, max(t_max - record.t, 1e-12))
            explicit, coeffs = form.rhs(state)
            new = form.step(state, dt, explicit, coeffs, cg_rtol)
            _check_physical(new, f"at t = {record.t:.4g} (step {record.step})", record, state)
            residual = _scaled_rate(state, new, dt, scale)
            state, record.t, record.step = new, record.t + dt, record.step + 1
            record.history.append((record.step, record.t, residual))
            if residual < tol:
                return record.dataset(state, True)
            if progress and record.step % 20 == 0:
                bar.update(task, description=f"hydro march: t = {record.t:.4g}, residual {residual:.2e} (tol {tol:g})")
            record.save_if_due(state)
            if record.over_budget():
                raise SolverError(f"no steady state within the time budget of {record.time_budget:g} s "
                                  f"({record.step} steps, residual {residual:.3e} > tol {tol:g}); the last state "
                                  "is in .result", record.dataset(state, False))
            if (t_max is not None and record.t >= t_max) or record.step >= max_steps:
                raise SolverError(f"no steady state within t_max = {t_max} ({record.step} steps): residual "
                                  f"{residual:.3e} > tol {tol:g}; the last state is in .result",
                                  record.dataset(state, False))
