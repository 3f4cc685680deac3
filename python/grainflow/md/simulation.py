"""Event-driven MD of the paper's gas (Supplemental Material, "Molecular Dynamics
Simulations") driven from Python: a validated configuration, the Rust engine
(`grainflow._core.MdEngine`), exact per-cell time averages, checkpoints.

Units: m = sigma = 1 and T_init = 1 by default (shared/design/conventions.md).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from dataclasses import fields as dc_fields
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .. import __version__, _core
from ..errors import (
    CheckpointDimensionError,
    CheckpointVersionError,
    CorruptCheckpointError,
    ForeignCheckpointError,
    GrainflowInputError,
    GrainflowWarning,
    TruncatedCheckpointError,
    engine_error,
)
from ..io import atomic_write_bytes
from ..potentials import NAMED_POTENTIALS, named_potential
from ..validation import boolean, check_memory, field_array, finite, integer, nonnegative, positive, seed_value
from .cells import CellGrid, discretise_potential

#: the environment variable that chooses the event loop, and what it may say (the
#: engine's own names, plus "auto")
ISA_VARIABLE: str = _core.ISA_VARIABLE
ISA_CHOICES: tuple[str, ...] = ("auto", *_core.ISA_NAMES)


def engine_isa() -> str:
    """The instruction set the engine's event loop runs with on this machine:
    "x86-64-v3" (AVX2, BMI; no FMA) where the CPU has it, else "baseline" (forced by
    GRAINFLOW_MD_ISA=baseline before the import). Both make bit-identical trajectories."""
    _check_isa_variable()
    return str(_core.ENGINE_ISA)


def _check_isa_variable() -> None:
    """A GRAINFLOW_MD_ISA the engine would not understand is refused, not ignored; one that
    asks for a loop the engine is not running (x86-64-v3 on a CPU without it, or either one
    set after the import, when the engine had chosen) is warned about."""
    value = os.environ.get(ISA_VARIABLE, "").strip().lower()
    if value and value not in ISA_CHOICES:
        raise GrainflowInputError(f"{ISA_VARIABLE}={value!r} is not one of {', '.join(ISA_CHOICES)} "
                                  "(baseline forces the baseline event loop; unset means auto)")
    if value not in ("", "auto", _core.ENGINE_ISA):
        why = "the variable was set after the import" if value == "baseline" else \
            "this CPU lacks x86-64-v3 or the variable was set after the import"
        warnings.warn(f"{ISA_VARIABLE}={value}, but the engine runs its {_core.ENGINE_ISA} loop: {why}",
                      GrainflowWarning, stacklevel=3)


#: named potentials and the dimension each exists in (None: any)


@dataclass(frozen=True)
class MDConfig:
    """Parameters of one simulation (the TOML keys are these field names).

    The dimension follows from `lengths`: (Lx, Ly) for hard disks, (Lx, Ly, Lz) for
    hard spheres. potential: "two-mode" (2D, W = -w0 [cos(2 pi x/Lx) + cos(2 pi y/Ly)],
    Eq. Wpart), "three-mode" (3D, W = -w0 [cos(2 pi x/Lx) + cos(2 pi y/Ly) +
    cos(2 pi z/Lz)]), "none", a callable W(x, y[, z]) sampled at the cell centres, or an
    array of cell values of the grid's shape; `potential_file` (.npy or .nc) overrides it.
    The default potential is the mode potential of the dimension.

    obstacle: an optional fixed sphere (disk in 2D), the held intruder of self-phoresis:
    {"centre": [x, y(, z)], "radius": R, "rule": "bounce_back" | "specular"}, R the
    distance of closest approach of a particle's centre; particles are placed outside it,
    and the engine records the impulses it receives (`Simulation.obstacle()`). The number
    density is then N over the free volume (the box minus the obstacle).
    """

    n_particles: int
    lengths: tuple[float, ...]
    alpha: float = 0.85
    delta: float = 0.1643
    potential: object = None
    w0: float = 2.0
    potential_file: str | None = None
    cell_size: float = 1.0
    t_init: float = 1.0
    mass: float = 1.0
    diameter: float = 1.0
    block: float = 100.0
    #: optional: the intended number density, checked against n_particles / (free volume)
    density: float | None = None
    obstacle: dict | None = None

    #: the obstacle's surface rules: bounce-back (no slip) and specular (perfect slip)
    OBSTACLE_RULES = ("bounce_back", "specular")

    def __post_init__(self):
        n = integer("n_particles", self.n_particles, minimum=1)
        # ~200 bytes a particle (state, event records, tree): refuse before anything is sized by it
        check_memory("n_particles", 200.0 * n, f"{n} particles")
        if isinstance(self.lengths, str | bytes) or not hasattr(self.lengths, "__len__") \
                or len(self.lengths) not in (2, 3):
            raise GrainflowInputError(f"lengths must be (Lx, Ly) or (Lx, Ly, Lz), got {self.lengths!r}")
        object.__setattr__(self, "lengths", tuple(positive(f"lengths[{i}]", v) for i, v in enumerate(self.lengths)))
        dim = self.dim
        if self.potential is None:
            object.__setattr__(self, "potential", "two-mode" if dim == 2 else "three-mode")
        alpha = finite("alpha", self.alpha)
        if not 0 < alpha <= 1:
            raise GrainflowInputError(f"alpha must lie in (0, 1], got {alpha}")
        if finite("delta", self.delta) < 0:
            raise GrainflowInputError(f"delta must be >= 0, got {self.delta}")
        for name in ("cell_size", "t_init", "mass", "diameter", "block"):
            positive(name, getattr(self, name))
        finite("w0", self.w0)
        if isinstance(self.potential, str):
            if self.potential not in NAMED_POTENTIALS:
                raise GrainflowInputError(f"potential must be one of {tuple(NAMED_POTENTIALS)}, a callable or an "
                                          f"array, got {self.potential!r}")
            needs = NAMED_POTENTIALS[self.potential]
            if needs is not None and needs != dim:
                raise GrainflowInputError(f"potential {self.potential!r} is {needs}D, but lengths "
                                          f"{self.lengths} make a {dim}D box")
        if self.obstacle is not None:
            object.__setattr__(self, "obstacle", self._checked_obstacle(self.obstacle))
        if not isinstance(self.potential, str) and not callable(self.potential):
            # our own read-only copy: editing the caller's array later must not change the config
            values = field_array("potential", self.potential, ndim=(dim,), min_points=1)
            if values.shape != self.grid.shape:
                raise GrainflowInputError(f"potential has shape {values.shape}, not the cell grid's "
                                          f"{self.grid.shape} (lengths {self.lengths}, cell_size {self.cell_size})")
            values = values.copy()
            values.flags.writeable = False
            object.__setattr__(self, "potential", values)
        if self.density is not None:
            want = positive("density", self.density) * self.free_volume
            if abs(want - self.n_particles) > 0.5:
                box = " x ".join(f"{v:g}" for v in self.lengths)
                raise GrainflowInputError(
                    f"inconsistent configuration: density {self.density:g} in a {box} box needs about "
                    f"{round(want)} particles, not n_particles = {self.n_particles}")
        grid = self.grid  # validates cell_size against the box and the diameter
        if min(grid.shape) < 4:
            raise GrainflowInputError(f"need at least 4 cells per axis, got {' x '.join(map(str, grid.shape))}")
        if self.packing_fraction > self.MAX_PACKING[dim]:
            word = "area" if dim == 2 else "volume"
            raise GrainflowInputError(f"{word} fraction {self.packing_fraction:.3f} is too high for random "
                                      f"insertion (> {self.MAX_PACKING[dim]})")

    def _checked_obstacle(self, ob) -> dict:
        if not isinstance(ob, Mapping):
            raise GrainflowInputError(f"obstacle must be a table with centre, radius and rule, got {ob!r}")
        unknown = set(ob) - {"centre", "radius", "rule"}
        if unknown:
            raise GrainflowInputError(f"unknown obstacle keys: {', '.join(sorted(unknown))} "
                                      "(known: centre, radius, rule)")
        centre = ob.get("centre")
        if not isinstance(centre, list | tuple | np.ndarray) or len(centre) != self.dim:
            raise GrainflowInputError(f"obstacle centre must hold {self.dim} coordinates, got {centre!r}")
        centre = [finite(f"obstacle centre[{k}]", float(c)) for k, c in enumerate(centre)]
        for k, (c, length) in enumerate(zip(centre, self.lengths, strict=True)):
            if not 0 <= c < length:
                raise GrainflowInputError(f"obstacle centre[{k}] = {c:g} is outside the box [0, {length:g})")
        radius = positive("obstacle radius", ob.get("radius", float("nan")))
        if 2 * radius + self.diameter >= min(self.lengths):
            raise GrainflowInputError(f"an obstacle of radius {radius:g} does not fit the box (need 2 radius + "
                                      f"diameter < {min(self.lengths):g})")
        rule = ob.get("rule", "bounce_back")
        if rule not in self.OBSTACLE_RULES:
            raise GrainflowInputError(f"obstacle rule must be one of {self.OBSTACLE_RULES}, got {rule!r}")
        return {"centre": centre, "radius": float(radius), "rule": rule}

    @property
    def obstacle_volume(self) -> float:
        """Volume (area in 2D) the obstacle takes from the particles' centres."""
        if self.obstacle is None:
            return 0.0
        r = self.obstacle["radius"]
        return math.pi * r**2 if self.dim == 2 else 4.0 / 3.0 * math.pi * r**3

    @property
    def free_volume(self) -> float:
        """The volume open to the particles' centres: the box minus the obstacle."""
        return self.volume - self.obstacle_volume

    #: densest packing fraction random sequential insertion is asked to reach
    MAX_PACKING = {2: 0.5, 3: 0.3}

    @property
    def dim(self) -> int:
        return len(self.lengths)

    @property
    def volume(self) -> float:
        return float(np.prod(self.lengths))

    @property
    def packing_fraction(self) -> float:
        """Area (2D) or volume (3D) fraction of the particles."""
        per_particle = math.pi * self.diameter**2 / 4 if self.dim == 2 else math.pi * self.diameter**3 / 6
        return self.n_particles * per_particle / self.volume

    @property
    def grid(self) -> CellGrid:
        return CellGrid(*self.lengths, cell_size=self.cell_size, diameter=self.diameter)

    @property
    def number_density(self) -> float:
        return self.n_particles / self.free_volume

    def state_bytes(self) -> int:
        """Bytes of the engine state this configuration needs (what `Simulation.memory()`
        reports once it is built): per cell the list head (4), the potential (8), the open
        block and the totals of D + 2 quantities (8 each) and their block spread (f32);
        per particle the aligned records (2D 64 + 32, 3D 128 + 64) and the event tree
        (12 bytes per node, two nodes per leaf of a power-of-two tree)."""
        q = self.dim + 2
        cells = math.prod(self.grid.shape)
        per_cell = 4 + 8 + 2 * 8 * q + 4 * q
        records = 64 + 32 if self.dim == 2 else 128 + 64
        leaves = 1 << max(self.n_particles - 1, 0).bit_length()
        return cells * per_cell + self.n_particles * records + 2 * leaves * 12

    def cell_values(self) -> np.ndarray:
        """The piecewise-constant potential: W at the cell centres."""
        grid = self.grid
        if self.potential_file is not None:
            from ..io import load_potential
            values, _ = load_potential(self.potential_file)
            return discretise_potential(np.asarray(values, dtype=float), grid)
        if isinstance(self.potential, str):
            if self.potential == "none":
                return np.zeros(grid.shape)
            return discretise_potential(named_potential(self.potential, self.lengths, self.w0), grid)
        return discretise_potential(self.potential, grid)

    @classmethod
    def from_mapping(cls, data: Mapping) -> "MDConfig":
        if not isinstance(data, Mapping):
            raise GrainflowInputError(f"an MD configuration must be a table of keys, got {type(data).__name__}")
        known = {f.name for f in dc_fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise GrainflowInputError(f"unknown MD configuration keys: {', '.join(sorted(unknown))}")
        data = dict(data)
        if "lengths" in data:
            if not isinstance(data["lengths"], list | tuple):
                raise GrainflowInputError(f"lengths must be a list [Lx, Ly] or [Lx, Ly, Lz], got {data['lengths']!r}")
            data["lengths"] = tuple(data["lengths"])
        try:
            return cls(**data)
        except TypeError as exc:
            raise GrainflowInputError(f"bad MD configuration: {exc}") from None

    @classmethod
    def from_toml(cls, path) -> "MDConfig":
        path = Path(path)
        if path.is_dir():
            raise GrainflowInputError(f"configuration file {str(path)!r} is a directory, not a TOML file")
        try:
            with open(path, "rb") as fh:
                return cls.from_mapping(tomllib.load(fh))
        except FileNotFoundError:
            raise GrainflowInputError(f"configuration file {str(path)!r} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise GrainflowInputError(f"{str(path)!r} is not valid TOML: {exc}") from None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["lengths"] = list(self.lengths)
        if not isinstance(self.potential, str):
            d["potential"] = "cell values"  # stored separately (in the checkpoint)
        return d


@dataclass
class RunStats:
    events: int
    wall_seconds: float

    @property
    def events_per_second(self) -> float:
        return self.events / self.wall_seconds if self.wall_seconds > 0 else float("nan")


class Simulation:
    """One realisation: `Simulation(config, seed)`, then `run`, `start_measuring`,
    `run`, `fields()`. Stochastic only through the seeded initial state. The dimension
    is the configuration's (hard disks in 2D, hard spheres in 3D)."""

    CHECKPOINT_MAGIC = "grainflow-md-checkpoint"

    def __init__(self, config: MDConfig, seed: int, *, _engine=None):
        _check_isa_variable()
        if not isinstance(config, MDConfig):
            raise GrainflowInputError("config must be an MDConfig")
        self.config, self.seed = config, seed_value("seed", seed)
        if _engine is None:
            _check_fits_in_memory(config)
            values = np.ascontiguousarray(config.cell_values())
            try:
                ob = config.obstacle or {}
                _engine = _core.MdEngine(values, list(config.lengths), config.cell_size,
                                         config.alpha, config.delta, config.n_particles, config.t_init, self.seed,
                                         config.mass, config.diameter, config.block,
                                         obstacle_centre=ob.get("centre"), obstacle_radius=ob.get("radius"),
                                         obstacle_rule=ob.get("rule", "bounce_back"))
            except _core.EngineError as exc:
                raise engine_error(exc) from None
            except ValueError as exc:
                raise GrainflowInputError(str(exc)) from None
        self._engine = _engine
        self.initial_energy = sum(self._engine.energies())
        self.events = 0
        #: what a command-line run set out to do (equilibrate, duration, seed), saved in
        #: checkpoints so that a resumed run finishes it; None for API use
        self.plan: dict | None = None

    @property
    def dim(self) -> int:
        return self.config.dim

    # --- running -------------------------------------------------------------------
    def run(self, duration: float, progress: bool = True, *, chunks: int = 100,
            checkpoint: str | os.PathLike | None = None, checkpoint_every: float = 600.0) -> RunStats:
        """Advance by `duration` time units (GIL released inside the engine), with a
        progress bar; optionally checkpoint atomically every `checkpoint_every` seconds."""
        duration = positive("duration", duration)
        chunks = integer("chunks", chunks, minimum=1)
        progress = boolean("progress", progress)
        checkpoint_every = nonnegative("checkpoint_every", checkpoint_every)  # 0: after every chunk
        if checkpoint is not None:  # a checkpoint that cannot be written fails now, not after the run
            from ..io import check_output_file
            check_output_file(checkpoint, name="checkpoint")
        chunk = duration / chunks
        t0 = last_ckpt = time.perf_counter()
        events = 0
        from rich.progress import Progress
        with Progress(transient=True, disable=not progress) as bar:
            task = bar.add_task("MD", total=duration)
            done = 0.0
            while done < duration * (1 - 1e-12):
                step = min(chunk, duration - done)
                events += self._advance(step)
                done += step
                bar.advance(task, step)
                if checkpoint is not None and time.perf_counter() - last_ckpt >= checkpoint_every:
                    self.save(checkpoint)
                    last_ckpt = time.perf_counter()
        self.events += events
        return RunStats(events, time.perf_counter() - t0)

    def run_sampled(self, duration: float, interval: float = 1.0, progress: bool = False) -> xr.Dataset:
        """The paper's protocol: sample the instantaneous per-cell particle number,
        momentum and kinetic energy every `interval` (for comparison with the exact
        time integrals of `fields()`), with time series of kinetic and potential energy."""
        duration, interval = positive("duration", duration), positive("interval", interval)
        steps = int(round(duration / interval))
        if steps < 1:
            raise GrainflowInputError("duration must be at least one sampling interval")
        cfg, grid = self.config, self.config.grid
        shape, axes = grid.shape, grid.axes
        cells = int(np.prod(shape))
        h, volume = cfg.cell_size, grid.cell_volume
        sums = np.zeros((len(axes) + 2, cells))
        sq = np.zeros_like(sums)
        t_series, ke_series, pe_series = [], [], []
        from rich.progress import track
        for _ in track(range(steps), disable=not progress, description="sampling"):
            self._advance(interval)
            positions, velocities = self._engine.state()
            index = np.minimum((positions // h).astype(int), np.array(shape) - 1)
            cell = np.ravel_multi_index(index.T, shape)
            ke = 0.5 * cfg.mass * np.sum(velocities**2, axis=1)
            sample = np.stack([np.bincount(cell, minlength=cells)]
                              + [np.bincount(cell, weights=cfg.mass * velocities[:, k], minlength=cells)
                                 for k in range(len(axes))]
                              + [np.bincount(cell, weights=ke, minlength=cells)])
            sums += sample
            sq += sample**2
            kin, pot = self.energies()
            t_series.append(self.time)
            ke_series.append(kin)
            pe_series.append(pot)
        mean = sums / steps
        err = np.sqrt(np.clip(sq / steps - mean**2, 0, None) / max(steps - 1, 1))
        data = {
            "n": (axes, mean[0].reshape(shape) / volume, {"long_name": "sampled number density"}),
            "n_err": (axes, err[0].reshape(shape) / volume,
                      {"long_name": "standard error assuming independent samples (a lower bound)"}),
            **{f"momentum_{a}": (axes, mean[1 + k].reshape(shape) / volume, {}) for k, a in enumerate(axes)},
            "kinetic": (axes, mean[-1].reshape(shape) / volume, {}),
            "kinetic_energy": ("t", np.array(ke_series), {"long_name": "total kinetic energy"}),
            "potential_energy": ("t", np.array(pe_series), {"long_name": "total potential energy"}),
        }
        coords = {a: (a, c, {"units": "sigma"}) for a, c in zip(axes, grid.centres(), strict=True)}
        coords["t"] = ("t", np.array(t_series), {"long_name": "time"})
        return xr.Dataset(data, coords=coords, attrs={"interval": interval, "samples": steps, "seed": self.seed,
                                                       "grainflow_version": __version__})

    def _advance(self, duration: float) -> int:
        """The engine's run, its errors (an inelastic collapse) as grainflow's; Ctrl-C
        arrives as KeyboardInterrupt within 2^16 events, the state left consistent."""
        try:
            return self._engine.run(duration)
        except _core.EngineError as exc:
            raise engine_error(exc) from None

    @property
    def is_measuring(self) -> bool:
        """Whether the exact time integrals are running (after `start_measuring`)."""
        return bool(self._engine.is_measuring)

    @property
    def measured_time(self) -> float:
        """Time measured so far (0 before `start_measuring`)."""
        return float(self._engine.measured_time)

    def start_measuring(self, *, reset: bool = False) -> None:
        """Start the exact time integrals (call after equilibration). A measurement already
        under way is not thrown away silently: pass reset=True to discard it and start again."""
        if self.is_measuring and self.measured_time > 0 and not boolean("reset", reset):
            raise GrainflowInputError(
                f"a measurement of {self.measured_time:.6g} time units is under way: start_measuring() would "
                "discard it; read it first (fields(), measured_totals()) and pass reset=True to start again")
        self._engine.start_measuring()

    # --- observables ---------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._engine.time

    def counts(self) -> dict:
        return dict(self._engine.counts())

    def energies(self) -> tuple[float, float]:
        """(kinetic, potential) energy now."""
        return self._engine.energies()

    def obstacle(self) -> dict | None:
        """The held obstacle (centre, radius, rule) and the time integrals of what it has
        received since t = 0: "contact_impulse" (sum of m (v - v') at its surface),
        "potential_impulse" (the reaction of the potential steps: it sources W), their
        torques about the centre (3 components; in 2D only z), and "hits". None without one."""
        d = self._engine.obstacle()
        if d is None:
            return None
        return {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v) for k, v in d.items()}

    def gas_momentum_integral(self) -> np.ndarray:
        """The measured time integral of the particles' summed velocity, one component per
        axis (exact: the sum over cells of the per-cell momentum integrals, per unit mass)."""
        m = self._engine.measured_totals()  # summed in the engine: no per-cell arrays
        return np.array([float(m[f"p{a}"]) for a in self.config.grid.axes])

    def has_overlap(self) -> bool:
        """True if any two particles overlap (a broken state; checked by the tests)."""
        return bool(self._engine.has_overlap())

    def momentum(self) -> np.ndarray:
        """Total momentum now (one component per axis)."""
        return np.asarray(self._engine.momentum())

    def energy_drift(self) -> float:
        """Relative change of kinetic + potential energy since the start (0 for alpha = 1, Delta = 0)."""
        e = sum(self.energies())
        return (e - self.initial_energy) / abs(self.initial_energy) if self.initial_energy else float("nan")

    def state(self) -> dict:
        """Positions and velocities now: x, y[, z], vx, vy[, vz] (one array per component)."""
        positions, velocities = self._engine.state()
        axes = self.config.grid.axes
        return {**{a: positions[:, k] for k, a in enumerate(axes)},
                **{f"v{a}": velocities[:, k] for k, a in enumerate(axes)}}

    def measured(self) -> dict:
        """The engine's raw exact time integrals up to now (flat per-cell arrays and scalars)."""
        return dict(self._engine.measured())

    def memory(self) -> dict:
        """Heap bytes of the engine's state: `cells`, `particles`, `cell_bytes` (list heads,
        potential, open block, totals, block spread), `particle_bytes` (records, event tree)
        and `total_bytes`. A 2D cell costs 92 bytes, a 3D one 112."""
        m = dict(self._engine.memory())
        m["total_bytes"] = m["cell_bytes"] + m["particle_bytes"]
        return m

    def measured_totals(self) -> dict:
        """The exact time integrals summed over the cells (count, p<axis>, kinetic) with
        time, blocks, v2 and v4: `measured()` summed, without its per-cell arrays."""
        return dict(self._engine.measured_totals())

    def velocity_moments(self) -> dict:
        """Time-averaged temperature T = m <v^2>/D and kurtosis
        a2 = D <v^4>/((D + 2) <v^2>^2) - 1 (first Sonine coefficient)."""
        m = self._engine.measured_totals()  # scalars only: cheap for any box
        if m["time"] <= 0:
            raise GrainflowInputError("nothing measured yet: call start_measuring() and run()")
        n, D = self.config.n_particles, self.dim
        v2, v4 = m["v2"] / (n * m["time"]), m["v4"] / (n * m["time"])
        return {"temperature": self.config.mass * v2 / D, "a2": D * v4 / ((D + 2) * v2 * v2) - 1,
                "time": m["time"]}

    def fields(self) -> xr.Dataset:
        """Time-averaged per-cell fields n, ux, uy[, uz], T with standard errors from the
        spread of block means, plus the raw accumulators (exact time integrals)."""
        m = self._engine.measured()
        if m["time"] <= 0:
            raise GrainflowInputError("nothing measured yet: call start_measuring() and run()")
        cfg, grid = self.config, self.config.grid
        shape, volume, axes, D = grid.shape, grid.cell_volume, grid.axes, grid.dim
        get = lambda k: np.asarray(m[k]).reshape(shape)  # noqa: E731
        T_meas = m["time"]
        count, ke = get("count"), get("kinetic")
        momenta = [get(f"p{a}") for a in axes]
        with np.errstate(invalid="ignore", divide="ignore"):
            n = count / (T_meas * volume)
            u = [p / count for p in momenta]
            # (2/D) (<KE>/N - m u^2/2)
            T = 2 / D * (ke / count - 0.5 * cfg.mass * sum(c**2 for c in u))
        nb = m["blocks"]

        def sem(name, scale):
            if nb < 2:
                return np.full(shape, np.nan)
            s, q = get(f"block_sum_{name}") / nb, get(f"block_sq_{name}") / nb
            return np.sqrt(np.clip(q - s * s, 0, None) / (nb - 1)) * scale

        n_err = sem("count", 1 / volume)
        unit = "sigma^-2" if D == 2 else "sigma^-3"
        data = {
            "n": (axes, n, {"long_name": "number density", "units": unit}),
            "n_err": (axes, n_err, {"long_name": "standard error of n (block means)"}),
        }
        with np.errstate(invalid="ignore", divide="ignore"):
            for a, c in zip(axes, u, strict=True):
                data[f"u{a}"] = (axes, c, {"long_name": f"flow velocity {a}"})
                data[f"u{a}_err"] = (axes, sem(f"p{a}", 1 / volume) / n, {})
        data["T"] = (axes, T, {"long_name": "granular temperature"})
        data["count_integral"] = (axes, count, {"long_name": "time integral of the number of particles in the cell"})
        for a, p in zip(axes, momenta, strict=True):
            data[f"p{a}_integral"] = (axes, p, {})
        data["kinetic_integral"] = (axes, ke, {})
        data["W"] = (axes, self.cell_values(), {"long_name": "cell potential"})
        attrs = {"grainflow_version": __version__, "seed": self.seed, "measured_time": T_meas, "blocks": nb,
                 "time": self.time, "events": self.events, "dim": D,
                 # the configuration as one JSON attribute (read it with `dataset_config`); the
                 # flat config_* copies stay for files read by earlier versions
                 "config": json.dumps(cfg.to_dict()),
                 **{f"config_{k}": v for k, v in cfg.to_dict().items()}}
        attrs.update({f"events_{k}": v for k, v in self.counts().items()})
        attrs.update(self.velocity_moments())
        coords = {a: (a, c, {"units": "sigma", "long_name": f"cell centre {a}"})
                  for a, c in zip(axes, grid.centres(), strict=True)}
        return xr.Dataset(data, coords=coords, attrs={k: (json.dumps(v) if isinstance(v, list) else v)
                                                     for k, v in attrs.items() if v is not None})

    def cell_values(self) -> np.ndarray:
        """The cell potential the engine runs with (read back from it, so it is what was
        used even for a custom potential restored from a checkpoint)."""
        return np.asarray(self._engine.cell_values())

    # --- checkpoints -----------------------------------------------------------------
    def save(self, path) -> Path:
        """Atomic checkpoint (temp file + rename): JSON header line + exact engine state."""
        cfg = self.config.to_dict()
        body = bytes(self._engine.to_bytes())
        header = {"magic": self.CHECKPOINT_MAGIC, "grainflow_version": __version__,
                  "format": int(_core.CHECKPOINT_FORMAT), "dim": self.dim, "seed": self.seed, "config": cfg,
                  "events": self.events, "initial_energy": self.initial_energy,
                  "body_bytes": len(body), "body_sha256": hashlib.sha256(body).hexdigest(),
                  "plan": self.plan}
        return atomic_write_bytes(path, json.dumps(header).encode() + b"\n" + body)

    @classmethod
    def load(cls, path) -> "Simulation":
        path = Path(path)
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            raise GrainflowInputError(f"checkpoint {str(path)!r} does not exist") from None
        except IsADirectoryError:
            raise GrainflowInputError(f"checkpoint {str(path)!r} is a directory") from None
        head, _, body = raw.partition(b"\n")
        try:
            header = json.loads(head)
        except ValueError:
            raise ForeignCheckpointError(f"{str(path)!r} is not a grainflow MD checkpoint", str(path)) from None
        if not isinstance(header, dict) or header.get("magic") != cls.CHECKPOINT_MAGIC:
            raise ForeignCheckpointError(f"{str(path)!r} is not a grainflow MD checkpoint", str(path))
        if header.get("format") not in list(_core.READABLE_CHECKPOINT_FORMATS):
            raise CheckpointVersionError(
                f"checkpoint {str(path)!r} has format {header.get('format')} (grainflow "
                f"{header.get('grainflow_version')}); this build reads formats "
                f"{', '.join(map(str, _core.READABLE_CHECKPOINT_FORMATS))}", str(path))
        where = f"checkpoint {str(path)!r}"
        try:
            engine = _core.MdEngine.from_bytes(body)
        except _core.EngineError as exc:
            raise engine_error(exc, path=str(path)) from None
        try:
            cfg = dict(header["config"])
        except (KeyError, TypeError, ValueError):
            raise CorruptCheckpointError(f"{where}: its header has no configuration", str(path)) from None
        if cfg.get("potential") == "cell values":
            # the exact cell values live in the engine state: read them back
            cfg["potential"] = np.asarray(engine.cell_values())
        config = MDConfig.from_mapping(cfg)
        if config.dim != engine.dim:
            raise CheckpointDimensionError(f"checkpoint {str(path)!r}: its header describes a {config.dim}D box, "
                                         f"its state a {engine.dim}D one", str(path))
        _check_header_against_engine(config, engine, where, str(path))
        # last, the checksum: a damaged state that still decodes is caught here (the
        # engine's own checks above name the more specific faults first)
        if "body_sha256" in header:  # written since the checksum was introduced: verify it
            if len(body) != header.get("body_bytes"):
                raise TruncatedCheckpointError(f"{where}: {len(body)} bytes of state, its header says "
                                               f"{header.get('body_bytes')} (a truncated or extended copy)", str(path))
            if hashlib.sha256(body).hexdigest() != header["body_sha256"]:
                raise CorruptCheckpointError(f"{where}: the state does not match its SHA-256 checksum (the file "
                                             "was damaged or edited after it was written)", str(path))
        seed = header.get("seed")
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise CorruptCheckpointError(f"{where}: its header has no valid seed ({seed!r})", str(path))
        sim = cls(config, seed, _engine=engine)
        sim.events = header.get("events", 0)
        sim.initial_energy = header.get("initial_energy", sim.initial_energy)
        sim.plan = header.get("plan")
        return sim

    def engine_bytes(self) -> bytes:
        """The exact engine state (for comparisons)."""
        return bytes(self._engine.to_bytes())


def _check_fits_in_memory(config: MDConfig) -> None:
    """Refuse, before allocating anything, a box whose state (plus the potential array it
    is built from) exceeds this machine's physical memory: it would end in the kernel's
    out-of-memory kill, not in an error."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # no such query here: nothing to check
        return
    cells = math.prod(config.grid.shape)
    need = config.state_bytes() + 8 * cells
    if need > total:
        raise GrainflowInputError(
            f"an MD box of {cells:.3g} cells (lengths {list(config.lengths)}, cell_size {config.cell_size}) and "
            f"{config.n_particles} particles needs {need / 1e9:.1f} GB of memory, more than this machine's "
            f"{total / 1e9:.1f} GB: use a smaller box or larger cells")


def _check_header_against_engine(config: "MDConfig", engine, where: str, path: str) -> None:
    """The header's configuration must describe the state it came with: particle count,
    box, cell size and the model's parameters (an edited header is refused, not believed)."""
    setup = engine.setup()
    pairs: list[tuple[str, Any, Any]] = [("n_particles", config.n_particles, engine.n),
                                         ("dimension", config.dim, engine.dim)]
    pairs += [(f"lengths[{k}]", a, b) for k, (a, b) in enumerate(zip(config.lengths, setup["lengths"], strict=False))]
    pairs += [(key, getattr(config, key), setup[key]) for key in ("cell_size", "alpha", "delta", "mass", "diameter",
                                                                   "block")]
    for name, in_header, in_state in pairs:
        if in_header != in_state and not (isinstance(in_header, float) and math.isclose(in_header, in_state,
                                                                                        rel_tol=1e-12)):
            raise CorruptCheckpointError(f"{where}: its header says {name} = {in_header}, its state "
                                         f"{in_state} (an edited or mismatched header)", path)


def dataset_config(ds) -> dict:
    """The MDConfig dictionary a measured Dataset (`Simulation.fields`, `ensemble_fields`)
    was made with: its "config" JSON attribute, or, in files written before that existed,
    the flat config_* attributes (lists as JSON text or as arrays)."""
    text = ds.attrs.get("config")
    if isinstance(text, str):
        return json.loads(text)
    out = {}
    for key, value in ds.attrs.items():
        if key.startswith("config_"):
            if isinstance(value, str) and value[:1] == "[":
                value = json.loads(value)
            elif isinstance(value, np.ndarray):
                value = value.tolist()
            out[key[len("config_"):]] = value
    return out
