"""MD against both theories in one periodic box, for any potential W, in 2D and 3D, with
one estimator (`estimators.flow_estimates`) for MD and theory alike.

    c = compare("two-mode", (480, 120), w0=2.0, density=0.028, realisations=4, duration=2e4, out="runs/Ly120")
    c = compare("my_W.nc", (960, 240), density=0.028, realisations=16, duration=6e4)    # a user's W
    c = compare(W_array, (60, 30, 15), density=0.038, realisations=8, duration=2e4)     # 3D: spheres
    print(c.ratio_md_perturbative, c.ratio_md_hydro, c.to_dict()["md"]["u_kin"])

W is a named potential ("two-mode", "three-mode", with its amplitude `w0`), an array on the
grid x_i = i L/n of `lengths` (conventions: its trigonometric interpolant is the potential),
a callable W(x, y[, z]) of the box-corner coordinates, or a file (.npy, or NetCDF with a
variable `W`, `io.load_potential`). The dimension is len(lengths): hard disks in 2D, hard
spheres in 3D. The MD cells take W at their centres.

1. The theories, sampled on the MD cell centres:
   - perturbative, O(W^2): `theory.periodic.solve` with the Delta model's first-Sonine
     coefficients at the gas's density (Eqs. heatlin - ukin, rhodef, hydrostatic1); its
     flow is weighted by n0 (the order it is valid at), its density and temperature
     ranges are those of n0 + n1, T0 + T1 (linear response);
   - nonlinear (2D): the steady state of `grainflow.hydro` (Eqs. contfull - Gfull) on
     `hydro_shape`, interpolated spectrally (ln n, u, ln T) to the cell centres, solved in
     a process of its own while the MD runs. A failure leaves `hydro = None` with the
     reason (`hydro_status`); MD still runs;
   - the local-density law h(n) + W = C at T_st (`theory.hydrostatic`), ideal and Enskog.
2. The equilibration, if not given, is measured (`md.relaxation`) from pilot realisations.
3. MD through `run_ensemble` (resumable store `out/md`), extended to `target_error`.
4. The flow of MD and of each theory is projected on the theory's own O(W^2) flow for this
   W (for the two-mode W that flow is the closed form of Eq. (upart), `two_mode_shape`):
   `ratio_md_perturbative` is MD's amplitude over the theory's, `ratio_md_hydro` over the
   hydrodynamics'. For the two-mode W the gas's measured linear response (g_kx - g_ky,
   `estimators.response_coefficients`) rescales the prediction as well.

Units: sigma, m, T_init (velocities in sqrt(T_init/m)).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import math
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .. import __version__
from ..errors import GrainflowInputError
from ..estimators import flow_estimates, response_coefficients
from ..grids import sample_potential, spectral_interpolant, spectral_sample
from ..io import check_output_folder, json_safe, load_potential, prepare_output_folder, write_json, write_netcdf
from ..md import MDConfig, run_ensemble
from ..md.fields import CellFields
from ..md.relaxation import PILOT_FIRST_DURATION, PILOT_LENGTH_PER_LY, measure_relaxation, rounded_up
from ..potentials import NAMED_POTENTIALS, named_potential, two_mode_shape
from ..theory.hydrostatic import local_density
from ..theory.kinetics import DeltaModel
from ..validation import ensemble_run, finite, positive

#: the largest W0 the nonlinear solver reaches at the paper's gas (by continuation)
HYDRO_W0_MAX = 2.6
#: the largest W0/T at which the MD gas's measured response is taken as its linear response
#: (Fig. K: the O(W0^2) theory holds within ~20 % at W0 = 0.5)
LINEAR_RESPONSE_W0_MAX = 0.5
ESTIMATOR_KEYS = ("u_kin", "mode_amplitude", "hydro_field_amplitude", "density_contrast", "temperature_range")
AXES = ("x", "y", "z")


@dataclass
class Comparison:
    """MD and the theories in one box (JSON form: `to_dict()`; cell fields: `fields`)."""

    lengths: tuple[float, ...]
    n_particles: int
    density: float
    knudsen: float
    w0: float | None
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
    #: (a rescaling of the prediction, not a fit)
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
    #: the potential: its name, file or kind, its rms and max |W| on the cells, its SHA-256
    potential: dict = field(default_factory=dict)
    dim: int = 2
    xi: float = float("nan")
    gamma: float = float("nan")
    #: the theory's u_kin, Eq. (ukin), from the solver (Parseval on its fine grid)
    u_kin_perturbative: float = float("nan")
    #: MD's density per cell against the local-density laws and n0 + n1
    density_profile: dict | None = None
    fields: xr.Dataset | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "fields"}
        d["lengths"] = list(self.lengths)
        return json_safe(d)


# --- the potential -----------------------------------------------------------------------

@dataclass(frozen=True)
class Potential:
    """A potential resolved for one box: W(x, y[, z]) of the box-corner coordinates, what the
    MD configuration takes (`md_options`), and where it came from (`describe`)."""

    W: Callable
    md_options: dict
    label: str
    kind: str  # "named", "array", "callable", "file"
    w0: float | None

    @property
    def name(self) -> str | None:
        return self.label if self.kind == "named" else None


#: where the values of an array potential sit: on the grid x_i = i L/n (conventions), or at the
#: MD cell centres x_i = (i + 1/2) L/n
POTENTIAL_GRIDS = ("nodes", "cells")


def resolve_potential(W, lengths: tuple[float, ...], *, w0: float | None = None, variable: str = "W",
                      grid: str | None = None) -> Potential:
    """The potential of `compare` from a name, an array, a callable or a file (module docstring).

    grid: where an array's values sit, "nodes" (x_i = i L/n, the default) or "cells" (the MD cell
    centres, x_i = (i + 1/2) L/n); a NetCDF file's coordinates say it themselves (x[0] = 0 or
    half a spacing), and a `grid` that contradicts them is refused."""
    if grid is not None and grid not in POTENTIAL_GRIDS:
        raise GrainflowInputError(f"grid must be one of {', '.join(POTENTIAL_GRIDS)}, got {grid!r}")
    D = len(lengths)
    if isinstance(W, str) and W in NAMED_POTENTIALS:
        if W == "none":
            raise GrainflowInputError("W = 'none' drives no flow: there is nothing to compare")
        if NAMED_POTENTIALS[W] != D:
            raise GrainflowInputError(f"W = {W!r} is {NAMED_POTENTIALS[W]}D, but lengths {list(lengths)} are {D}D")
        if w0 is None:
            raise GrainflowInputError(f"the named potential {W!r} needs its amplitude w0")
        w0 = finite("w0", w0)
        if w0 <= 0:
            raise GrainflowInputError(f"w0 must be positive, got {w0:g}")
        return Potential(named_potential(W, lengths, w0), {"potential": W, "w0": w0}, W, "named", w0)
    if w0 is not None:
        raise GrainflowInputError("w0 is the amplitude of a named potential; a given W (array, callable or file) "
                                  "carries its own strength: leave w0 out")
    if isinstance(W, str | os.PathLike):
        path = Path(W)
        if not path.suffix:
            raise GrainflowInputError(f"W = {str(W)!r} is neither a named potential ({', '.join(NAMED_POTENTIALS)}) "
                                      "nor a potential file (.npy or .nc)")
        values, file_lengths = load_potential(path, variable)
        if file_lengths is not None and not np.allclose(file_lengths, lengths, rtol=1e-9, atol=0):
            raise GrainflowInputError(f"the potential file {str(path)!r} is on a box {list(file_lengths)}, "
                                      f"not lengths {list(lengths)}")
        if file_lengths is not None:  # NetCDF: the coordinates say where the values sit
            found = _grid_of_file(path, values.shape, lengths)
            if grid is not None and grid != found:
                raise GrainflowInputError(f"the coordinates of {str(path)!r} put its values on the {found}, "
                                          f"not the {grid}")
            grid = found
        resolved = resolve_potential(values, lengths, grid=grid)
        return Potential(resolved.W, resolved.md_options, str(path), "file", None)
    if callable(W):
        return Potential(W, {"potential": W}, getattr(W, "__name__", "callable"), "callable", None)
    values = sample_potential(W, lengths, name="W")
    if values.ndim != D:
        raise GrainflowInputError(f"W has {values.ndim} dimensions, lengths {list(lengths)} have {D}")
    interpolant = spectral_interpolant(values, lengths)
    if grid == "cells":  # the values sit half a spacing in: W(x) = interpolant(x - h/2)
        interpolant = _shifted(interpolant, tuple(-0.5 * L / n for L, n in zip(lengths, values.shape, strict=True)))
    return Potential(interpolant, {"potential": interpolant}, f"array {list(values.shape)} on the {grid or 'nodes'}",
                     "array", None)


def _shifted(W: Callable, offsets: tuple[float, ...]) -> Callable:
    """W(x + offsets) (picklable)."""
    return partial(_evaluate_shifted, W=W, offsets=offsets)


def _evaluate_shifted(*X, W, offsets):
    return W(*(x + o for x, o in zip(X, offsets, strict=True)))


def _grid_of_file(path: Path, shape: tuple[int, ...], lengths) -> str:
    """"nodes" or "cells" from a NetCDF potential's coordinates (x[0] = 0 or half a spacing)."""
    with xr.open_dataset(path) as ds:
        found = set()
        for a, n, L in zip(AXES, shape, lengths, strict=False):
            if a in ds.coords and ds[a].size:
                first, h = float(ds[a].values[0]), float(L) / n
                if abs(first) < 1e-9 * h:
                    found.add("nodes")
                elif abs(first - h / 2) < 1e-9 * h:
                    found.add("cells")
                else:
                    raise GrainflowInputError(f"{str(path)!r}: its {a} coordinate starts at {first:g}, neither 0 (the "
                                              f"grid x_i = i L/n) nor {h / 2:g} (the cell centres)")
    if len(found) > 1:
        raise GrainflowInputError(f"{str(path)!r}: its coordinates mix the grid nodes and the cell centres")
    return found.pop() if found else "nodes"


def _box(lengths, density, n_particles, cell_size: float = 1.0) -> tuple[tuple[float, ...], int]:
    if isinstance(lengths, str) or not hasattr(lengths, "__len__") or len(lengths) not in (2, 3):
        raise GrainflowInputError(f"lengths must be (Lx, Ly) or (Lx, Ly, Lz), got {lengths!r}")
    L = tuple(positive(f"l{a}", v) for a, v in zip(AXES, lengths, strict=False))
    for a, v in zip(AXES, L, strict=False):
        cells = v / cell_size
        if abs(cells - round(cells)) > 1e-9 * cells:
            raise GrainflowInputError(f"l{a} = {v:g} is not a whole number of MD cells (cell size {cell_size:g})")
    if (density is None) == (n_particles is None):
        raise GrainflowInputError("give exactly one of density and n_particles")
    volume = math.prod(L)
    if n_particles is None:
        n = int(round(positive("density", density) * volume))
    elif not isinstance(n_particles, int | np.integer) or isinstance(n_particles, bool):
        raise GrainflowInputError(f"n_particles must be an integer, got {n_particles!r}")
    else:
        n = int(n_particles)
    if n < 2:
        raise GrainflowInputError(f"{n} particles in a {' x '.join(f'{v:g}' for v in L)} box: need at least 2")
    return L, n


# --- theories on the MD cell grid --------------------------------------------------------

def default_hydro_shape(lengths) -> tuple[int, int]:
    """The hydro grid: 16 points across the shorter side, the same spacing along the longer
    (converged to 1e-4 in u_kin at the paper's W0 = 2; docs/physics.md)."""
    lx, ly = (float(v) for v in lengths)
    if lx >= ly:
        return (max(8, 2 * round(8 * lx / ly)), 16)
    return (16, max(8, 2 * round(8 * ly / lx)))


def perturbative_fields(model: DeltaModel, potential: Potential, config: MDConfig) -> dict:
    """The O(W^2) theory at the MD cell centres: n0 + n1, T0 + T1 (Eqs. rhodef,
    hydrostatic1) and the flow u (Eq. upart via the periodic solver), u_kin (Eq. ukin)."""
    from ..theory.periodic import solve

    L, h = config.lengths, config.cell_size
    W = potential.W
    # the solver's grid is x_i = i L/n: shift W by half a cell so its grid points are the cell centres
    ds = solve(lambda *X: W(*(x + h / 2 for x in X)), L, shape=config.grid.shape, state=model.reference_state())
    out = {"n": model.density + ds["n1"].values, "T": model.steady_temperature + ds["T1"].values,
           "u": tuple(ds[f"u{a}"].values for a in AXES[: len(L)]), "u_kin_closed_form": float(ds.attrs["u_kin"]),
           "n0": model.density, "T0": model.steady_temperature}
    return out


def _potential_key(values: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(values, dtype=float).tobytes()).hexdigest()


def _hydro_path(model: DeltaModel, store: Path | None) -> Path | None:
    name = "hydro.nc" if model.pressure == "ideal" else f"hydro_{model.pressure}.nc"
    return store / name if store is not None else None


def _cached_hydro(model: DeltaModel, key: str, shape, store: Path | None) -> xr.Dataset | None:
    """The steady state stored by an earlier run with the same model, W and grid, or None."""
    path = _hydro_path(model, store)
    if path is None or not path.exists():
        return None
    with xr.open_dataset(path) as old:
        old = old.load()
    same = (list(old["n"].shape) == list(shape) and old.attrs.get("potential_sha256") == key
            and abs(float(old.attrs.get("n0", -1)) - model.density) < 1e-15
            and abs(float(old.attrs.get("alpha", -1)) - model.alpha) < 1e-15
            and abs(float(old.attrs.get("delta", -1)) - model.delta) < 1e-15
            and old.attrs.get("pressure", "ideal") == model.pressure)
    return old if same else None


def _solve_hydro(models: list[DeltaModel], W: np.ndarray, lengths, shape, attrs: dict
                 ) -> list[tuple[xr.Dataset | None, str]]:
    """The nonlinear steady state of each model for W on the hydro grid (a worker task: no
    files), or (None, reason)."""
    from ..hydro import SolverError, steady_state

    out: list[tuple[xr.Dataset | None, str]] = []
    for model in models:
        try:
            ds = steady_state(W, lengths, model, n0=model.density, shape=shape)
        except SolverError as exc:
            out.append((None, f"hydro failed: {exc}"))
            continue
        ds.attrs.update(alpha=model.alpha, delta=model.delta, pressure=model.pressure, **attrs)
        out.append((ds, "converged"))
    return out


class _HydroJob:
    """The steady states of `models` (the dilute and, optionally, the Enskog pressure):
    read from the store, or solved in a `BackgroundTask` while the caller runs the MD (the
    solver uses one core for 5 - 15 s a model while the pilots and the MD keep the pool busy).
    `result()` writes what was solved to the store and returns, per model, the fields at the
    cell centres (or None) and the status."""

    def __init__(self, models: list[DeltaModel], potential: Potential, lengths, shape, centres, store: Path | None):
        from ..md.ensemble import BackgroundTask

        self.models, self.lengths, self.shape, self.centres, self.store = models, lengths, shape, centres, store
        W = sample_potential(potential.W, lengths, shape)
        key = _potential_key(W)
        attrs: dict[str, Any] = {"potential_sha256": key, "potential": potential.label}
        if potential.w0 is not None:
            attrs["w0"] = potential.w0
        self.cached = [_cached_hydro(m, key, shape, store) for m in models]
        todo = [m for m, c in zip(models, self.cached, strict=True) if c is None]
        self.task = BackgroundTask(_solve_hydro, todo, W, lengths, shape, attrs) if todo else None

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
            out.append((None, status) if ds is None else (_hydro_sample(ds, self.lengths, self.shape, self.centres),
                                                          status))
        return out


def _hydro_sample(ds: xr.Dataset, lengths, shape, centres) -> dict:
    """A steady state's fields at the MD cell centres (spectral interpolation)."""
    x, y = centres
    sample = lambda f: spectral_sample(f, lengths, x, y)  # noqa: E731
    n = np.exp(sample(np.log(ds["n"].values)))
    T = np.exp(sample(np.log(ds["T"].values)))
    return {"n": n, "u": (sample(ds["ux"].values), sample(ds["uy"].values)), "T": T,
            "u_kin_grid": float(ds.attrs["u_kin"]), "shape": list(shape),
            "newton_iterations": int(ds.attrs.get("newton_iterations", ds.attrs.get("steps", 0))),
            "wall_seconds": float(ds.attrs.get("wall_seconds", float("nan")))}


# --- the comparison ------------------------------------------------------------------------------

def compare(W, lengths, *, w0: float | None = None, alpha: float = 0.85, delta: float = 0.1643,
            density: float | None = None, n_particles: int | None = None, realisations: int, duration: float,
            equilibrate: float | None = None, seed: int = 0, executor: cf.Executor | None = None,
            hydro_shape=None, out=None, workers: int | None = None, progress: bool = False,
            block: float | None = None, target_error: float | None = None, max_realisations: int = 64,
            enskog_check: bool = False, variable: str = "W", grid: str | None = None) -> Comparison:
    """MD against the perturbative theory, the nonlinear hydrodynamics (2D) and the
    local-density law for the potential W in the box `lengths` (module docstring).

    target_error: if given, the ensemble is extended (same seeds, same store) until the
    relative standard error (between realisations) of the MD mode amplitude is at most this,
    or `max_realisations` is reached; the achieved value is `md["mode_amplitude_relative_err"]`.
    enskog_check (2D): also solve the hydrodynamics with the Enskog hard-disk pressure and
    report it as `hydro_enskog` with `ratio_md_hydro_enskog`. variable: the NetCDF variable of
    a potential file; grid: where an array's values sit (`resolve_potential`)."""
    t_start = time.perf_counter()
    L, N = _box(lengths, density, n_particles)
    D = len(L)
    alpha, delta = finite("alpha", alpha), finite("delta", delta)
    potential = resolve_potential(W, L, w0=w0, variable=variable, grid=grid)
    if potential.kind == "named" and D == 2 and not potential.w0 <= HYDRO_W0_MAX:  # type: ignore[operator]
        raise GrainflowInputError(f"w0 must lie in (0, {HYDRO_W0_MAX}] (the nonlinear solver's reach for the "
                                  f"Delta-model gas), got {potential.w0:g}")
    duration = ensemble_run(realisations, duration, equilibrate, seed)
    if target_error is not None:
        target_error = positive("target_error", target_error)
    if not isinstance(max_realisations, int | np.integer) or max_realisations < realisations:
        raise GrainflowInputError(f"max_realisations must be an integer >= realisations ({realisations}), "
                                  f"got {max_realisations!r}")
    if D == 3 and (hydro_shape is not None or enskog_check):
        raise GrainflowInputError("hydro_shape and enskog_check are 2D options: grainflow's nonlinear "
                                  "hydrodynamics is 2D")
    if out is not None:  # refuse an unusable folder now; it is made once every argument has passed
        check_output_folder(out, name="out")
    block = positive("block", block) if block is not None else duration / 20
    config = MDConfig(n_particles=N, lengths=L, alpha=alpha, delta=delta, block=block, **potential.md_options)
    density_used = N / math.prod(L)
    if D == 2:
        hydro_shape = default_hydro_shape(L) if hydro_shape is None else tuple(int(s) for s in hydro_shape)
        if len(hydro_shape) != 2 or min(hydro_shape) < 8 or any(s % 2 for s in hydro_shape):
            raise GrainflowInputError(f"hydro_shape must be two even sizes >= 8, got {hydro_shape}")
    model = DeltaModel(alpha, delta, density_used, dim=D)
    centres = config.grid.centres()
    say = print if progress else (lambda *a, **k: None)

    # 1. theories: the perturbative one now (seconds at most; a bad case fails before any MD);
    # the nonlinear hydrodynamics (one core, 5 - 15 s a solve) in a process of its own
    pert = perturbative_fields(model, potential, config)
    # the direction MD and theories are projected on: the theory's own flow for this W (for
    # the two-mode W its closed form, Eq. (upart), the same direction)
    pattern = two_mode_shape(centres[0], centres[1], L) if potential.name == "two-mode" else pert["u"]
    if not np.any([np.any(c != 0) for c in pattern]):
        raise GrainflowInputError("the O(W^2) theory gives this W no flow (a W with a quiescent state, "
                                  "theory.quiescent): there is no flow to project on")
    W_cells = config.cell_values()
    laws = {"ideal_barometric": local_density(W_cells, model),
            "enskog": local_density(W_cells, DeltaModel(alpha, delta, density_used, dim=D, pressure="enskog"))}
    models = [model]
    if enskog_check:  # the equation of state of the well: the Enskog hard-disk pressure
        models.append(DeltaModel(alpha, delta, density_used, pressure="enskog"))
    store = prepare_output_folder(out)
    hydro_job = _HydroJob(models, potential, L, hydro_shape, centres, store) if D == 2 else None
    try:
        relaxation, equilibrate_used, cells, md = _measure_md(
            config, pattern if potential.name != "two-mode" else None, pattern, seed=int(seed),
            equilibrate=equilibrate, executor=executor, workers=workers, store=store, progress=progress,
            realisations=int(realisations), duration=duration, target_error=target_error,
            max_realisations=int(max_realisations), say=say)
    except BaseException:
        if hydro_job is not None:
            hydro_job.cancel()
        raise
    hydro_results = hydro_job.result() if hydro_job is not None else [(None, "not solved: 3D")]
    hyd, hydro_status = hydro_results[0]
    say(f"  hydrodynamics: {hydro_status}")
    theory_cells = partial(_theory_cells, config, W_cells)
    if hyd is not None:  # the MD estimates again, now with the hydrodynamic flow's shape too
        md = {**md, **flow_estimates(cells, shape=pattern, weight="density", hydro_shape=hyd["u"])}

    # 4. the same estimator on every theory; the perturbative flow is weighted by n0 (its order)
    pe = _theory_estimates(pert, pattern, theory_cells, weight=model.density, hydro_shape=hyd["u"] if hyd else None)
    pe["u_kin_closed_form"] = pert["u_kin_closed_form"]
    he = None
    if hyd is not None:
        he = _theory_estimates(hyd, pattern, theory_cells, hydro_shape=hyd["u"])
        he.update({k: hyd[k] for k in ("u_kin_grid", "shape", "newton_iterations", "wall_seconds")})

    # 5. the two-mode W's response coefficients: the O(W0^2) flow is proportional to
    # g_kx - g_ky (Eq. ukinpart), so the flow the theory predicts with the MD gas's measured
    # response is its amplitude times the ratio of sources
    response_ratio = response_ratio_err = r_f = r_f_err = None
    r_f_reason: str | None = "the response rescaling is defined for the two-mode W"
    if potential.name == "two-mode":
        assert potential.w0 is not None
        state = model.reference_state()
        md["response"] = _response(cells, potential.w0, state)
        pe["response"] = _response(_theory_cells(config, W_cells, pert), potential.w0, state)
        if he is not None and hyd is not None:
            he["response"] = _response(_theory_cells(config, W_cells, hyd), potential.w0, state)
        response_ratio, response_ratio_err = _ratio(md["response"]["g_difference"],
                                                    md["response"]["g_difference_err"], pe["response"]["g_difference"])
        r_f, r_f_err = _ratio(md["mode_amplitude"], md["mode_amplitude_err"],
                              pe["mode_amplitude"] * response_ratio if response_ratio is not None else None,
                              pe["mode_amplitude"] * response_ratio_err if response_ratio_err is not None else None)
        r_f_reason = None
        if potential.w0 / model.steady_temperature > LINEAR_RESPONSE_W0_MAX:
            # the measured response coefficients are the linear ones only while W0 << T: beyond
            # that the rescaling mixes in the nonlinear response and means nothing
            r_f_reason = (f"W0/T = {potential.w0 / model.steady_temperature:.3g} > {LINEAR_RESPONSE_W0_MAX:g}: the "
                          "gas's response is not linear there, so the theory cannot be rescaled by it")
            r_f, r_f_err = None, None

    # 6. the equation of state of the well (optional): the hydrodynamics with the Enskog pressure
    he_enskog: dict[str, Any] | None = None
    r_he, r_he_err = None, None
    if enskog_check:
        hyd_e, status_e = hydro_results[1]
        enskog: dict[str, Any] = {"status": status_e}
        if hyd_e is not None:
            enskog.update(_theory_estimates(hyd_e, pattern, theory_cells, hydro_shape=hyd["u"] if hyd else None))
            if potential.name == "two-mode":
                assert potential.w0 is not None
                enskog["response"] = _response(_theory_cells(config, W_cells, hyd_e), potential.w0,
                                               model.reference_state())
            r_he, r_he_err = _ratio(md["mode_amplitude"], md["mode_amplitude_err"], enskog["mode_amplitude"])
        he_enskog = enskog

    mfp = model.mean_free_path
    datasets = cells.datasets
    T_md = [float(d.attrs["temperature"]) for d in datasets]
    for est, T in ((md, float(np.mean(T_md))), (pe, model.steady_temperature), (he, model.steady_temperature)):
        if est is not None:
            est.update(_numbers(est, model, min(L), T))
    md["temperature"] = float(np.mean(T_md))
    md["temperature_err"] = float(np.std(T_md, ddof=1) / math.sqrt(len(T_md))) if len(T_md) > 1 else float("nan")
    md["temperature_theory"] = model.steady_temperature
    r_h, r_h_err = _ratio(md["mode_amplitude"], md["mode_amplitude_err"], he["mode_amplitude"] if he else None)
    r_p, r_p_err = _ratio(md["mode_amplitude"], md["mode_amplitude_err"], pe["mode_amplitude"])
    mean = cells.mean_fields()
    profile = _density_profile(mean["n"].values, mean["n_err"].values, laws, pert["n"])
    fields = _fields_dataset(mean, pert, hyd, laws, config, model, potential)
    comparison = Comparison(
        lengths=L, n_particles=N, density=density_used, knudsen=mfp / min(L), w0=potential.w0, alpha=alpha,
        delta=delta, seed=int(seed), realisations=cells.realisations, duration=duration,
        equilibrate_used=equilibrate_used, relaxation_time=relaxation.tau if relaxation else None,
        events=int(sum(int(ds.attrs.get("events", 0)) for ds in datasets)),
        wall_seconds=time.perf_counter() - t_start, md=md, perturbative=pe, hydro=he, hydro_status=hydro_status,
        ratio_md_hydro=r_h, ratio_md_hydro_err=r_h_err, ratio_md_perturbative=r_p,
        ratio_md_perturbative_err=r_p_err, response_ratio_md_kinetic=response_ratio,
        response_ratio_md_kinetic_err=response_ratio_err, ratio_md_perturbative_rescaled=r_f,
        ratio_md_perturbative_rescaled_err=r_f_err, ratio_md_perturbative_rescaled_reason=r_f_reason,
        hydro_enskog=he_enskog, ratio_md_hydro_enskog=r_he, ratio_md_hydro_enskog_err=r_he_err,
        relaxation=relaxation.to_dict() if relaxation else None, mean_free_path=mfp,
        potential={"label": potential.label, "kind": potential.kind, "w0": potential.w0,
                   "rms": float(np.sqrt(np.mean((W_cells - W_cells.mean()) ** 2))),
                   "max_abs": float(np.abs(W_cells).max()), "sha256": _potential_key(W_cells)},
        dim=D, xi=model.xi, gamma=model.gamma, u_kin_perturbative=pert["u_kin_closed_form"],
        density_profile=profile, fields=fields)
    if store is not None:
        write_json(store / "comparison.json", comparison.to_dict())
        write_netcdf(fields, store / "fields.nc")
    return comparison


_RANGE_KEYS = ("density_contrast", "density_ratio", "density_min", "density_max", "temperature_range",
               "temperature_min", "temperature_max")


def _theory_cells(config: MDConfig, W_cells: np.ndarray, theory: dict, *, weight: float | None = None) -> CellFields:
    """A theory's fields as `CellFields` (n, u, T per cell; with `weight`, the flow carried by
    the uniform density `weight` instead of the theory's own n)."""
    n = theory["n"] if weight is None else np.full(theory["n"].shape, float(weight))
    return CellFields.from_theory(n, theory["u"], theory["T"], coords=config.grid.centres(), lengths=config.lengths,
                                  cell_size=config.cell_size, mass=config.mass, W=W_cells)


def _theory_estimates(theory: dict, pattern, cells_of, *, weight: float | None = None, hydro_shape=None) -> dict:
    """The flow estimates of a theory's fields. With `weight`, the flow is weighted by that
    uniform density (the O(W^2) flow's order) while the density and temperature ranges are
    those of the theory's own n and T."""
    est = flow_estimates(cells_of(theory, weight=weight), shape=pattern, weight="density", hydro_shape=hydro_shape)
    if weight is not None:
        own = flow_estimates(cells_of(theory), shape=pattern, weight="density")
        est.update({k: own[k] for k in _RANGE_KEYS})
    return est


def _response(cells: CellFields, w0: float, state) -> dict:
    """The two-mode response coefficients of a field set (`estimators.response_coefficients`)."""
    n, j, e = cells.densities()
    return response_coefficients(n, j[:, 0], j[:, 1], e, x=cells.coords[0], y=cells.coords[1],
                                 lengths=cells.lengths, w0=w0, state=state, mass=cells.mass)


def _measure_md(config: MDConfig, relaxation_shape, pattern, *, seed: int, equilibrate: float | None, executor,
                workers, store: Path | None, progress: bool, realisations: int, duration: float,
                target_error: float | None, max_realisations: int, say):
    """Steps 2 and 3 of `compare`: the equilibration (measured by pilots unless given) and
    the ensemble, extended (same seeds, same store) until the relative error of the MD mode
    amplitude between realisations is at most target_error (or max_realisations is reached)."""
    L, N = config.lengths, config.n_particles
    relaxation = None
    if equilibrate is None:
        relaxation = measure_relaxation(config, seed=seed, executor=executor, workers=workers, store=store,
                                        progress=progress, flow_shape=relaxation_shape,
                                        first_duration=max(PILOT_FIRST_DURATION, PILOT_LENGTH_PER_LY * min(L)))
        equilibrate_used = rounded_up(relaxation.settled)
    else:
        equilibrate_used = float(equilibrate)
    say(f"  equilibrate {equilibrate_used:g}" + (f" (measured, tau = {relaxation.tau:.3g})" if relaxation else ""))
    tmp = tempfile.TemporaryDirectory(prefix="grainflow-compare-") if store is None else None
    md_store = (store if store is not None else Path(tmp.name if tmp is not None else ".")) / "md"
    target = realisations
    try:
        while True:
            res = run_ensemble(config, target, seed=seed, equilibrate=equilibrate_used, duration=duration,
                               executor=executor, store=md_store, workers=workers, progress=progress,
                               description=f"MD {' x '.join(f'{v:g}' for v in L)} (N = {N})")
            cells = CellFields.from_datasets(res.datasets)
            md = flow_estimates(cells, shape=pattern, weight="density")
            # the stopping rule uses the realisations' spread, so that the run lengths do not
            # depend on the block analysis; the error reported uses the blocks too
            err = md["mode_amplitude_err_realisations"]
            rel = abs(err / md["mode_amplitude"]) if md["mode_amplitude"] else math.inf
            say(f"  {res.realisations} realisations: mode amplitude {md['mode_amplitude']:.4g} +- "
                f"{err:.2g} ({100 * rel:.1f} %)")
            if target_error is None or rel <= target_error or res.realisations >= max_realisations:
                break
            # the error falls as 1/sqrt(R): ask for what the measured spread says is needed (+10 %)
            target = min(max_realisations, max(res.realisations + 1,
                                               math.ceil(1.1 * res.realisations * (rel / target_error) ** 2)))
    finally:
        if tmp is not None:
            tmp.cleanup()
    md["relative_error_target"] = target_error
    md["mode_amplitude_relative_err"] = rel
    return relaxation, equilibrate_used, cells, md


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


def _density_profile(n_md: np.ndarray, n_err: np.ndarray, laws: dict, n_pert: np.ndarray) -> dict:
    """MD density against each law: rms and largest relative deviation, chi^2 per cell
    with the MD errors, and the densest and emptiest cells of each."""
    out: dict[str, Any] = {"md_max": float(n_md.max()), "md_min": float(n_md.min()),
                           "md_contrast": float((n_md.max() - n_md.min()) / n_md.mean())}
    n_mean = float(n_md.mean())
    for name, n_law in (*laws.items(), ("perturbative", n_pert)):
        # per cell relative to the law; n0 + n1 can be <= 0 where W0/T is not small, so the
        # deviation over the mean density is reported for every law too
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(n_law > 0, (n_md - n_law) / n_law, np.inf)
            chi2 = np.where(n_err > 0, ((n_md - n_law) / n_err) ** 2, np.nan)
        out[name] = {"rms_relative_deviation": float(np.sqrt(np.mean(rel**2))),
                     "rms_deviation_over_mean": float(np.sqrt(np.mean((n_md - n_law) ** 2)) / n_mean),
                     "cells_nonpositive": int(np.count_nonzero(n_law <= 0)),
                     "max_relative_deviation": float(np.abs(rel).max()),
                     "chi2_per_cell": float(np.nanmean(chi2)), "max": float(n_law.max()), "min": float(n_law.min()),
                     "well_ratio_md": float(n_md.max() / n_law.max())}
    return out


def _fields_dataset(mean: xr.Dataset, pert: dict, hyd: dict | None, laws: dict, config: MDConfig, model: DeltaModel,
                    potential: Potential) -> xr.Dataset:
    """MD ensemble means and the theories on the cell grid (one file to plot or check)."""
    axes = AXES[: config.dim]
    data: dict[str, Any] = {f"md_{k}": mean[k].variable
                            for k in ("n", "n_err", "T", *(f"{p}{a}" for p in ("j", "u") for a in axes),
                                      *(f"j{a}_err" for a in axes))}
    data.update({"perturbative_n": (axes, pert["n"], {"long_name": "n0 + n1, Eq. (rhodef)"}),
                 "perturbative_T": (axes, pert["T"], {"long_name": "T0 + T1, Eq. (hydrostatic1)"}),
                 **{f"perturbative_u{a}": (axes, u, {"long_name": "Eq. (upart)"})
                    for a, u in zip(axes, pert["u"], strict=True)},
                 "local_density_enskog": (axes, laws["enskog"], {"long_name": "h(n) + W = C, Enskog pressure"}),
                 "local_density_ideal": (axes, laws["ideal_barometric"], {"long_name": "n0 exp(-W/T) normalised"}),
                 "W": (axes, config.cell_values(), {"long_name": "cell potential"})})
    if hyd is not None:
        data.update({"hydro_n": (axes, hyd["n"], {"long_name": "nonlinear steady state, Eqs. (contfull)-(Gfull)"}),
                     **{f"hydro_u{a}": (axes, u, {}) for a, u in zip(axes, hyd["u"], strict=True)},
                     "hydro_T": (axes, hyd["T"], {})})
    attrs = {"grainflow_version": __version__, "realisations": int(mean.attrs["realisations"]),
             "config": config.to_dict(), "xi": model.xi, "gamma": model.gamma, "eta0": model.eta0,
             "potential": potential.label, "units": "sigma, sqrt(T_init/m)"}
    coords = {a: (a, c, {"units": "sigma"}) for a, c in zip(axes, config.grid.centres(), strict=True)}
    return xr.Dataset(data, coords=coords, attrs=attrs)


__all__ = ["ESTIMATOR_KEYS", "HYDRO_W0_MAX", "LINEAR_RESPONSE_W0_MAX", "Comparison", "Potential", "compare",
           "default_hydro_shape", "perturbative_fields", "resolve_potential"]
