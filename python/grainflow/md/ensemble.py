"""Independent realisations of one MD configuration, on all local cores or a Dask cluster.

`run_ensemble(config, realisations, seed=..., equilibrate=..., duration=..., store=...)`
runs realisation k with the engine seed drawn from `SeedSequence(seed).spawn(...)[k]`,
so realisation k is the same whatever the executor, the order of completion or how
often the ensemble was extended. Each finished realisation is written to the store at
once (`realization_00007.nc`, atomically) and recorded in `manifest.json` (also
atomic): a crash or Ctrl-C loses at most the realisations in flight, rerunning the same
call skips finished work, and a larger `realisations` (or `add=`) extends the ensemble.
The store refuses to mix parameters: it names the one that differs.

The worker returns the dataset to the caller, which writes it: a Dask cluster needs no
shared file system.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import hashlib
import json
import math
import multiprocessing
import os
import signal
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .. import __version__
from ..errors import GrainflowInputError, GrainflowWarning
from ..io import write_json, write_netcdf
from ..validation import boolean, callback, integer, nonnegative, path_of, positive, seed_value
from .simulation import MDConfig, Simulation

MANIFEST = "manifest.json"
STORE_FORMAT = 1


def realisation_seed(master_seed: int, index: int) -> int:
    """Engine seed of realisation `index`: child `index` of `SeedSequence(master_seed)`
    (identical to `SeedSequence(master_seed).spawn(index + 1)[index]`)."""
    master_seed = seed_value("seed", master_seed)
    ss = np.random.SeedSequence(int(master_seed), spawn_key=(int(index),))
    return int(ss.generate_state(1, dtype=np.uint64)[0])


def portable_config(config: MDConfig) -> MDConfig:
    """The same configuration with the potential as explicit cell values, so that it
    pickles (no lambdas) and needs no file on a remote worker."""
    if isinstance(config.potential, str) and config.potential_file is None:
        return config
    return dataclasses.replace(config, potential=np.asarray(config.cell_values(), dtype=float), potential_file=None)


def _identity(config: MDConfig, seed: int, equilibrate: float, duration: float) -> dict:
    """What makes two realisations of one ensemble: everything but the index."""
    cfg = config.to_dict()
    cfg["potential_sha256"] = hashlib.sha256(np.ascontiguousarray(config.cell_values(), dtype=float)
                                             .tobytes()).hexdigest()
    cfg.pop("potential_file", None)  # the values (hashed) are what matter, not where they came from
    return {"config": cfg, "seed": int(seed), "equilibrate": float(equilibrate), "duration": float(duration)}


def run_realisation(config: MDConfig, seed: int, equilibrate: float, duration: float, index: int = 0) -> xr.Dataset:
    """One realisation (the worker task): equilibrate, measure for `duration`, return
    `Simulation.fields()` with the run's statistics in the attributes."""
    t0 = time.perf_counter()
    sim = Simulation(config, seed)
    if equilibrate > 0:
        sim.run(equilibrate, progress=False)
    sim.start_measuring()
    if config.obstacle is None:
        ds = _measure_in_blocks(sim, duration)
    else:
        ds = _measure_around_obstacle(sim, duration)
    wall = time.perf_counter() - t0
    ds.attrs.update(realization=int(index), wall_seconds=wall, equilibrate=float(equilibrate),
                    duration=float(duration), events_per_second=sim.events / wall if wall > 0 else float("nan"),
                    energy_drift=sim.energy_drift())
    return ds


#: Fourier modes |m_x|, |m_y|[, |m_z|] <= BLOCK_MODES of each block's fields are kept (the
#: two-mode flow shape is m = +-1 and its density weight |s|^2 reaches m = +-2)
BLOCK_MODES = 2
#: at most this many blocks per realisation are read out (each is one pass over the cells)
MAX_FIELD_BLOCKS = 40
BLOCK_FIELDS = ("n", "j", "e")  # n, the momentum density components, the kinetic-energy density


def block_count(duration: float, block: float) -> int:
    """Blocks of one realisation: the configuration's block length, at most MAX_FIELD_BLOCKS."""
    return max(1, min(MAX_FIELD_BLOCKS, int(round(duration / block))))


def _measure_in_blocks(sim: Simulation, duration: float) -> xr.Dataset:
    """Measure for `duration` as `block_count` consecutive blocks (one run, split: bit for
    bit the trajectory and the integrals of an unsplit run) and keep, per block, the low
    Fourier modes of its own fields n, j, e (exact: differences of the time integrals over
    the block / (block time x cell volume)). The blocks let an estimator's error use the
    noise inside each realisation as well as between realisations (`estimators.block_errors`)."""
    cfg = sim.config
    grid = cfg.grid
    axes, shape, volume = grid.axes, grid.shape, grid.cell_volume
    D = len(axes)
    n_blocks = block_count(duration, cfg.block)
    span = duration / n_blocks
    keys = ["count", *(f"p{a}" for a in axes), "kinetic"]
    K = BLOCK_MODES
    index = np.ix_(*[np.arange(-K, K + 1) % n for n in shape])

    def integrals():
        m = sim.measured()
        return np.stack([np.asarray(m[k], dtype=float).reshape(shape) for k in keys])

    before = integrals()
    modes, times = [], []
    for _ in range(n_blocks):
        t_start = sim.measured_time
        sim.run(span, progress=False)
        tau = sim.measured_time - t_start
        after = integrals()
        fields = (after - before) / (tau * volume)
        spectrum = np.fft.fftn(fields, axes=tuple(range(1, D + 1))) / math.prod(shape)
        modes.append(np.stack([f[index] for f in spectrum]))
        times.append(tau)
        before = after
    ds = sim.fields()
    block_modes = np.asarray(modes)  # (block, field, m_x, m_y[, m_z])
    dims = ("block", "field", *(f"m_{a}" for a in axes))
    names = ["n", *(f"j{a}" for a in axes), "e"]
    ds["block_time"] = ("block", np.asarray(times), {"long_name": "measured time of the block"})
    ds["block_modes_re"] = (dims, block_modes.real, {
        "long_name": "Fourier coefficients of the block's fields (real part), sum_c f_c e^{-i k.r_c} / cells"})
    ds["block_modes_im"] = (dims, block_modes.imag, {"long_name": "the same, imaginary part"})
    coords: dict[str, Any] = {"field": ("field", names)}
    coords.update({f"m_{a}": (f"m_{a}", np.arange(-K, K + 1)) for a in axes})
    return ds.assign_coords(coords)


#: the wall layer's arrays (`Simulation.wall_layer`) and the dimensions of each after "block"
WALL_LAYER_ARRAYS = {
    "wall": ("theta_bin", "wall_quantity"),
    "reaction": ("radial_bin", "axis"),
    "kinetic_flux": ("sphere", "theta_bin", "kinetic_flux_quantity"),
    "collisional_flux": ("sphere", "theta_bin", "collisional_flux_quantity"),
    "moments": ("sphere", "theta_bin", "moment"),
}


def _measure_around_obstacle(sim: Simulation, duration: float) -> xr.Dataset:
    """Measure for `duration` in blocks of the configuration's `block` length (one run,
    split: bit for bit the same trajectory) and add, per block, the mean gas velocity
    (exact: the momentum integral over the block / (N time)) and the mean force and
    torque the held obstacle received (contact + the potential's reaction), as variables
    on a "block" dimension of the fields Dataset."""
    cfg = sim.config
    axes = cfg.grid.axes
    n_blocks = max(1, int(round(duration / cfg.block)))
    span = duration / n_blocks
    rows: dict[str, list] = {k: [] for k in ("gas_velocity", "force", "force_contact", "torque")}
    times = []
    layer_rows: dict[str, list] = {k: [] for k in WALL_LAYER_ARRAYS}

    def layer_totals():
        layer = sim.wall_layer()
        return None if layer is None else {k: layer[k] for k in WALL_LAYER_ARRAYS}

    def totals():
        ob = sim.obstacle()
        assert ob is not None  # configs with an obstacle only
        force = ob["contact_impulse"] + ob["potential_impulse"]
        torque = ob["contact_torque_impulse"] + ob["potential_torque_impulse"]
        return sim.gas_momentum_integral(), force, ob["contact_impulse"], torque

    before, layer_before = totals(), layer_totals()
    for _ in range(n_blocks):
        t_start = sim.measured_time
        sim.run(span, progress=False)
        tau = sim.measured_time - t_start
        after, layer_after = totals(), layer_totals()
        if layer_after is not None:  # the block's own sums (not yet divided by its time)
            for k in WALL_LAYER_ARRAYS:
                layer_rows[k].append(layer_after[k] - layer_before[k])
            layer_before = layer_after
        rows["gas_velocity"].append((after[0] - before[0]) / (cfg.n_particles * tau))
        rows["force"].append((after[1] - before[1]) / tau)
        rows["force_contact"].append((after[2] - before[2]) / tau)
        rows["torque"].append((after[3] - before[3]) / tau)
        times.append(tau)
        before = after
    ds = sim.fields()
    ob = sim.obstacle()
    assert ob is not None
    ds["block_time"] = ("block", np.asarray(times), {"long_name": "measured time of the block"})
    ds["gas_velocity"] = (("block", "axis"), np.asarray(rows["gas_velocity"]),
                          {"long_name": "block mean of the gas velocity (total momentum / (N m))"})
    ds["obstacle_force"] = (("block", "axis"), np.asarray(rows["force"]),
                            {"long_name": "block mean force on the held obstacle: contacts + the potential's reaction"})
    ds["obstacle_force_contact"] = (("block", "axis"), np.asarray(rows["force_contact"]),
                                    {"long_name": "block mean force of the contacts alone"})
    ds["obstacle_torque"] = (("block", "component"), np.asarray(rows["torque"]),
                             {"long_name": "block mean torque about the obstacle's centre (x, y, z)"})
    ds = ds.assign_coords(axis=("axis", list(axes)), component=("component", ["x", "y", "z"]))
    ds.attrs.update(obstacle_hits=int(ob["hits"]), obstacle_radius=float(ob["radius"]), obstacle_rule=ob["rule"],
                    obstacle_energy=float(ob.get("energy", 0.0)))
    layer = sim.wall_layer()
    if layer is not None:
        for k, dims in WALL_LAYER_ARRAYS.items():
            ds[f"wall_layer_{k}"] = (("block", *dims), np.asarray(layer_rows[k]),
                                     {"long_name": f"the wall layer's {k.replace('_', ' ')} sums of the block "
                                                   "(grainflow_md::WallLayer; not divided by the block's time)"})
        ds = ds.assign_coords(sphere=("sphere", layer["radii"], {"long_name": "control sphere radius"}))
        ds.attrs.update(wall_layer_n_theta=int(layer["n_theta"]))
    return ds


@dataclass
class EnsembleResult:
    """The realisations of one ensemble (sorted by index) and this call's statistics."""

    datasets: list[xr.Dataset]
    seeds: list[int]
    identity: dict
    store: Path | None = None
    computed: int = 0
    wall_seconds: float = 0.0
    stats: dict = field(default_factory=dict)

    @property
    def realisations(self) -> int:
        return len(self.datasets)

    @property
    def events(self) -> int:
        """Events of all realisations (equilibration included)."""
        return int(sum(int(ds.attrs.get("events", 0)) for ds in self.datasets))

    @property
    def compute_seconds(self) -> float:
        """Worker seconds of all realisations (not only of this call)."""
        return float(sum(float(ds.attrs.get("wall_seconds", 0.0)) for ds in self.datasets))


class EnsembleStore:
    """A folder with one NetCDF file per finished realisation and a manifest."""

    def __init__(self, path, identity: dict):
        self.path = Path(path)
        self.identity = identity
        self.manifest_path = self.path / MANIFEST
        if self.manifest_path.exists():
            try:
                manifest = json.loads(self.manifest_path.read_text())
            except (ValueError, OSError):
                raise GrainflowInputError(f"{self.manifest_path} is not a grainflow ensemble manifest") from None
            if not isinstance(manifest, dict) or not isinstance(manifest.get("identity"), dict) \
                    or not isinstance(manifest.get("finished"), dict) \
                    or not isinstance(manifest.get("identity", {}).get("config", {}), dict):
                raise GrainflowInputError(f"{self.manifest_path} is damaged: it lacks the identity, config or "
                                          "finished table of a grainflow ensemble manifest")
            if manifest.get("format") != STORE_FORMAT:
                raise GrainflowInputError(f"{self.manifest_path} has store format {manifest.get('format')}, "
                                          f"this grainflow reads {STORE_FORMAT}")
            self._check_same(manifest["identity"])
            self.manifest = manifest
        else:
            self.manifest = {"format": STORE_FORMAT, "grainflow_version": __version__, "identity": identity,
                             "target": 0, "finished": {}}

    def _check_same(self, stored: dict) -> None:
        """Refuse to mix: name every parameter that differs."""
        diffs = []
        for key in ("seed", "equilibrate", "duration"):
            if stored.get(key) != self.identity[key]:
                diffs.append(f"{key} (store: {stored.get(key)!r}, requested: {self.identity[key]!r})")
        a, b = stored.get("config", {}), self.identity["config"]
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                what = "the potential's cell values" if key == "potential_sha256" else key
                diffs.append(f"{what} (store: {a.get(key)!r}, requested: {b.get(key)!r})"
                             if key != "potential_sha256" else what)
        if diffs:
            raise GrainflowInputError(f"the ensemble store {str(self.path)!r} was made with other parameters; "
                                      f"differs: {'; '.join(diffs)}. Use another store folder.")

    @property
    def finished(self) -> dict[int, dict]:
        return {int(k): v for k, v in self.manifest["finished"].items()}

    def file(self, index: int) -> Path:
        return self.path / f"realization_{index:05d}.nc"

    def set_target(self, target: int) -> None:
        self.manifest["target"] = int(target)
        write_json(self.manifest_path, self.manifest)

    def add(self, index: int, ds: xr.Dataset) -> None:
        """Write the realisation (atomically), then record it (atomically): a crash in
        between leaves a file the manifest does not list, which is simply redone."""
        write_netcdf(ds, self.file(index))
        self.manifest["finished"][str(index)] = {
            "seed": int(ds.attrs["seed"]), "file": self.file(index).name, "events": int(ds.attrs.get("events", 0)),
            "wall_seconds": float(ds.attrs.get("wall_seconds", 0.0))}
        write_json(self.manifest_path, self.manifest)

    def load(self, index: int) -> xr.Dataset:
        path = self.file(index)
        try:
            with xr.open_dataset(path) as ds:
                return ds.load()
        except FileNotFoundError:
            raise DamagedStoreError(f"the manifest lists realisation {index} but {path} is missing", index) from None
        except Exception as exc:  # a truncated or overwritten NetCDF file: netCDF4/h5py raise many types
            raise DamagedStoreError(f"realisation {index}'s file {path} cannot be read ({type(exc).__name__}: "
                                    f"{exc})", index) from None


def _default_executor(workers: int | None) -> cf.Executor:
    workers = workers or os.cpu_count() or 1
    # fork (where it exists): "spawn" and "forkserver" re-run the caller's __main__ in
    # every worker, which breaks scripts without an `if __name__ == "__main__"` guard.
    # The pool forks all its workers at the first submit, before it starts any thread.
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    ctx = multiprocessing.get_context(method)
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx)


class BackgroundTask:
    """`fn(*args)` in one local worker process (the pool's start method) while the caller
    goes on: for a serial computation (a hydrodynamic solve) beside MD that keeps the
    other cores busy. A process, not a thread: MD pools fork later, and a fork of a
    process with a thread inside numpy can inherit a held lock. `result()` waits for it;
    `cancel()` stops it at once (Ctrl-C, a failed run)."""

    def __init__(self, fn: Callable, *args):
        self._pool: cf.Executor | None = _default_executor(1)
        self._future = self._pool.submit(fn, *args)

    def result(self):
        try:
            return self._future.result()
        finally:
            self.cancel()

    def cancel(self) -> None:
        if self._pool is not None:
            if not self._future.done():
                # SIGKILL: a SIGTERM handler inherited through fork would turn SIGTERM into an
                # exception the worker reports and survives
                for process in list((getattr(self._pool, "_processes", None) or {}).values()):
                    with contextlib.suppress(Exception):
                        process.kill()
            self._pool.shutdown(wait=self._future.done(), cancel_futures=True)
            self._pool = None


class DamagedStoreError(GrainflowInputError):
    """A realisation file of an ensemble store is missing or unreadable (`.index`)."""

    def __init__(self, message: str, index: int):
        super().__init__(message)
        self.index = index


class Terminated(SystemExit):
    """SIGTERM arrived while an ensemble ran (finished realisations are stored)."""


def _raise_on_sigterm():
    """Turn SIGTERM into an exception in the main thread while an ensemble runs, so that
    its workers are stopped instead of orphaned; returns the previous handler (None when
    not in the main thread, where handlers cannot be set)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise Terminated(128 + signum)

    return signal.signal(signal.SIGTERM, handler)


def _terminate_workers(pool: cf.Executor) -> None:
    """Stop the local pool's worker processes now: shutdown(cancel_futures=True) only
    drops queued tasks and lets running realisations finish, which can take hours."""
    # ProcessPoolExecutor keeps its processes in the private `_processes` mapping
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            process.terminate()


def connect(scheduler: str, timeout: float = 10.0):
    """A Dask `distributed.Client` for `scheduler` (e.g. tcp://host:8786), with a clear
    error when it cannot be reached."""
    try:
        from distributed import Client
    except ImportError:  # the optional `dask` extra
        raise GrainflowInputError("a Dask scheduler needs the 'distributed' package: "
                                  "pip install 'grainflow[dask]'") from None
    try:
        return Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise GrainflowInputError(f"cannot reach the Dask scheduler {scheduler!r} within {timeout:g} s: {exc}. "
                                  "Nothing was run; the store is unchanged.") from None


#: the most realisations one call asks for (the seeds and the store's manifest list each one)
MAX_REALISATIONS = 10**6
#: the most local worker processes
MAX_WORKERS = 4096


def run_ensemble(config: MDConfig, realisations: int | None = None, *, seed: int, equilibrate: float, duration: float,
                 executor: cf.Executor | None = None, store=None, add: int = 0, workers: int | None = None,
                 progress: bool = True, description: str = "realisations",
                 on_result: Callable[[int, xr.Dataset], None] | None = None) -> EnsembleResult:
    """Realisations 0 .. R-1 of `config` with R = max(realisations, the store's target) + add.

    executor: any `concurrent.futures.Executor` (e.g. `distributed.Client(...).get_executor()`);
    default: a process pool on all local cores (`workers` to limit it). Finished work in
    `store` is skipped; each new realisation is stored as soon as it arrives.
    """
    if not isinstance(config, MDConfig):
        raise GrainflowInputError("config must be an MDConfig")
    if realisations is None:
        raise GrainflowInputError("run_ensemble needs realisations (the number of realisations wanted)")
    # every argument is checked before the store is touched: a refused call writes nothing
    realisations = integer("realisations", realisations, minimum=0, maximum=MAX_REALISATIONS,
                           why=" (one stored NetCDF file each)")
    add = integer("add", add, minimum=0, maximum=MAX_REALISATIONS, why=" (one stored NetCDF file each)")
    duration = positive("duration", duration)
    equilibrate = nonnegative("equilibrate", equilibrate)
    seed = seed_value("seed", seed)
    progress = boolean("progress", progress)
    if workers is not None:
        workers = integer("workers", workers, minimum=1, maximum=MAX_WORKERS, why=" (local worker processes)")
    if executor is not None and not isinstance(executor, cf.Executor):
        raise GrainflowInputError(
            f"executor must be a concurrent.futures.Executor (for Dask: distributed.Client(...).get_executor(); "
            f"None: a local process pool), got {executor!r}")
    callback("on_result", on_result)
    if not isinstance(description, str):
        raise GrainflowInputError(f"description must be a string, got {description!r}")
    if store is not None:
        store = path_of("store", store)
    if realisations + add < 1 and (store is None or not (Path(store) / "manifest.json").exists()):
        raise GrainflowInputError(f"realisations must be >= 1 (an ensemble needs at least one realisation), got "
                                  f"{realisations}")
    if store is not None:
        from ..io import check_output_folder
        check_output_folder(store, name="store")
    identity = _identity(config, seed, equilibrate, duration)
    st = EnsembleStore(store, identity) if store is not None else None
    target = max(int(realisations), st.manifest["target"] if st else 0) + int(add)
    if target < 1:
        raise GrainflowInputError("an ensemble needs at least one realisation")
    if st is not None:
        st.set_target(target)
    done: dict[int, xr.Dataset] = {}
    if st is not None:
        for k in st.finished:
            if k < target:
                try:
                    done[k] = st.load(k)
                except DamagedStoreError as exc:  # redo it: same seed, so the same realisation
                    warnings.warn(GrainflowWarning(f"{exc}: it is computed again"), stacklevel=2)
    todo = [k for k in range(target) if k not in done]
    seeds = [realisation_seed(seed, k) for k in range(target)]
    task_config = portable_config(config)
    t0 = time.perf_counter()
    if todo:
        own = executor is None
        pool: cf.Executor = executor if executor is not None else _default_executor(workers)
        futures: dict[cf.Future, int] = {}
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
        previous_sigterm = _raise_on_sigterm()
        try:
            for k in todo:
                futures[pool.submit(run_realisation, task_config, seeds[k], equilibrate, duration, k)] = k
            with Progress(*columns, disable=not progress, transient=True) as bar:
                task = bar.add_task(description, total=target, completed=len(done))
                for fut in cf.as_completed(futures):
                    k = futures[fut]
                    ds = fut.result()
                    if st is not None:
                        st.add(k, ds)
                    done[k] = ds
                    if on_result is not None:
                        on_result(k, ds)
                    bar.advance(task)
        except BaseException:
            # Ctrl-C or a failed task: finished realisations are already stored
            for fut in futures:
                fut.cancel()
            if own:
                _terminate_workers(pool)
                pool.shutdown(wait=False, cancel_futures=True)
                own = False
            raise
        finally:
            if own:
                pool.shutdown(wait=True)
            if previous_sigterm is not None:
                signal.signal(signal.SIGTERM, previous_sigterm)
    datasets = [done[k] for k in range(target)]
    return EnsembleResult(datasets=datasets, seeds=seeds, identity=identity, store=st.path if st else None,
                          computed=len(todo), wall_seconds=time.perf_counter() - t0)
