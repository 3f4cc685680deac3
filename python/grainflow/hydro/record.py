"""What one steady-state solve has done so far: pseudo-time, steps, the residual
history, its checkpoints and its wall-time budget; and the output Dataset."""

from __future__ import annotations

import io
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .. import __version__
from ..io import atomic_write_bytes
from .conservative import ConservativeForm, State


class SolveRecord:
    """The bookkeeping shared by the march and the Newton iteration (one object, no
    closures): `t`, `step`, `history` [(step, t, residual)], `tau` (Newton's
    pseudo-time step), the checkpoint file and its period, the time budget."""

    def __init__(self, form: ConservativeForm, *, attrs: dict, checkpoint: Path | None, checkpoint_every: float,
                 time_budget: float | None):
        self.form = form
        self.attrs = attrs
        self.checkpoint = checkpoint
        self.checkpoint_every = checkpoint_every
        self.time_budget = time_budget
        self.t, self.step = 0.0, 0
        self.history: list[tuple[float, float, float]] = []
        self.tau: float | None = None
        # the Newton method's LogForm, set by it (typed Any: newton imports this module, not
        # the other way round): its diagnostics go to the output
        self.log_form: Any = None
        self.started = self.last_checkpoint = time.perf_counter()

    def resume(self, z) -> None:
        """Continue the pseudo-time, steps and history of a checkpoint (np.load of it)."""
        self.t, self.step = float(z["t"]), int(z["step"])
        self.history = [tuple(h) for h in z["history"].tolist()]

    def over_budget(self) -> bool:
        return self.time_budget is not None and time.perf_counter() - self.started > self.time_budget

    def save_if_due(self, state: State, **extra) -> None:
        """Write the checkpoint (atomically) when `checkpoint_every` seconds have passed."""
        if self.checkpoint is None or time.perf_counter() - self.last_checkpoint < self.checkpoint_every:
            return
        buf = io.BytesIO()
        np.savez(buf, n=state.n, jx=state.jx, jy=state.jy, T=state.T, t=self.t, step=self.step,
                 history=np.asarray(self.history, dtype=float).reshape(-1, 3), **extra)
        atomic_write_bytes(self.checkpoint, buf.getvalue())
        self.last_checkpoint = time.perf_counter()

    def dataset(self, state: State, converged: bool, y: np.ndarray | None = None) -> xr.Dataset:
        """The output: fields, residual history and attrs; with the Newton vector `y`, p and
        q of the form that was solved and the iteration counts."""
        form = self.form
        more: dict = {}
        if y is not None and self.log_form is not None:
            extras = self.log_form.rows(y, diagnostics=True)[1]
            more = {"newton_iterations": self.step, "krylov_iterations": self.log_form.krylov_iterations,
                    "residual_evaluations": self.log_form.evaluations, "pseudo_time_step": self.tau,
                    "mass_source_rate": float(y[-1])}
        else:
            extras = form.rhs(state, diagnostics=True)[2]
        attrs = {**self.attrs, "converged": int(converged), "steps": self.step, "time": self.t,
                 "wall_seconds": time.perf_counter() - self.started, "cg_iterations": form.cg_iterations,
                 "final_residual": self.history[-1][2] if self.history else float("nan"), **more}
        return as_dataset(form, state, extras, self.history, attrs)


def as_dataset(solver: ConservativeForm, s: State, extras, history, attrs) -> xr.Dataset:
    """Fields (n, u, T, p, q, vorticity), the residual history and u_kin (Eq. ukin)."""
    sp = solver.sp
    x = np.arange(sp.nx) * sp.Lx / sp.nx
    y = np.arange(sp.ny) * sp.Ly / sp.ny
    ux, uy = s.jx / (solver.m * s.n), s.jy / (solver.m * s.n)
    vort = sp.inv(sp.dx(sp.fwd(uy)) - sp.dy(sp.fwd(ux)))
    dims = ("x", "y")
    data = {
        "n": (dims, s.n, {"long_name": "number density", "units": "sigma^-2"}),
        "ux": (dims, ux, {"long_name": "flow velocity x"}), "uy": (dims, uy, {"long_name": "flow velocity y"}),
        "T": (dims, s.T, {"long_name": "granular temperature"}),
        "p": (dims, extras["p"], {"long_name": "pressure"}),
        "qx": (dims, extras["qx"], {"long_name": "heat flux x"}), "qy": (dims, extras["qy"], {"long_name": "heat flux y"}),
        "vorticity": (dims, vort, {"long_name": "vorticity d_x u_y - d_y u_x"}),
        "residual": ("step", np.asarray([h[2] for h in history]), {"long_name": "max scaled |d/dt| of the fields"}),
        "residual_time": ("step", np.asarray([h[1] for h in history])),
    }
    coords = {"x": ("x", x, {"units": "sigma"}), "y": ("y", y, {"units": "sigma"}),
              "step": ("step", np.asarray([h[0] for h in history], dtype=int))}
    n_mean = float(np.mean(s.n))
    u_kin = math.sqrt(float(np.sum(s.n * (ux**2 + uy**2)) / np.sum(s.n)))  # Eq. (ukin), local density
    attrs = {**attrs, "u_kin": u_kin, "density_contrast": float((s.n.max() - s.n.min()) / n_mean),
             "lengths": [sp.Lx, sp.Ly], "shape": [sp.nx, sp.ny], "grainflow_version": __version__,
             "equation": "Eqs. (contfull)-(Gfull)"}
    return xr.Dataset(data, coords=coords, attrs=attrs)
