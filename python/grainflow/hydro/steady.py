"""`steady_state`: checks the arguments, builds the start (barometric, a given state or
a checkpoint) and dispatches to the Newton solve or the march."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from ..errors import GrainflowInputError
from ..theory.kinetics import CLOSE_PACKING, packing_fraction
from ..validation import boolean, choice, in_range, integer, lengths_for, nonnegative, positive, shape_of
from . import newton
from .conservative import ConservativeForm, State, initial_state
from .march import march
from .newton import LogForm
from .record import SolveRecord

#: the largest (max W - min W)/T0 `steady_state` attempts (a density contrast of e^30)
MAX_BAROMETRIC_EXPONENT = 30.0

#: the largest share of the barometric density's power on the modes the grid does not
#: resolve (`unresolved_power`) that `steady_state` attempts. Measured with the two-mode W
#: on 120 x 30 (T0 = 0.999) and 16 x 8 points: W0 = 3 converges (share 0.044, 19 s), 3.5
#: too (0.067, 223 s, by continuation); W0 = 4 (0.093) stalls after 276 s at 0.85 W and
#: W0 = 5 (0.15) after ~3 min. The paper's W0 = 2 on the default grids (16 points across
#: the shorter side, `default_hydro_shape`) has 1.2e-6.
MAX_UNRESOLVED_POWER = 0.08


def steady_state(W, lengths, model, *, n0: float, shape, t_max: float | None = None, tol: float = 1e-8,
                 checkpoint=None, checkpoint_every: float = 60.0, T0: float | None = None, cfl: float = 0.4,
                 cg_rtol: float = 1e-12, initial: xr.Dataset | None = None, progress: bool = False,
                 max_steps: int = 1_000_000, method: str = "newton", newton_maxiter: int = 100,
                 tau0: float = 1.0, continuation: bool = True,
                 time_budget: float | None = 600.0) -> xr.Dataset:
    """Steady state of Eqs. (contfull)-(Gfull) on a 2D periodic box.

    method="newton" (default): pseudo-transient continuation to Newton on the log form
    of the steady equations (`newton.LogForm`, `newton.newton_ptc`): implicit Euler steps
    of size tau0, 2 tau0, ... that become Newton steps; GMRES preconditioned by the sparse
    LU of a finite-difference Jacobian. Converges at the paper's W0 = 2 (density contrast e^8.5).
    If that fails and `continuation`, the potential is ramped in, lam W with lam -> 1,
    each stage from the last converged one (attrs["continuation"] lists the stages).
    method="march": the conservative IMEX Euler march (exact mass conservation at every
    step, CFL-limited), for checks and for models with extra neutral directions (an
    elastic gas, G = 0, conserves energy, so every temperature level is steady).

    W: callable W(x, y) or an array of shape `shape` on x_i = i Lx/nx (conventions.md);
    model: DeltaModel or an object with callables p, G, eta, kappa, mu of (n, T);
    n0: mean density; T0: initial temperature (default: the model's steady temperature
    if it has one, else 1). Stops when max(|dn/dt|/n0, |dj/dt|/(n0 c), |dT/dt|/T0) < tol,
    c = sqrt(T0/m). Returns an xarray Dataset (n, ux, uy, T, p, heat flux, vorticity;
    residual history; u_kin, density contrast, steps, wall time in attrs).
    Raises SolverError (with `.result`, the last good state) on n <= 0, T <= 0, NaN,
    no convergence within t_max (march) or newton_maxiter (Newton), or when the whole
    solve (continuation stages included) exceeds `time_budget` wall seconds (None: no
    limit), so that a potential beyond the solver's reach fails instead of running on.
    Raises GrainflowInputError before any step when W's barometric contrast exceeds
    e^MAX_BAROMETRIC_EXPONENT or the grid cannot resolve its barometric density
    (`unresolved_power` above MAX_UNRESOLVED_POWER): those would stall for minutes.
    """
    from ..grids import sample_potential

    lengths = lengths_for("lengths", lengths)
    if len(lengths) != 2:
        raise GrainflowInputError("the hydrodynamic solver is 2D: lengths must be (Lx, Ly)")
    shape = shape_of("shape", shape, ndim=(2,), minimum=8)
    if any(s % 2 for s in shape):
        raise GrainflowInputError(f"shape must be two even sizes >= 8, got {shape}")
    model_dim = getattr(model, "dim", 2)
    if model_dim != 2:
        raise GrainflowInputError(f"model is {model_dim}D but the hydrodynamic solver is 2D: use DeltaModel(..., "
                                  "dim=2)")
    n0, tol, tau0 = positive("n0", n0), positive("tol", tol), positive("tau0", tau0)
    _check_below_close_packing(n0, model)
    if time_budget is not None:
        time_budget = positive("time_budget", time_budget)
    if t_max is not None:
        t_max = positive("t_max", t_max)
    # the IMEX march is stable for CFL numbers up to ~1 (its advective part is explicit)
    cfl = in_range("cfl", cfl, 0.0, 1.0, low_open=True, why=" (the march's explicit advection)")
    # checkpoint_every = 0: at every step
    cg_rtol, checkpoint_every = positive("cg_rtol", cg_rtol), nonnegative("checkpoint_every", checkpoint_every)
    max_steps = integer("max_steps", max_steps, minimum=1)
    newton_maxiter = integer("newton_maxiter", newton_maxiter, minimum=1)
    progress, continuation = boolean("progress", progress), boolean("continuation", continuation)
    method = choice("method", method, ("newton", "march"))
    if initial is not None and not (isinstance(initial, xr.Dataset)
                                    and all(k in initial for k in ("n", "ux", "uy", "T"))):
        raise GrainflowInputError(f"initial must be None or a steady_state Dataset (with n, ux, uy, T), got "
                                  f"{type(initial).__name__}")
    if checkpoint is not None:
        from ..io import check_output_file
        check_output_file(checkpoint, name="checkpoint")
    W_arr = np.asarray(sample_potential(W, lengths, shape), dtype=float)
    form = ConservativeForm(W_arr, lengths, model, shape)
    if T0 is None:
        T0 = float(getattr(model, "steady_temperature", getattr(model, "T0", 1.0)))
    T0 = positive("T0", T0)
    # the barometric density contrast e^{(max W - min W)/T0} sets the stiffness: the paper's
    # W0 = 2 is e^8.5; beyond e^30 (1e13) the dilute cells are below the solver's resolution
    spread = float(W_arr.max() - W_arr.min()) / T0
    if spread > MAX_BAROMETRIC_EXPONENT:
        raise GrainflowInputError(
            f"W: its range over T0 is {spread:.3g}, a barometric density contrast e^{spread:.3g}, beyond the "
            f"solver's e^{MAX_BAROMETRIC_EXPONENT:g} (the paper's W0 = 2 is e^8.5): use a weaker W")
    # and the grid must carry that density's Fourier series (milliseconds: one FFT)
    _check_resolution(W, W_arr, lengths, shape, T0)
    scheme = ("Fourier pseudo-spectral (3/2 rule), log form (ln n, u, ln T) on the modes |k| < 2/3 of Nyquist; "
              "pseudo-transient Newton-GMRES, finite-difference LU preconditioner" if method == "newton" else
              "Fourier pseudo-spectral (3/2 rule), conservative (n, j, T), IMEX Euler with PCG implicit diffusion")
    ckpt = Path(checkpoint) if checkpoint is not None else None
    record = SolveRecord(form, attrs={"tol": tol, "n0": n0, "T0_initial": T0, "cfl": cfl, "method": method,
                                      "scheme": scheme},
                         checkpoint=ckpt, checkpoint_every=checkpoint_every, time_budget=time_budget)
    state, y_resume, tau = _resumed(ckpt, shape, method, record)
    if state is None:
        state = _start(initial, shape, form, W_arr, n0, T0)
        if method == "march":  # the conservative form lives on all modes but Nyquist
            state = State(*(form.sp.project(f) for f in (state.n, state.jx, state.jy, state.T)))
    if method == "march":
        return march(record, state, n0=n0, T0=T0, tol=tol, t_max=t_max, cfl=cfl, cg_rtol=cg_rtol,
                     max_steps=max_steps, progress=progress)
    system = LogForm(form, n0, T0)

    def stage_form(lam: float):
        """lam W's LogForm and its barometric start (for the continuation)."""
        return (LogForm(ConservativeForm(lam * W_arr, lengths, model, shape), n0, T0),
                initial_state(lam * W_arr, form.tm, n0, T0))

    y = y_resume if y_resume is not None else system.pack(state)
    return newton.solve(record, system, y, tol=tol, maxiter=newton_maxiter, tau=tau if tau is not None else tau0,
                        tau0=tau0, continuation=continuation, stage_form=stage_form, progress=progress)


def _check_below_close_packing(n0: float, model) -> None:
    """Refuse a mean density at or beyond the close packing of disks of the model's diameter
    (1 when it has none): no gas has it, whatever the solver returns."""
    diameter = positive("model.diameter", getattr(model, "diameter", 1.0))
    phi = packing_fraction(n0, diameter, 2)
    if phi >= CLOSE_PACKING[2]:
        raise GrainflowInputError(
            f"n0 = {n0:g} is an area fraction {phi:.3g} of disks of diameter {diameter:g}, at or beyond close "
            f"packing ({CLOSE_PACKING[2]:.4f}, n0 = {CLOSE_PACKING[2] / (np.pi * diameter**2 / 4):.4g}): no gas")


def unresolved_power(W, T0: float, keep: float = 2.0 / 3.0) -> tuple[float, float, float]:
    """How much of the barometric density n ~ exp(-W/T0) the grid of `W` (an array of
    grid values) cannot carry: the shares of the power of n about its mean (from its
    discrete Fourier transform) on the modes the log form drops, |kx| >= keep nx/2 or
    |ky| >= keep ny/2 (`newton.LogForm`: the top third of the wavenumbers in each
    direction), in all and along x and along y alone: (total, x, y).

    ln n = -W/T0 + C is as smooth as W, but the fluxes and the mass are carried by n, whose
    Fourier series widens as exp(W0/T0): a two-mode W of amplitude W0 puts the share
    ~ (I_m(W0/T0)/I_0(W0/T0))^2 on the m-th harmonic, which the grid must hold."""
    W = np.asarray(W, dtype=float)
    n = np.exp(-(W - W.min()) / T0)
    power = np.abs(np.fft.fft2(n / n.mean())) ** 2
    power[0, 0] = 0.0
    total = float(power.sum())
    if not total > 0:  # a constant W: nothing to resolve
        return 0.0, 0.0, 0.0
    nx, ny = W.shape
    kx = np.abs(np.fft.fftfreq(nx, 1.0 / nx))[:, None]
    ky = np.abs(np.fft.fftfreq(ny, 1.0 / ny))[None, :]
    out_x, out_y = kx >= keep * nx / 2, ky >= keep * ny / 2
    share = lambda mask: float(power[np.broadcast_to(mask, power.shape)].sum()) / total  # noqa: E731
    return share(out_x | out_y), share(out_x), share(out_y)


def _check_resolution(W, W_arr, lengths, shape, T0: float) -> None:
    """Refuse, before any step, a W whose barometric density the grid cannot carry
    (`unresolved_power` above MAX_UNRESOLVED_POWER): such solves stall for minutes. The
    message says by how much W would have to shrink and, for a callable W, the smallest
    grid (doublings of nx, ny) that resolves the density. Resolved is necessary, not
    sufficient: a strong W can stall on any grid (the two-mode W0 = 5 on 32 x 16 too)."""
    total, along_x, along_y = unresolved_power(W_arr, T0)
    if total <= MAX_UNRESOLVED_POWER:
        return
    low, high = 0.0, 1.0  # the largest lam with lam W resolved (the share grows with lam)
    for _ in range(40):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if unresolved_power(mid * W_arr, T0)[0] <= MAX_UNRESOLVED_POWER else (low, mid)
    nx, ny = shape
    axis = "y" if along_y > along_x else "x"
    grid = ""
    if callable(W):
        from ..grids import sample_potential
        bigger = sorted(((nx << i, ny << j) for i in range(5) for j in range(5)), key=lambda s: (s[0] * s[1], s))
        fits = next((s for s in bigger if unresolved_power(sample_potential(W, lengths, s), T0)[0]
                     <= MAX_UNRESOLVED_POWER), None)
        if fits is not None:
            grid = f" (shape = ({fits[0]}, {fits[1]}) resolves this density)"
    raise GrainflowInputError(
        f"W is too strong for the {nx} x {ny} grid: the barometric density exp(-W/T0) (T0 = {T0:.3g}) puts "
        f"{total:.2g} of its power on the modes the grid does not resolve (mostly along {axis}), beyond the "
        f"{MAX_UNRESOLVED_POWER:g} the solver has converged with; such solves stall for minutes. Use more grid "
        f"points{grid}, or a weaker W: this grid resolves at most {low:.2f} times this one (W0 -> {low:.2f} W0)")


def _resumed(ckpt: Path | None, shape, method: str, record: SolveRecord):
    """(state, Newton vector, tau) from an existing checkpoint, else (None, None, None)."""
    if ckpt is None or not ckpt.exists():
        return None, None, None
    import zipfile
    try:
        z = np.load(ckpt, allow_pickle=False)
        needed = ("n", "jx", "jy", "T", "t", "step", "history")
        missing = [k for k in needed if k not in z] if hasattr(z, "files") else ["(an .npz)"]
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise GrainflowInputError(f"checkpoint {str(ckpt)!r} is damaged or not a hydro checkpoint: {exc}") from None
    if missing:
        raise GrainflowInputError(f"checkpoint {str(ckpt)!r} is not a hydro checkpoint (it lacks "
                                  f"{', '.join(missing)})")
    with z:
        if tuple(z["n"].shape) != shape:
            raise GrainflowInputError(f"checkpoint {ckpt} is for a {tuple(z['n'].shape)} grid, not {shape}")
        if ("y" in z) != (method == "newton"):
            raise GrainflowInputError(f"checkpoint {ckpt} was written by the other method "
                                      f"({'newton' if 'y' in z else 'march'}); pass that method or remove it")
        state = State(z["n"].copy(), z["jx"].copy(), z["jy"].copy(), z["T"].copy())
        record.resume(z)
        if "y" in z:
            return state, z["y"].copy(), float(z["tau"])
        return state, None, None


def _start(initial: xr.Dataset | None, shape, form: ConservativeForm, W_arr, n0: float, T0: float) -> State:
    """The given initial Dataset (checked), else the barometric profile."""
    if initial is None:
        return initial_state(W_arr, form.tm, n0, T0)
    m = form.m
    state = State(initial["n"].values.copy(), (m * initial["n"] * initial["ux"]).values.copy(),
                  (m * initial["n"] * initial["uy"]).values.copy(), initial["T"].values.copy())
    if not (all(np.all(np.isfinite(f)) for f in (state.n, state.jx, state.jy, state.T))
            and state.n.min() > 0 and state.T.min() > 0):
        raise GrainflowInputError("the initial state must be finite with n > 0 and T > 0 everywhere")
    if state.n.shape != shape:
        raise GrainflowInputError(f"the initial state is on a {state.n.shape} grid, not {shape}")
    return state
