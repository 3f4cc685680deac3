"""Event-driven MD of the paper's gas (Supplemental Material, "Molecular Dynamics
Simulations") driven from Python: a validated configuration, the Rust engine
(`grainflow._core.MdEngine`), exact per-cell time averages, checkpoints.

Units: m = sigma = 1 and T_init = 1 by default (docs/conventions.md).
"""

from __future__ import annotations

import json
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from .. import __version__, _core
from ..errors import (
    GrainflowInputError,
    GrainflowWarning,
    engine_error,
)
from ..validation import boolean, finite, integer, nonnegative, path_of, positive, seed_value
from .checkpoint import CHECKPOINT_MAGIC, read_checkpoint, write_checkpoint
from .config import MDConfig, _check_fits_in_memory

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

    CHECKPOINT_MAGIC = CHECKPOINT_MAGIC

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
                                         obstacle_rule=ob.get("rule", "bounce_back"),
                                         obstacle_temperature=float(ob.get("temperature", 0.0)))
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

    def start_measuring(self, *, reset: bool = False, transfer: bool = False) -> None:
        """Start the exact time integrals (call after equilibration). A measurement already
        under way is not thrown away silently: pass reset=True to discard it and start again.
        transfer=True also sums, at every collision, the collisional transfer of momentum and
        energy along x per slab of cells (`measured()`'s transfer_stress_<axis>, transfer_heat_x:
        the line-of-centres sums of `experiments.fluxes`); off by default, it costs nothing then."""
        if self.is_measuring and self.measured_time > 0 and not boolean("reset", reset):
            raise GrainflowInputError(
                f"a measurement of {self.measured_time:.6g} time units is under way: start_measuring() would "
                "discard it; read it first (fields(), measured_totals()) and pass reset=True to start again")
        self._engine.start_measuring()
        self._engine.measure_transfer(boolean("transfer", transfer))
        wall_layer = (self.config.obstacle or {}).get("wall_layer")
        if wall_layer is not None:  # the configuration asks for it: from zero sums now
            self.measure_wall_layer(wall_layer["radii"], wall_layer["n_theta"])

    def measure_wall_layer(self, radii, n_theta: int = 18) -> None:
        """Sum the gas layer around the obstacle while measuring, from zero sums now: control
        spheres of `radii` (increasing, beyond the obstacle's surface, within half the box less
        half a cell's diagonal) and `n_theta` polar bins about the last axis. What is summed:
        `wall_layer()`; `experiments.phoresis.wall_layer` turns it into fields and the force
        balance."""
        radii = [finite(f"radii[{k}]", r) for k, r in enumerate(np.atleast_1d(np.asarray(radii, dtype=float)))]
        n_theta = integer("n_theta", n_theta, minimum=1)
        try:
            self._engine.measure_wall_layer(radii, n_theta)
        except _core.EngineError as exc:
            raise engine_error(exc) from None

    def wall_layer(self) -> dict | None:
        """The wall layer's sums so far (`grainflow_md::WallLayer`), or None when it is not
        measured: "radii", "n_theta", "radius", "centre" and the arrays "wall" (theta, 5: the
        contact impulse on the obstacle along e_r, e_theta and the axis, the energy given it,
        hits), "reaction" (radial bin, D: the potential steps' reaction on it), "kinetic_flux"
        (sphere, theta, 5: momentum along e_r, e_theta, the axis, kinetic energy and net crossings
        outward), "collisional_flux" (sphere, theta, 4: momentum along e_r, e_theta, the axis,
        exchanged energy outward) and "moments" (radial bin, theta, 15: the kinetic time integrals
        and the collisional virial sums, `WallLayer`'s docstring)."""
        d = self._engine.wall_layer()
        if d is None:
            return None
        s, t, dim = len(d["radii"]), int(d["n_theta"]), self.dim
        return {"radii": np.asarray(d["radii"], dtype=float), "n_theta": t, "radius": float(d["radius"]),
                "centre": np.asarray(d["centre"], dtype=float),
                "wall": np.asarray(d["wall"]).reshape(t, 5),
                "reaction": np.asarray(d["reaction"]).reshape(s + 1, dim),
                "kinetic_flux": np.asarray(d["kinetic_flux"]).reshape(s, t, 5),
                "collisional_flux": np.asarray(d["collisional_flux"]).reshape(s, t, 4),
                "moments": np.asarray(d["moments"]).reshape(s, t, 15)}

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

    # --- checkpoints (`md.checkpoint`) -------------------------------------------------
    def save(self, path) -> Path:
        """Atomic checkpoint (temp file + rename): JSON header line + exact engine state. A path
        that cannot be written (a folder, under a file, a read-only place) is refused by name."""
        from ..io import check_output_file
        path = check_output_file(path_of("path", path), name="checkpoint")
        return write_checkpoint(path, bytes(self._engine.to_bytes()), dim=self.dim, seed=self.seed,
                                config=self.config.to_dict(), events=self.events,
                                initial_energy=self.initial_energy, plan=self.plan)

    @classmethod
    def load(cls, path) -> "Simulation":
        """The simulation of a checkpoint, every check passed (`md.checkpoint.read_checkpoint`)."""
        saved = read_checkpoint(path)
        sim = cls(saved.config, saved.seed, _engine=saved.engine)
        sim.events = saved.header.get("events", 0)
        sim.initial_energy = saved.header.get("initial_energy", sim.initial_energy)
        sim.plan = saved.header.get("plan")
        return sim

    def engine_bytes(self) -> bytes:
        """The exact engine state (for comparisons)."""
        return bytes(self._engine.to_bytes())


