"""Event-driven MD of the paper's gas (Supplemental Material, "Molecular Dynamics
Simulations") driven from Python: a validated configuration, the Rust engine
(`grainflow._core.MdEngine`), exact per-cell time averages, checkpoints.

Units: m = sigma = 1 and T_init = 1 by default (shared/design/conventions.md).
"""

from __future__ import annotations

import json
import math
import os
import time
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields as dc_fields
from pathlib import Path

import numpy as np
import xarray as xr

from .. import __version__, _core
from ..errors import CheckpointVersionError, ForeignCheckpointError, GrainflowInputError, engine_error
from ..io import atomic_write_bytes
from ..validation import finite, positive
from .cells import CellGrid, discretise_potential

NAMED_POTENTIALS = ("two-mode", "none")


@dataclass(frozen=True)
class MDConfig:
    """Parameters of one simulation (the TOML keys are these field names).

    potential: "two-mode" (W = -w0 [cos(2 pi x/Lx) + cos(2 pi y/Ly)], Eq. Wpart),
    "none", a callable W(x, y) sampled at the cell centres, or an (nx, ny) array
    of cell values; `potential_file` (.npy or .nc) overrides it.
    """

    n_particles: int
    lengths: tuple[float, float]
    alpha: float = 0.85
    delta: float = 0.1643
    potential: object = "two-mode"
    w0: float = 2.0
    potential_file: str | None = None
    cell_size: float = 1.0
    t_init: float = 1.0
    mass: float = 1.0
    diameter: float = 1.0
    block: float = 100.0
    #: optional: the intended number density, checked against n_particles / (Lx Ly)
    density: float | None = None

    def __post_init__(self):
        if not isinstance(self.n_particles, int | np.integer) or self.n_particles < 1:
            raise GrainflowInputError(f"n_particles must be a positive integer, got {self.n_particles!r}")
        if len(self.lengths) != 2:
            raise GrainflowInputError(f"lengths must be (Lx, Ly), got {self.lengths!r}")
        object.__setattr__(self, "lengths", tuple(positive(f"lengths[{i}]", v) for i, v in enumerate(self.lengths)))
        alpha = finite("alpha", self.alpha)
        if not 0 < alpha <= 1:
            raise GrainflowInputError(f"alpha must lie in (0, 1], got {alpha}")
        if finite("delta", self.delta) < 0:
            raise GrainflowInputError(f"delta must be >= 0, got {self.delta}")
        for name in ("cell_size", "t_init", "mass", "diameter", "block"):
            positive(name, getattr(self, name))
        finite("w0", self.w0)
        if isinstance(self.potential, str) and self.potential not in NAMED_POTENTIALS:
            raise GrainflowInputError(f"potential must be one of {NAMED_POTENTIALS}, a callable or an array, "
                                      f"got {self.potential!r}")
        if self.density is not None:
            want = positive("density", self.density) * self.lengths[0] * self.lengths[1]
            if abs(want - self.n_particles) > 0.5:
                raise GrainflowInputError(
                    f"inconsistent configuration: density {self.density:g} in a {self.lengths[0]:g} x "
                    f"{self.lengths[1]:g} box needs about {round(want)} particles, not n_particles = "
                    f"{self.n_particles}")
        grid = self.grid  # validates cell_size against the box and the diameter
        nx, ny = grid.shape
        if nx < 4 or ny < 4:
            raise GrainflowInputError(f"need at least 4 cells per axis, got {nx} x {ny}")
        phi = self.n_particles * math.pi * self.diameter**2 / 4 / (self.lengths[0] * self.lengths[1])
        if phi > 0.5:
            raise GrainflowInputError(f"area fraction {phi:.3f} is too high for random insertion (> 0.5)")

    @property
    def grid(self) -> CellGrid:
        return CellGrid(self.lengths[0], self.lengths[1], self.cell_size, self.diameter)

    @property
    def number_density(self) -> float:
        return self.n_particles / (self.lengths[0] * self.lengths[1])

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
            Lx, Ly = self.lengths
            return discretise_potential(
                lambda x, y: -self.w0 * (np.cos(2 * np.pi * x / Lx) + np.cos(2 * np.pi * y / Ly)), grid)
        return discretise_potential(self.potential, grid)

    @classmethod
    def from_mapping(cls, data: Mapping) -> "MDConfig":
        known = {f.name for f in dc_fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise GrainflowInputError(f"unknown MD configuration keys: {', '.join(sorted(unknown))}")
        data = dict(data)
        if "lengths" in data:
            data["lengths"] = tuple(data["lengths"])
        try:
            return cls(**data)
        except TypeError as exc:
            raise GrainflowInputError(f"bad MD configuration: {exc}") from None

    @classmethod
    def from_toml(cls, path) -> "MDConfig":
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
    `run`, `fields()`. Stochastic only through the seeded initial state."""

    CHECKPOINT_MAGIC = "grainflow-md-checkpoint"

    def __init__(self, config: MDConfig, seed: int, *, _engine=None):
        if not isinstance(config, MDConfig):
            raise GrainflowInputError("config must be an MDConfig")
        if not isinstance(seed, int | np.integer) or seed < 0:
            raise GrainflowInputError(f"seed must be a non-negative integer, got {seed!r}")
        self.config, self.seed = config, int(seed)
        if _engine is None:
            values = np.ascontiguousarray(config.cell_values())
            try:
                _engine = _core.MdEngine(values, config.lengths[0], config.lengths[1], config.cell_size,
                                         config.alpha, config.delta, config.n_particles, config.t_init, self.seed,
                                         config.mass, config.diameter, config.block)
            except _core.EngineError as exc:
                raise engine_error(exc) from None
            except ValueError as exc:
                raise GrainflowInputError(str(exc)) from None
        self._engine = _engine
        self.initial_energy = sum(self._engine.energies())
        self.events = 0

    # --- running -------------------------------------------------------------------
    def run(self, duration: float, progress: bool = True, *, chunks: int = 100,
            checkpoint: str | os.PathLike | None = None, checkpoint_every: float = 600.0) -> RunStats:
        """Advance by `duration` time units (GIL released inside the engine), with a
        progress bar; optionally checkpoint atomically every `checkpoint_every` seconds."""
        duration = positive("duration", duration)
        chunk = duration / chunks
        t0 = last_ckpt = time.perf_counter()
        events = 0
        from rich.progress import Progress
        with Progress(transient=True, disable=not progress) as bar:
            task = bar.add_task("MD", total=duration)
            done = 0.0
            while done < duration * (1 - 1e-12):
                step = min(chunk, duration - done)
                events += self._engine.run(step)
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
        nx, ny = grid.shape
        h = cfg.cell_size
        sums = np.zeros((4, nx * ny))
        sq = np.zeros((4, nx * ny))
        t_series, ke_series, pe_series = [], [], []
        from rich.progress import track
        for _ in track(range(steps), disable=not progress, description="sampling"):
            self._engine.run(interval)
            st = self.state()
            cell = (np.minimum((st["x"] // h).astype(int), nx - 1) * ny
                    + np.minimum((st["y"] // h).astype(int), ny - 1))
            ke = 0.5 * cfg.mass * (st["vx"] ** 2 + st["vy"] ** 2)
            sample = np.stack([np.bincount(cell, minlength=nx * ny),
                               np.bincount(cell, weights=cfg.mass * st["vx"], minlength=nx * ny),
                               np.bincount(cell, weights=cfg.mass * st["vy"], minlength=nx * ny),
                               np.bincount(cell, weights=ke, minlength=nx * ny)])
            sums += sample
            sq += sample**2
            kin, pot = self.energies()
            t_series.append(self.time)
            ke_series.append(kin)
            pe_series.append(pot)
        mean = sums / steps
        err = np.sqrt(np.clip(sq / steps - mean**2, 0, None) / max(steps - 1, 1))
        xc, yc = grid.centres()
        dims = ("x", "y")
        shape = (nx, ny)
        data = {
            "n": (dims, mean[0].reshape(shape) / h**2, {"long_name": "sampled number density"}),
            "n_err": (dims, err[0].reshape(shape) / h**2,
                      {"long_name": "standard error assuming independent samples (a lower bound)"}),
            "momentum_x": (dims, mean[1].reshape(shape) / h**2, {}),
            "momentum_y": (dims, mean[2].reshape(shape) / h**2, {}),
            "kinetic": (dims, mean[3].reshape(shape) / h**2, {}),
            "kinetic_energy": ("t", np.array(ke_series), {"long_name": "total kinetic energy"}),
            "potential_energy": ("t", np.array(pe_series), {"long_name": "total potential energy"}),
        }
        coords = {"x": ("x", xc, {"units": "sigma"}), "y": ("y", yc, {"units": "sigma"}),
                  "t": ("t", np.array(t_series), {"long_name": "time"})}
        return xr.Dataset(data, coords=coords, attrs={"interval": interval, "samples": steps, "seed": self.seed,
                                                       "grainflow_version": __version__})

    def start_measuring(self) -> None:
        """Start the exact time integrals (call after equilibration)."""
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

    def energy_drift(self) -> float:
        """Relative change of kinetic + potential energy since the start (0 for alpha = 1, Delta = 0)."""
        e = sum(self.energies())
        return (e - self.initial_energy) / abs(self.initial_energy) if self.initial_energy else float("nan")

    def state(self) -> dict:
        x, y, vx, vy = self._engine.state()
        return {"x": x, "y": y, "vx": vx, "vy": vy}

    def velocity_moments(self) -> dict:
        """Time-averaged temperature T = m <v^2>/D and kurtosis a2 = <v^4>/(2 <v^2>^2) - 1 (D = 2)."""
        m = self._engine.measured()
        if m["time"] <= 0:
            raise GrainflowInputError("nothing measured yet: call start_measuring() and run()")
        n = self.config.n_particles
        v2, v4 = m["v2"] / (n * m["time"]), m["v4"] / (n * m["time"])
        return {"temperature": self.config.mass * v2 / 2, "a2": v4 / (2 * v2 * v2) - 1, "time": m["time"]}

    def fields(self) -> xr.Dataset:
        """Time-averaged per-cell fields n, ux, uy, T with standard errors from the
        spread of block means, plus the raw accumulators (exact time integrals)."""
        m = self._engine.measured()
        if m["time"] <= 0:
            raise GrainflowInputError("nothing measured yet: call start_measuring() and run()")
        cfg, grid = self.config, self.config.grid
        shape, area = grid.shape, cfg.cell_size**2
        get = lambda k: np.asarray(m[k]).reshape(shape)  # noqa: E731
        T_meas = m["time"]
        count, px, py, ke = get("count"), get("px"), get("py"), get("kinetic")
        with np.errstate(invalid="ignore", divide="ignore"):
            n = count / (T_meas * area)
            ux, uy = px / count, py / count
            T = ke / count - 0.5 * cfg.mass * (ux**2 + uy**2)  # (2/D) <KE>/N - m u^2/2 with D = 2
        nb = m["blocks"]

        def sem(name, scale):
            if nb < 2:
                return np.full(shape, np.nan)
            s, q = get(f"block_sum_{name}") / nb, get(f"block_sq_{name}") / nb
            return np.sqrt(np.clip(q - s * s, 0, None) / (nb - 1)) * scale

        n_err = sem("count", 1 / area)
        with np.errstate(invalid="ignore", divide="ignore"):
            ux_err = sem("px", 1 / area) / n / 1.0
            uy_err = sem("py", 1 / area) / n
        xc, yc = grid.centres()
        dims = ("x", "y")
        data = {
            "n": (dims, n, {"long_name": "number density", "units": "sigma^-2"}),
            "n_err": (dims, n_err, {"long_name": "standard error of n (block means)"}),
            "ux": (dims, ux, {"long_name": "flow velocity x"}), "ux_err": (dims, ux_err, {}),
            "uy": (dims, uy, {"long_name": "flow velocity y"}), "uy_err": (dims, uy_err, {}),
            "T": (dims, T, {"long_name": "granular temperature"}),
            "count_integral": (dims, count, {"long_name": "time integral of the number of disks in the cell"}),
            "px_integral": (dims, px, {}), "py_integral": (dims, py, {}), "kinetic_integral": (dims, ke, {}),
            "W": (dims, cfg.cell_values(), {"long_name": "cell potential"}),
        }
        attrs = {"grainflow_version": __version__, "seed": self.seed, "measured_time": T_meas, "blocks": nb,
                 "time": self.time, "events": self.events, **{f"config_{k}": v for k, v in cfg.to_dict().items()}}
        attrs.update({f"events_{k}": v for k, v in self.counts().items()})
        attrs.update(self.velocity_moments())
        coords = {"x": ("x", xc, {"units": "sigma", "long_name": "cell centre x"}),
                  "y": ("y", yc, {"units": "sigma", "long_name": "cell centre y"})}
        return xr.Dataset(data, coords=coords, attrs={k: (json.dumps(v) if isinstance(v, list) else v)
                                                     for k, v in attrs.items() if v is not None})

    # --- checkpoints -----------------------------------------------------------------
    def save(self, path) -> Path:
        """Atomic checkpoint (temp file + rename): JSON header line + exact engine state."""
        cfg = self.config.to_dict()
        header = {"magic": self.CHECKPOINT_MAGIC, "grainflow_version": __version__,
                  "format": int(_core.CHECKPOINT_FORMAT), "seed": self.seed, "config": cfg,
                  "events": self.events, "initial_energy": self.initial_energy}
        blob = json.dumps(header).encode() + b"\n" + self._engine.to_bytes()
        return atomic_write_bytes(path, blob)

    @classmethod
    def load(cls, path) -> "Simulation":
        path = Path(path)
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            raise GrainflowInputError(f"checkpoint {str(path)!r} does not exist") from None
        head, _, body = raw.partition(b"\n")
        try:
            header = json.loads(head)
        except ValueError:
            raise ForeignCheckpointError(f"{str(path)!r} is not a grainflow MD checkpoint", str(path)) from None
        if not isinstance(header, dict) or header.get("magic") != cls.CHECKPOINT_MAGIC:
            raise ForeignCheckpointError(f"{str(path)!r} is not a grainflow MD checkpoint", str(path))
        if header.get("format") != int(_core.CHECKPOINT_FORMAT):
            raise CheckpointVersionError(
                f"checkpoint {str(path)!r} has format {header.get('format')} (grainflow "
                f"{header.get('grainflow_version')}); this build reads format {_core.CHECKPOINT_FORMAT}", str(path))
        try:
            engine = _core.MdEngine.from_bytes(body)
        except _core.EngineError as exc:
            raise engine_error(exc, path=str(path)) from None
        cfg = dict(header["config"])
        if cfg.get("potential") == "cell values":
            cfg["potential"] = "none"  # the exact cell values live in the engine state
            config = MDConfig.from_mapping(cfg)
        else:
            config = MDConfig.from_mapping(cfg)
        sim = cls(config, header["seed"], _engine=engine)
        sim.events = header.get("events", 0)
        sim.initial_energy = header.get("initial_energy", sim.initial_energy)
        return sim

    def engine_bytes(self) -> bytes:
        """The exact engine state (for comparisons)."""
        return bytes(self._engine.to_bytes())
