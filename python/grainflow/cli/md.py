"""`grainflow md run` and `grainflow md ensemble`: the event-driven MD engine."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer

from ..errors import GrainflowInputError
from ._common import (
    JSON,
    NONNEGATIVE,
    OUT,
    POSITIVE,
    checked,
    dask_executor,
    emit,
    file_option,
    folder_option,
    guarded,
    input_file,
    write_dataset,
)

md_app = typer.Typer(rich_markup_mode=None, help="Event-driven molecular dynamics (Rust engine).", no_args_is_help=True)


@md_app.command("run")
def md_run(
    ctx: typer.Context,
    config_file: Annotated[Path, typer.Argument(help="TOML file with MDConfig keys (n_particles, lengths, alpha, ...)",
                                                callback=checked(input_file))],
    duration: Annotated[float, typer.Option(help="measured time of the run (with --resume: measure until "
                                                 "the measured time reaches this)",
                                            callback=POSITIVE)] = 1e4,
    equilibrate: Annotated[float, typer.Option(help="time run before measuring starts", callback=NONNEGATIVE)] = 1e3,
    seed: Annotated[int, typer.Option(help="seed of the initial state (recorded)", min=0)] = 1,
    out: OUT = None,
    checkpoint: Annotated[Optional[Path], typer.Option(help="checkpoint file (written atomically)",
                                                       callback=file_option())] = None,
    checkpoint_every: Annotated[float, typer.Option(help="seconds between checkpoints", callback=POSITIVE)] = 600.0,
    resume: Annotated[bool, typer.Option(help="continue from --checkpoint instead of starting anew")] = False,
    as_json: JSON = False,
):
    """Run one realisation: equilibrate, measure exact per-cell time averages, report."""
    from ..md import MDConfig, Simulation, engine_isa

    def given(name: str) -> bool:
        # by name: typer may carry its own copy of click's ParameterSource enum
        source = ctx.get_parameter_source(name)
        return getattr(source, "name", None) == "COMMANDLINE"

    def work():
        config = MDConfig.from_toml(config_file)
        run = dict(progress=not as_json, checkpoint=checkpoint, checkpoint_every=checkpoint_every)
        if resume:
            if checkpoint is None or not checkpoint.exists():
                raise GrainflowInputError("--resume needs an existing --checkpoint file")
            sim = Simulation.load(checkpoint)
            _check_resume(sim, config, config_file, seed if given("seed") else None,
                          equilibrate if given("equilibrate") else None)
            if not sim.is_measuring:  # written during the equilibration: finish it first
                remaining = sim.plan["equilibrate"] - sim.time
                if remaining > 0:
                    sim.run(remaining, **run)
                sim.start_measuring()
            todo = duration - sim.measured_time
            if todo <= 1e-12 * duration:
                raise GrainflowInputError(f"the checkpoint has measured {sim.measured_time:g} >= --duration "
                                          f"{duration:g}: give a larger --duration to extend the run")
        else:
            sim = Simulation(config, seed)
            sim.plan = {"equilibrate": equilibrate, "duration": duration}
            if equilibrate > 0:
                sim.run(equilibrate, **run)
            sim.start_measuring()
            todo = duration
        t0 = time.perf_counter()
        stats = sim.run(todo, **run)
        wall = time.perf_counter() - t0
        if checkpoint is not None:
            sim.save(checkpoint)
        moments = sim.velocity_moments()
        counts = sim.counts()
        result = {"events_per_second": stats.events / wall if wall > 0 else None,
                  "events": {k: counts[k] for k in ("collisions", "crossings", "reflections")},
                  "temperature": moments["temperature"], "a2": moments["a2"],
                  "energy_drift": sim.energy_drift(), "wall_seconds": wall, "time": sim.time, "seed": sim.seed,
                  "memory_bytes": sim.memory()["total_bytes"], "engine_isa": engine_isa()}
        write_dataset(result, sim.fields(), out)
        return result

    emit(guarded(work), as_json, "MD run")


def _check_resume(sim, config, config_file, seed, equilibrate) -> None:
    """--resume continues the run in the checkpoint: a TOML, seed or equilibration that
    contradicts it is refused, not ignored."""
    mine, theirs = config.to_dict(), sim.config.to_dict()
    differ = sorted(k for k in set(mine) | set(theirs)
                    if k not in ("potential", "potential_file") and mine.get(k) != theirs.get(k))
    if not np.array_equal(np.asarray(config.cell_values()), np.asarray(sim.cell_values())):
        differ.append("potential")
    if differ:
        raise GrainflowInputError(f"{str(config_file)!r} contradicts the checkpoint in {', '.join(differ)}: "
                                  "--resume continues the checkpoint's run (use its TOML)")
    if seed is not None and seed != sim.seed:
        raise GrainflowInputError(f"--seed {seed} contradicts the checkpoint's seed {sim.seed}")
    plan = sim.plan or {}
    if equilibrate is not None and plan.get("equilibrate") is not None and equilibrate != plan["equilibrate"]:
        raise GrainflowInputError(f"--equilibrate {equilibrate:g} contradicts the checkpoint's "
                                  f"{plan['equilibrate']:g}")
    if not sim.is_measuring and plan.get("equilibrate") is None:
        raise GrainflowInputError("the checkpoint was written during an equilibration of unknown length "
                                  "(no plan in its header): cannot tell how much of it remains")



@md_app.command("ensemble")
def md_ensemble(
    config_file: Annotated[Path, typer.Argument(help="TOML file with MDConfig keys", callback=checked(input_file))],
    store: Annotated[Path, typer.Option(help="folder: one NetCDF per realisation + manifest.json (resumable)",
                                        callback=folder_option())],
    realisations: Annotated[int, typer.Option(help="realisations wanted (finished ones in --store are kept)", min=1)] = 8,
    seed: Annotated[int, typer.Option(help="master seed (realisation k uses SeedSequence(seed) child k)", min=0)] = 1,
    duration: Annotated[float, typer.Option(help="measured time per realisation", callback=POSITIVE)] = 1e5,
    equilibrate: Annotated[float, typer.Option(help="transient per realisation", callback=NONNEGATIVE)] = 1e4,
    add: Annotated[int, typer.Option(help="extend the store's ensemble by this many realisations", min=0)] = 0,
    workers: Annotated[Optional[int], typer.Option(help="local processes (default: all cores)", min=1)] = None,
    scheduler: Annotated[Optional[str], typer.Option(help="Dask scheduler address, e.g. tcp://host:8786")] = None,
    out: OUT = None,
    as_json: JSON = False,
):
    """Independent realisations in parallel (all local cores, or a Dask cluster), stored as
    they finish; report the ensemble's flow (u_kin with the noise bias removed)."""
    from ..estimators.flow import ensemble_fields, flow_estimates
    from ..md import MDConfig, run_ensemble

    wanted = realisations

    def work():
        cfg = MDConfig.from_toml(config_file)
        with dask_executor(scheduler) as executor:
            res = run_ensemble(cfg, wanted, seed=seed, equilibrate=equilibrate, duration=duration,
                               executor=executor, store=store, add=add, workers=workers, progress=not as_json)
        result = {"realisations": res.realisations, "computed": res.computed,
                  "events": res.events,
                  "wall_seconds": res.wall_seconds, "compute_seconds": res.compute_seconds, "store": str(store),
                  "temperature": float(np.mean([ds.attrs["temperature"] for ds in res.datasets]))}
        if res.realisations >= 3:
            result.update({k: v for k, v in flow_estimates(res.datasets, symmetrize=True).items() if isinstance(v, int | float)})
        if res.realisations >= 2:
            write_dataset(result, ensemble_fields(res.datasets), out)
        return result

    emit(guarded(work), as_json, "MD ensemble")


