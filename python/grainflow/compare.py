"""MD against both theories in one box, with one set of estimators (`estimators`).

    c = compare((480, 120), alpha=0.85, delta=0.1643, density=0.028, w0=2.0,
                realisations=4, duration=2e4, out="runs/Ly120")
    print(c.ratio_md_hydro, c.ratio_md_perturbative, c.to_dict()["md"]["u_kin"])

1. The theories, sampled on the MD cell centres:
   - perturbative, O(W0^2): `theory.periodic.solve` with the Delta model's
     first-Sonine coefficients at the gas's density (Eqs. heatlin - ukin, rhodef,
     hydrostatic1); its flow is weighted by n0 (the order it is valid at), its
     density and temperature ranges are those of n0 + n1, T0 + T1 (linear response);
   - nonlinear: the steady state of `grainflow.hydro` (Eqs. contfull - Gfull) on
     `hydro_shape`, interpolated spectrally (ln n, u, ln T) to the cell centres.
     A failure leaves `hydro = None` with the reason (`hydro_status`); MD still runs.
     It is solved in a process of its own while steps 2 and 3 run (it needs one core
     for seconds; they keep the pool busy and the main process waiting).
2. The equilibration, if not given, is measured (`md.relaxation`): four pilot
   realisations from the same kind of initial state record the relaxation of the
   density, temperature and flow (the gas falls into the well, heats, cools and sloshes);
   for each, the settling time after which it stays in the noise band of its plateau and
   the e-folding time tau of the envelope. `relaxation_time` is the slowest tau and
   `equilibrate_used` = max(t_settle + 2 tau) (the pilot doubles until every observable
   settles in its first half).
3. MD through `run_ensemble` (resumable store `out/md`); the same estimator function on
   the realisations (errors from their spread) and on both theories.

Units: sigma, m, T_init (velocities in sqrt(T_init/m)).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from . import __version__
from .errors import GrainflowInputError
from .estimators import (
    FEW_SAMPLES,
    block_mode_amplitude,
    default_block,
    flow_estimators,
    response_coefficients,
    theory_energy_density,
    two_mode_shape,
)
from .io import check_output_folder, json_safe, prepare_output_folder, write_json, write_netcdf
from .kinetics import DeltaModel
from .md import MDConfig, run_ensemble
from .md.relaxation import (  # noqa: F401  (PILOT_*, measure_relaxation: public here too, as before)
    PILOT_DOUBLINGS,
    PILOT_FIRST_DURATION,
    PILOT_LENGTH_PER_LY,
    PILOT_REALISATIONS,
    PILOT_SEED_OFFSET,
    SETTLE_MULTIPLE,
    Relaxation,
    measure_relaxation,
    rounded_up,
)
from .validation import ensemble_run, finite, positive

#: the largest W0 the nonlinear solver reaches at the paper's gas (by continuation)
HYDRO_W0_MAX = 2.6
#: the largest W0/T at which the MD gas's measured response is taken as its linear response
#: (Fig. K: the O(W0^2) theory holds within ~20 % at W0 = 0.5)
LINEAR_RESPONSE_W0_MAX = 0.5
ESTIMATOR_KEYS = ("u_kin", "mode_amplitude", "hydro_field_amplitude", "density_contrast", "temperature_range")


@dataclass
class Comparison:
    """MD and both theories in one box (JSON form: `to_dict()`)."""

    lengths: tuple[float, ...]
    n_particles: int
    density: float
    knudsen: float
    w0: float
    alpha: float
    delta: float
    seed: int
    realisations: int
    duration: float
    equilibrate_used: float
    relaxation_time: float | None
    events: int
    wall_seconds: float
    md: dict
    perturbative: dict
    hydro: dict | None
    hydro_status: str
    ratio_md_hydro: float | None
    ratio_md_hydro_err: float | None
    ratio_md_perturbative: float | None
    ratio_md_perturbative_err: float | None
    #: (g_kx - g_ky) of the MD gas over the kinetic theory's: the measured baroclinic source
    response_ratio_md_kinetic: float | None = None
    response_ratio_md_kinetic_err: float | None = None
    #: MD mode amplitude over the O(W0^2) flow rescaled by the MD gas's own measured response
    #: (a rescaling of the prediction, not a fit; was `ratio_md_perturbative_fitted`)
    ratio_md_perturbative_rescaled: float | None = None
    ratio_md_perturbative_rescaled_err: float | None = None
    #: why ratio_md_perturbative_rescaled is None (e.g. W0 beyond linear response), else None
    ratio_md_perturbative_rescaled_reason: str | None = None
    #: the hydrodynamics with the Enskog pressure (enskog_check=True)
    hydro_enskog: dict | None = None
    ratio_md_hydro_enskog: float | None = None
    ratio_md_hydro_enskog_err: float | None = None
    relaxation: dict | None = None
    mean_free_path: float = float("nan")
    fields: xr.Dataset | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "fields"}
        d["lengths"] = list(self.lengths)
        for old, new in _RENAMED.items():  # the old keys, for one release (CHANGELOG)
            d[old] = d[new]
        return json_safe(d)

    def __getattr__(self, name: str):
        if name in _RENAMED:
            warnings.warn(f"Comparison.{name} is now {_RENAMED[name]}", DeprecationWarning, stacklevel=2)
            return getattr(self, _RENAMED[name])
        raise AttributeError(name)


#: renamed Comparison fields: old name -> new name (the old ones are read for one release)
_RENAMED = {f"ratio_md_perturbative_fitted{s}": f"ratio_md_perturbative_rescaled{s}" for s in ("", "_err", "_reason")}


# --- validation -------------------------------------------------------------------------

def _gas(lengths, density, n_particles, cell_size: float = 1.0) -> tuple[tuple[float, ...], int]:
    if isinstance(lengths, str) or not hasattr(lengths, "__len__") or len(lengths) != 2:
        raise GrainflowInputError(f"lengths must be (Lx, Ly) (compare is 2D), got {lengths!r}")
    L = tuple(positive(f"lengths[{i}]", v) for i, v in enumerate(lengths))
    for name, v in zip(("lx", "ly"), L, strict=False):
        cells = v / cell_size
        if abs(cells - round(cells)) > 1e-9 * cells:
            raise GrainflowInputError(f"{name} = {v:g} is not a whole number of MD cells (cell size {cell_size:g})")
    if (density is None) == (n_particles is None):
        raise GrainflowInputError("give exactly one of density and n_particles")
    if n_particles is None:
        n = int(round(positive("density", density) * L[0] * L[1]))
        if n < 2:
            raise GrainflowInputError(f"density {density:g} gives {n} particles in a {L[0]:g} x {L[1]:g} box")
    else:
        if not isinstance(n_particles, int | np.integer) or n_particles < 2:
            raise GrainflowInputError(f"n_particles must be an integer >= 2, got {n_particles!r}")
        n = int(n_particles)
    return L, n


# --- theories on the MD cell grid --------------------------------------------------------

def spectral_sample(f: np.ndarray, lengths, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Evaluate the trigonometric interpolant of f (grid x_i = i L/n) at points x, y
    (separable DFT matrices; the Nyquist modes are split symmetrically so that the
    interpolant of a real field is real)."""
    nx, ny = f.shape
    F = np.fft.fft2(f) / (nx * ny)

    def basis(n, L, pts):
        k = np.fft.fftfreq(n, 1.0 / n)
        E = np.exp(2j * np.pi * np.outer(pts, k) / L)
        if n % 2 == 0:
            E[:, n // 2] = np.cos(2 * np.pi * (n // 2) * pts / L)
        return E

    Ex, Ey = basis(nx, lengths[0], x), basis(ny, lengths[1], y)
    return np.real(Ex @ F @ Ey.T)


def default_hydro_shape(lengths) -> tuple[int, int]:
    """The hydro grid: 16 points across the shorter side, the same spacing along the longer
    (converged to 1e-4 in u_kin at the paper's W0 = 2; docs/physics.md)."""
    lx, ly = (float(v) for v in lengths)
    if lx >= ly:
        return (max(8, 2 * round(8 * lx / ly)), 16)
    return (16, max(8, 2 * round(8 * ly / lx)))


def perturbative_fields(model: DeltaModel, lengths, w0: float, x, y) -> dict:
    """The O(W0^2) theory at the cell centres: n0 + n1, T0 + T1 (Eqs. rhodef,
    hydrostatic1) and u (Eq. upart via the periodic solver)."""
    from .theory.periodic import solve, two_mode_potential

    h = float(x[1] - x[0])
    W = two_mode_potential(lengths, w0)
    # the solver's grid is x_i = i L/n: shift W by half a cell so its grid points are the cell centres
    ds = solve(lambda X, Y: W(X + x[0], Y + y[0]), lengths, shape=(len(x), len(y)),
               state=model.reference_state())
    assert abs(h - lengths[0] / len(x)) < 1e-12
    n0, T0 = model.density, model.steady_temperature
    return {"n": n0 + ds["n1"].values, "ux": ds["ux"].values, "uy": ds["uy"].values,
            "T": T0 + ds["T1"].values, "u_kin_closed_form": float(ds.attrs["u_kin"]), "n0": n0, "T0": T0}


def _hydro_path(model: DeltaModel, store: Path | None) -> Path | None:
    name = "hydro.nc" if model.pressure == "ideal" else f"hydro_{model.pressure}.nc"
    return store / name if store is not None else None


def _cached_hydro(model: DeltaModel, w0: float, shape, store: Path | None) -> xr.Dataset | None:
    """The steady state stored by an earlier run with the same model, W0 and grid, or None."""
    path = _hydro_path(model, store)
    if path is None or not path.exists():
        return None
    with xr.open_dataset(path) as old:
        old = old.load()
    same = (list(old["n"].shape) == list(shape) and abs(float(old.attrs.get("w0", -1)) - w0) < 1e-15
            and abs(float(old.attrs.get("n0", -1)) - model.density) < 1e-15
            and abs(float(old.attrs.get("alpha", -1)) - model.alpha) < 1e-15
            and abs(float(old.attrs.get("delta", -1)) - model.delta) < 1e-15
            and old.attrs.get("pressure", "ideal") == model.pressure)
    return old if same else None


def _solve_hydro(models: list[DeltaModel], lengths, w0: float, shape) -> list[tuple[xr.Dataset | None, str]]:
    """The nonlinear steady state of each model (a worker task: no files), or (None, reason)."""
    from .hydro import SolverError, steady_state
    from .theory.periodic import two_mode_potential

    out: list[tuple[xr.Dataset | None, str]] = []
    for model in models:
        try:
            ds = steady_state(two_mode_potential(lengths, w0), lengths, model, n0=model.density, shape=shape)
        except SolverError as exc:
            out.append((None, f"hydro failed: {exc}"))
            continue
        ds.attrs.update(w0=w0, alpha=model.alpha, delta=model.delta, pressure=model.pressure)
        out.append((ds, "converged"))
    return out


class _HydroJob:
    """The steady states of `models` (the dilute and, optionally, the Enskog pressure):
    read from the store, or solved in a `BackgroundTask` while the caller runs the MD.
    The solver uses one core for 5 - 15 s a model, while the pilots and the MD keep the
    pool's processes busy and the main process waits: solving beside them, not before
    them, hides it. `result()` writes what
    was solved to the store and returns, per model, the fields at the cell centres (or
    None) and the status."""

    def __init__(self, models: list[DeltaModel], lengths, w0: float, shape, x, y, store: Path | None):
        from .md.ensemble import BackgroundTask

        self.models, self.lengths, self.w0, self.shape, self.x, self.y, self.store = (
            models, lengths, w0, shape, x, y, store)
        self.cached = [_cached_hydro(m, w0, shape, store) for m in models]
        todo = [m for m, c in zip(models, self.cached, strict=True) if c is None]
        self.task = BackgroundTask(_solve_hydro, todo, lengths, w0, shape) if todo else None

    def cancel(self) -> None:
        """Stop the solving process now (Ctrl-C, a failed MD)."""
        if self.task is not None:
            self.task.cancel()

    def result(self) -> list[tuple[dict | None, str]]:
        solved = iter(self.task.result() if self.task is not None else [])
        out: list[tuple[dict | None, str]] = []
        for model, cached in zip(self.models, self.cached, strict=True):
            if cached is not None:
                ds, status = cached, "converged"
            else:
                ds, status = next(solved)
                path = _hydro_path(model, self.store)
                if ds is not None and path is not None:
                    write_netcdf(ds, path)
            out.append((None, status) if ds is None else (_hydro_sample(ds, self.lengths, self.shape, self.x,
                                                                          self.y), status))
        return out


def _hydro_sample(ds: xr.Dataset, lengths, shape, x, y) -> dict:
    """A steady state's fields at the MD cell centres (spectral interpolation)."""
    sample = lambda f: spectral_sample(f, lengths, x, y)  # noqa: E731
    n = np.exp(sample(np.log(ds["n"].values)))
    T = np.exp(sample(np.log(ds["T"].values)))
    return {"n": n, "ux": sample(ds["ux"].values), "uy": sample(ds["uy"].values), "T": T,
            "u_kin_grid": float(ds.attrs["u_kin"]), "shape": list(shape),
            "newton_iterations": int(ds.attrs.get("newton_iterations", ds.attrs.get("steps", 0))),
            "wall_seconds": float(ds.attrs.get("wall_seconds", float("nan")))}


# --- the comparison ------------------------------------------------------------------------------

def compare(lengths, *, alpha: float, delta: float, density: float | None = None, w0: float,
            potential: str = "two-mode", realisations: int, duration: float, equilibrate: float | None = None,
            seed: int = 0, executor: cf.Executor | None = None, hydro_shape=None, n_particles: int | None = None,
            out=None, workers: int | None = None, progress: bool = False, block: float | None = None,
            target_error: float | None = None, max_realisations: int = 64, enskog_check: bool = False) -> Comparison:
    """MD against the perturbative theory and the nonlinear hydrodynamics (module docstring).

    target_error: if given, the ensemble is extended (same seeds, same store) until the
    relative standard error of the MD mode amplitude is at most this, or
    `max_realisations` is reached; the achieved value is `md["mode_amplitude_relative_err"]`.
    enskog_check: also solve the hydrodynamics with the Enskog hard-disk pressure
    (`DeltaModel(pressure="enskog")`, transport still dilute) and report it as
    `hydro_enskog` with `ratio_md_hydro_enskog`: how much of a gap is the equation of state
    of the dense well."""
    t_start = time.perf_counter()
    L, N = _gas(lengths, density, n_particles)
    alpha, delta, w0 = finite("alpha", alpha), finite("delta", delta), finite("w0", w0)
    if potential != "two-mode":
        raise GrainflowInputError(f"potential must be 'two-mode' (the shape the mode amplitude is defined on), "
                                  f"got {potential!r}")
    if not 0 < w0 <= HYDRO_W0_MAX:
        raise GrainflowInputError(f"w0 must lie in (0, {HYDRO_W0_MAX}] (the nonlinear solver's reach for the "
                                  f"Delta-model gas), got {w0:g}")
    duration = ensemble_run(realisations, duration, equilibrate, seed)
    if target_error is not None:
        target_error = positive("target_error", target_error)
    if not isinstance(max_realisations, int | np.integer) or max_realisations < realisations:
        raise GrainflowInputError(f"max_realisations must be an integer >= realisations ({realisations}), "
                                  f"got {max_realisations!r}")
    if out is not None:  # refuse an unusable folder now; it is made once every argument has passed
        check_output_folder(out, name="out")
    block = positive("block", block) if block is not None else duration / 20
    density_used = N / (L[0] * L[1])
    config = MDConfig(n_particles=N, lengths=L, alpha=alpha, delta=delta, potential="two-mode", w0=w0, block=block)
    nx, ny = config.grid.shape
    hydro_shape = default_hydro_shape(L) if hydro_shape is None else tuple(int(s) for s in hydro_shape)
    if len(hydro_shape) != 2 or min(hydro_shape) < 8 or any(s % 2 for s in hydro_shape):
        raise GrainflowInputError(f"hydro_shape must be two even sizes >= 8, got {hydro_shape}")
    model = DeltaModel(alpha, delta, density_used)
    x, y = config.grid.centres()
    mode = two_mode_shape(x, y, L)
    say = print if progress else (lambda *a, **k: None)

    # 1. theories: the perturbative one now (milliseconds; a bad case fails before any MD);
    # the nonlinear hydrodynamics (one core, 5 - 15 s a solve) in a process of its own,
    # beside the pilots and the MD (`_HydroJob`)
    pert = perturbative_fields(model, L, w0, x, y)
    models = [model]
    if enskog_check:  # the equation of state of the well: the Enskog hard-disk pressure
        models.append(DeltaModel(alpha, delta, density_used, pressure="enskog"))
    store = prepare_output_folder(out)
    hydro_job = _HydroJob(models, L, w0, hydro_shape, x, y, store)
    try:
        relaxation, equilibrate_used, res, md_arrays, md = _measure_md(
            config, model, mode, seed=int(seed), equilibrate=equilibrate, executor=executor, workers=workers,
            store=store, progress=progress, realisations=int(realisations), duration=duration,
            target_error=target_error, max_realisations=int(max_realisations), say=say)
    except BaseException:
        hydro_job.cancel()
        raise
    hydro_results = hydro_job.result()
    hyd, hydro_status = hydro_results[0]
    say(f"  hydrodynamics done ({hydro_status})")
    estimate = _Estimator(mode=mode, hydro_u=(hyd["ux"], hyd["uy"]) if hyd is not None else None,
                          block=default_block((nx, ny)), x=x, y=y, lengths=L, w0=w0,
                          state=model.reference_state(), mass=config.mass)
    if hyd is not None:  # the MD estimators again, now with the hydrodynamic flow's shape
        md = estimate.with_blocks({**md, **estimate.flow(md_arrays["n"], md_arrays["jx"], md_arrays["jy"],
                                                         md_arrays["e"])}, res.datasets)

    # 4. the same estimators on both theories; the perturbative flow is weighted by n0 (its order)
    pe = estimate.theory(pert, weight=np.full((nx, ny), model.density))
    pe["u_kin_closed_form"] = pert["u_kin_closed_form"]
    he = None
    if hyd is not None:
        he = estimate.theory(hyd)
        he.update({k: hyd[k] for k in ("u_kin_grid", "shape", "newton_iterations", "wall_seconds")})

    # 5. the coefficients: the O(W0^2) flow is proportional to g_kx - g_ky (Eq. ukinpart:
    # gamma xi^2 (ky^2 - kx^2) / ((1 + xi^2 kx^2)(1 + xi^2 ky^2))), so the flow the theory
    # predicts with the MD gas's measured response is its amplitude times the ratio of sources
    response_ratio, response_ratio_err = _ratio(md["response"]["g_difference"], md["response"]["g_difference_err"],
                                                pe["response"]["g_difference"])
    r_f, r_f_err = _ratio(md["mode_amplitude"], md["mode_amplitude_err"],
                          pe["mode_amplitude"] * response_ratio if response_ratio is not None else None,
                          pe["mode_amplitude"] * response_ratio_err if response_ratio_err is not None else None)
    r_f_reason = None
    if w0 / model.steady_temperature > LINEAR_RESPONSE_W0_MAX:
        # the measured response coefficients are the linear ones only while W0 << T: beyond
        # that the rescaling mixes in the nonlinear response and means nothing
        r_f_reason = (f"W0/T = {w0 / model.steady_temperature:.3g} > {LINEAR_RESPONSE_W0_MAX:g}: the gas's response "
                      "is not linear there, so the theory cannot be rescaled by it")
        r_f, r_f_err = None, None

    # 6. the equation of state of the well (optional): the hydrodynamics with the Enskog pressure
    he_enskog, r_he, r_he_err = None, None, None
    if enskog_check:
        hyd_e, status_e = hydro_results[1]
        he_enskog = {"status": status_e}
        if hyd_e is not None:
            he_enskog.update(estimate.theory(hyd_e))
            r_he, r_he_err = _ratio(md["mode_amplitude"], md["mode_amplitude_err"], he_enskog["mode_amplitude"])

    mfp = model.mean_free_path
    T_md = float(np.mean([float(d.attrs["temperature"]) for d in res.datasets]))
    for est, T in ((md, T_md), (pe, model.steady_temperature), (he, model.steady_temperature)):
        if est is not None:
            est.update(_numbers(est, model, min(L), T))
    md["temperature"] = T_md
    r_h, r_h_err = _ratio(md["mode_amplitude"], md["mode_amplitude_err"], he["mode_amplitude"] if he else None)
    r_p, r_p_err = _ratio(md["mode_amplitude"], md["mode_amplitude_err"], pe["mode_amplitude"])
    lmin = min(L)

    fields = _fields_dataset(x, y, md_arrays, pert, hyd, config, model)
    comparison = Comparison(
        lengths=L, n_particles=N, density=density_used, knudsen=mfp / lmin, w0=w0, alpha=alpha, delta=delta,
        seed=int(seed), realisations=res.realisations, duration=duration, equilibrate_used=equilibrate_used,
        relaxation_time=relaxation.tau if relaxation else None, events=res.events,
        wall_seconds=time.perf_counter() - t_start, md=md, perturbative=pe, hydro=he, hydro_status=hydro_status,
        ratio_md_hydro=r_h, ratio_md_hydro_err=r_h_err, ratio_md_perturbative=r_p,
        ratio_md_perturbative_err=r_p_err, response_ratio_md_kinetic=response_ratio,
        response_ratio_md_kinetic_err=response_ratio_err, ratio_md_perturbative_rescaled=r_f,
        ratio_md_perturbative_rescaled_err=r_f_err, ratio_md_perturbative_rescaled_reason=r_f_reason,
        hydro_enskog=he_enskog, ratio_md_hydro_enskog=r_he,
        ratio_md_hydro_enskog_err=r_he_err, relaxation=relaxation.to_dict() if relaxation else None,
        mean_free_path=mfp, fields=fields)
    if store is not None:
        write_json(store / "comparison.json", comparison.to_dict())
        write_netcdf(fields, store / "fields.nc")
    return comparison


@dataclass(frozen=True)
class _Estimator:
    """The estimators of one box (`estimators.flow_estimators` and `response_coefficients`)
    with the shapes and grid fixed, applied alike to MD realisations and theory fields."""

    mode: tuple
    hydro_u: tuple | None
    block: tuple
    x: np.ndarray
    y: np.ndarray
    lengths: tuple
    w0: float
    state: object
    mass: float

    def flow(self, n, jx, jy, e, *, hydro: bool = True) -> dict:
        return flow_estimators(n, jx, jy, e, mode_shape=self.mode, hydro_velocity=self.hydro_u if hydro else None,
                               mass=self.mass, block=self.block)

    def with_blocks(self, md: dict, datasets) -> dict:
        """`md` with the mode amplitude's error from the blocks inside the realisations as well
        (`estimators.block_mode_amplitude`): `mode_amplitude_err` becomes that error, the
        spread of the realisations alone stays as `mode_amplitude_err_realisations`, and
        `mode_amplitude_effective_samples` / `_few_samples` say what the error rests on.
        Datasets without blocks (stores of earlier versions) keep the realisations' error."""
        out = dict(md)
        out["mode_amplitude_err_realisations"] = md["mode_amplitude_err"]
        # the second call (after the hydrodynamics) reuses the first call's block analysis
        blocks = md.get("mode_amplitude_blocks") or block_mode_amplitude(datasets, self.mode, weight="density")
        if blocks is None:
            R = md["realisations"]
            out.update(mode_amplitude_error_from="realisations", mode_amplitude_effective_samples=float(R),
                       mode_amplitude_few_samples=R < FEW_SAMPLES)
            return out
        out.update(mode_amplitude_err=blocks["err"], mode_amplitude_error_from="blocks",
                   mode_amplitude_effective_samples=blocks["effective_samples"],
                   mode_amplitude_few_samples=blocks["few_samples"], mode_amplitude_blocks=blocks)
        return out

    def response(self, n, jx, jy, e) -> dict:
        return response_coefficients(n, jx, jy, e, x=self.x, y=self.y, lengths=self.lengths, w0=self.w0,
                                     state=self.state, mass=self.mass)

    def theory(self, f: dict, weight: np.ndarray | None = None) -> dict:
        """A theory's fields (n, ux, uy, T per cell). With `weight`, the flow estimators use
        that density (the perturbative flow is weighted by n0) while the density and
        temperature ranges and the response are those of the fields' own n and T."""
        n = f["n"]
        fields = (n, n * f["ux"], n * f["uy"], theory_energy_density(n, f["ux"], f["uy"], f["T"], self.mass))
        if weight is None:
            est = self.flow(*fields)
        else:
            w = weight
            est = self.flow(w, w * f["ux"], w * f["uy"], theory_energy_density(w, f["ux"], f["uy"], f["T"], self.mass))
            own = self.flow(*fields, hydro=False)
            est.update({k: own[k] for k in _RANGE_KEYS})
        est["response"] = self.response(*fields)
        return est


_RANGE_KEYS = ("density_contrast", "density_ratio", "density_min", "density_max", "temperature_range",
               "temperature_min", "temperature_max")


def _measure_md(config: MDConfig, model: DeltaModel, mode, *, seed: int, equilibrate: float | None, executor,
                workers, store: Path | None, progress: bool, realisations: int, duration: float,
                target_error: float | None, max_realisations: int, say):
    """Steps 2 and 3 of `compare`: the equilibration (measured by pilots unless given) and
    the ensemble until the mode amplitude's relative error is at most target_error."""
    L = config.lengths
    relaxation = None
    if equilibrate is None:
        relaxation = measure_relaxation(config, seed=seed, executor=executor, workers=workers, store=store,
                                        progress=progress,
                                        first_duration=max(PILOT_FIRST_DURATION, PILOT_LENGTH_PER_LY * min(L)))
        equilibrate_used = rounded_up(relaxation.settled)
    else:
        equilibrate_used = float(equilibrate)
    say(f"  equilibrate {equilibrate_used:g}" + (f" (measured, tau = {relaxation.tau:.3g})" if relaxation else ""))
    # the stopping rule needs no hydrodynamics: the mode amplitude is the MD's alone
    x, y = config.grid.centres()
    nx, ny = config.grid.shape
    estimate = _Estimator(mode=mode, hydro_u=None, block=default_block((nx, ny)), x=x, y=y, lengths=L,
                          w0=config.w0, state=model.reference_state(), mass=config.mass)
    res, md_arrays, md = _md_to_target(config, estimate, realisations=realisations, seed=seed,
                                       equilibrate=equilibrate_used, duration=duration, executor=executor,
                                       workers=workers, store=store, progress=progress, target_error=target_error,
                                       max_realisations=max_realisations, say=say)
    return relaxation, equilibrate_used, res, md_arrays, md


def _md_to_target(config: MDConfig, estimate: _Estimator, *, realisations: int, seed: int, equilibrate: float,
                  duration: float, executor, workers, store: Path | None, progress: bool, target_error: float | None,
                  max_realisations: int, say):
    """Run the ensemble, then extend it (same seeds, same store) until the relative error
    of the MD mode amplitude is at most target_error (or max_realisations is reached)."""
    L, N = config.lengths, config.n_particles
    tmp = tempfile.TemporaryDirectory(prefix="grainflow-compare-") if store is None else None
    md_store = (store if store is not None else Path(tmp.name if tmp is not None else ".")) / "md"
    target = realisations
    try:
        while True:
            res = run_ensemble(config, target, seed=seed, equilibrate=equilibrate, duration=duration,
                               executor=executor, store=md_store, workers=workers, progress=progress,
                               description=f"MD {L[0]:g} x {L[1]:g} (N = {N})")
            arrays = _md_arrays(res.datasets, config)
            md = estimate.flow(arrays["n"], arrays["jx"], arrays["jy"], arrays["e"])
            rel = abs(md["mode_amplitude_err"] / md["mode_amplitude"]) if md["mode_amplitude"] else math.inf
            say(f"  {res.realisations} realisations: mode amplitude {md['mode_amplitude']:.4g} +- "
                f"{md['mode_amplitude_err']:.2g} ({100 * rel:.1f} %)")
            if target_error is None or rel <= target_error or res.realisations >= max_realisations:
                break
            # the error falls as 1/sqrt(R): ask for what the measured spread says is needed (+10 %)
            target = min(max_realisations, max(res.realisations + 1,
                                               math.ceil(1.1 * res.realisations * (rel / target_error) ** 2)))
    finally:
        if tmp is not None:
            tmp.cleanup()
    # the stopping rule above uses the realisations' spread (so the run lengths do not depend
    # on the block analysis); the error reported uses the blocks too
    md = estimate.with_blocks(md, res.datasets)
    md["response"] = estimate.response(arrays["n"], arrays["jx"], arrays["jy"], arrays["e"])
    md["relative_error_target"] = target_error
    md["mode_amplitude_relative_err"] = rel
    return res, arrays, md


def _ratio(a, a_err, b, b_err=None) -> tuple[float | None, float | None]:
    """a/b with the error of independent a and b (b exact when b_err is None)."""
    if a is None or b is None or b == 0 or not math.isfinite(b):
        return None, None
    r = a / b
    rel_b = (b_err / b) if b_err else 0.0
    err = abs(r) * math.hypot(a_err / a, rel_b) if a else abs(a_err / b)
    return r, err


def _numbers(est: dict, model: DeltaModel, length: float, T: float) -> dict:
    """Re = u_kin L / nu, Ma = u_kin / sqrt(2 T/m), Kn = l / L globally and at the hill
    (the dilute mean free path goes as 1/n: the block of lowest density)."""
    mfp = model.mean_free_path
    return {"reynolds": est["u_kin"] * length * model.mass * model.density / model.eta0,
            "mach": est["u_kin"] / math.sqrt(2 * T / model.mass),
            "knudsen": mfp / length,
            "knudsen_hill": (mfp * model.density / est["density_min"] / length if est["density_min"] > 0
                             else float("inf"))}


def _md_arrays(datasets, config: MDConfig) -> dict:
    """Per-realisation n, j = n u and e = n (T + m u^2/2) per cell (exact time integrals)."""
    h2 = config.cell_size**2
    stack: dict[str, list] = {k: [] for k in ("n", "jx", "jy", "e")}
    for ds in datasets:
        s = 1.0 / (float(ds.attrs["measured_time"]) * h2)
        stack["n"].append(ds["count_integral"].values * s)
        stack["jx"].append(ds["px_integral"].values * s / config.mass)
        stack["jy"].append(ds["py_integral"].values * s / config.mass)
        stack["e"].append(ds["kinetic_integral"].values * s / config.mass)
    return {k: np.asarray(v) for k, v in stack.items()}


def _fields_dataset(x, y, md, pert, hyd, config: MDConfig, model: DeltaModel) -> xr.Dataset:
    """MD ensemble means and both theories on the cell grid (one file to plot or check)."""
    dims = ("x", "y")
    n = md["n"].mean(0)
    R = md["n"].shape[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        ux, uy = md["jx"].mean(0) / n, md["jy"].mean(0) / n
        T = md["e"].mean(0) / n - 0.5 * config.mass * (ux**2 + uy**2)
    data = {
        "md_n": (dims, n, {"long_name": "MD number density (ensemble mean)"}),
        "md_n_err": (dims, md["n"].std(0, ddof=1) / math.sqrt(R), {}),
        "md_jx": (dims, md["jx"].mean(0), {"long_name": "MD momentum density x / m"}),
        "md_jy": (dims, md["jy"].mean(0), {}),
        "md_jx_err": (dims, md["jx"].std(0, ddof=1) / math.sqrt(R), {}),
        "md_jy_err": (dims, md["jy"].std(0, ddof=1) / math.sqrt(R), {}),
        "md_T": (dims, T, {"long_name": "MD granular temperature"}),
        "perturbative_n": (dims, pert["n"], {"long_name": "n0 + n1, Eq. (rhodef)"}),
        "perturbative_ux": (dims, pert["ux"], {"long_name": "Eq. (upart)"}),
        "perturbative_uy": (dims, pert["uy"], {}),
        "perturbative_T": (dims, pert["T"], {"long_name": "T0 + T1, Eq. (hydrostatic1)"}),
        "W": (dims, config.cell_values(), {"long_name": "cell potential"}),
    }
    if hyd is not None:
        data.update({"hydro_n": (dims, hyd["n"], {"long_name": "nonlinear steady state, Eqs. (contfull)-(Gfull)"}),
                     "hydro_ux": (dims, hyd["ux"], {}), "hydro_uy": (dims, hyd["uy"], {}),
                     "hydro_T": (dims, hyd["T"], {})})
    attrs = {"grainflow_version": __version__, "realisations": R, "config": config.to_dict(),
             "xi": model.xi, "gamma": model.gamma, "eta0": model.eta0, "units": "sigma, sqrt(T_init/m)"}
    return xr.Dataset(data, coords={"x": ("x", x, {"units": "sigma"}), "y": ("y", y, {"units": "sigma"})},
                      attrs=attrs)


__all__ = ["Comparison", "compare", "measure_relaxation", "default_hydro_shape"]
