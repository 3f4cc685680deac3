"""Ensembles: seeds from one master seed, the resumable store, executors (process pool,
threads, a real Dask LocalCluster), refusal to mix parameters, crash safety."""

import concurrent.futures as cf
import json

import numpy as np
import pytest

from grainflow.errors import GrainflowInputError
from grainflow.md import MDConfig, realisation_seed, run_ensemble
from grainflow.md.ensemble import connect

CFG = MDConfig(n_particles=20, lengths=(24.0, 12.0), w0=1.0, block=50.0)
RUN = dict(seed=7, equilibrate=50.0, duration=300.0, progress=False)


def same(a, b):
    return all(np.array_equal(x[v].values, y[v].values, equal_nan=True)
               for x, y in zip(a.datasets, b.datasets, strict=False)
               for v in ("count_integral", "px_integral", "kinetic_integral"))


def test_seeds_are_seedsequence_children():
    children = np.random.SeedSequence(7).spawn(5)
    for k, child in enumerate(children):
        assert realisation_seed(7, k) == int(child.generate_state(1, dtype=np.uint64)[0])
    assert len({realisation_seed(7, k) for k in range(100)}) == 100


def test_store_resumes_extends_and_refuses_to_mix(tmp_path):
    store = tmp_path / "ens"
    first = run_ensemble(CFG, 3, store=store, workers=2, **RUN)
    assert first.computed == 3 and first.realisations == 3
    manifest = json.loads((store / "manifest.json").read_text())
    assert sorted(manifest["finished"]) == ["0", "1", "2"]
    assert len(list(store.glob("realization_*.nc"))) == 3
    again = run_ensemble(CFG, 3, store=store, **RUN)
    assert again.computed == 0 and same(first, again)  # merging from the store is exact
    more = run_ensemble(CFG, 3, store=store, add=2, workers=2, **RUN)
    assert more.computed == 2 and more.realisations == 5
    fresh = run_ensemble(CFG, 5, executor=cf.ThreadPoolExecutor(2), **RUN)
    assert same(more, fresh)  # realisation k is the same however it was scheduled
    # distinct realisations really differ
    assert not np.array_equal(fresh.datasets[0]["count_integral"].values, fresh.datasets[1]["count_integral"].values)
    with pytest.raises(GrainflowInputError, match=r"differs: duration \(store: 300.0, requested: 400.0\)"):
        run_ensemble(CFG, 3, store=store, **{**RUN, "duration": 400.0})
    other = MDConfig(n_particles=20, lengths=(24.0, 12.0), w0=1.5, block=50.0)
    with pytest.raises(GrainflowInputError, match=r"potential's cell values; w0 \(store: 1.0, requested: 1.5\)"):
        run_ensemble(other, 3, store=store, **RUN)


def test_an_interrupted_ensemble_loses_only_work_in_flight(tmp_path):
    store = tmp_path / "ens"

    def stop_after_first(k, ds):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_ensemble(CFG, 4, store=store, executor=cf.ThreadPoolExecutor(1), on_result=stop_after_first, **RUN)
    manifest = json.loads((store / "manifest.json").read_text())
    assert len(manifest["finished"]) == 1
    resumed = run_ensemble(CFG, 4, store=store, workers=2, **RUN)
    assert resumed.computed == 3
    assert same(resumed, run_ensemble(CFG, 4, executor=cf.ThreadPoolExecutor(2), **RUN))


def test_dask_local_cluster_gives_the_same_ensemble(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        with connect(cluster.scheduler_address) as client:
            assert len(client.scheduler_info()["workers"]) == 2
            res = run_ensemble(CFG, 4, executor=client.get_executor(), store=tmp_path / "dask", **RUN)
    assert res.computed == 4
    assert same(res, run_ensemble(CFG, 4, executor=cf.ThreadPoolExecutor(2), **RUN))


def test_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(GrainflowInputError, match="cannot reach the Dask scheduler"):
        connect("tcp://127.0.0.1:9", timeout=1.0)


@pytest.mark.parametrize("kwargs, needle", [
    (dict(realisations=-1), "realisations"),
    (dict(realisations=2, duration=0.0), "duration"),
    (dict(realisations=2, equilibrate=-1.0), "equilibrate"),
    (dict(realisations=2, seed=-3), "seed"),
])
def test_bad_ensemble_input(kwargs, needle):
    args = {**RUN, **kwargs}
    realisations = args.pop("realisations")
    with pytest.raises(GrainflowInputError, match=needle):
        run_ensemble(CFG, realisations, **args)


def test_config_density_must_match_n_and_box():
    MDConfig(n_particles=100, lengths=(120.0, 30.0), density=100 / 3600)
    with pytest.raises(GrainflowInputError, match="density 0.05 .* needs about 180"):
        MDConfig(n_particles=100, lengths=(120.0, 30.0), density=0.05)


def test_md_ensemble_cli(tmp_path):
    from typer.testing import CliRunner

    from grainflow.cli import app
    toml = tmp_path / "run.toml"
    toml.write_text('n_particles = 20\nlengths = [24.0, 12.0]\nw0 = 1.0\nblock = 50.0\n')
    store = tmp_path / "store"
    args = ["md", "ensemble", str(toml), "--store", str(store), "--realisations", "3", "--seed", "7",
            "--equilibrate", "50", "--duration", "300", "--workers", "2", "--json"]
    runner = CliRunner()
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["computed"] == 3 and d["realisations"] == 3 and "u_kin" in d and d["u_kin_err"] > 0
    r = runner.invoke(app, args + ["--add", "1"])
    d = json.loads(r.stdout)
    assert d["computed"] == 1 and d["realisations"] == 4
    r = runner.invoke(app, ["md", "ensemble", str(toml), "--store", str(store), "--seed", "8", "--duration", "300",
                            "--equilibrate", "50"])
    assert r.exit_code == 2 and "differs: seed" in r.output


def _square_after(seconds, x):
    import time
    time.sleep(seconds)
    if x < 0:
        raise ValueError(f"negative {x}")
    return x * x


def _interval_of_sleep(seconds):
    """(start, end) of a sleep, on the system-wide monotonic clock (the same in every process)."""
    import time
    start = time.monotonic()
    time.sleep(seconds)
    return start, time.monotonic()


def test_background_task_runs_beside_the_caller_and_stops_on_cancel():
    import time

    from grainflow.md.ensemble import BackgroundTask
    a, b = BackgroundTask(_square_after, 0.2, 3.0), BackgroundTask(_square_after, 0.2, 4.0)
    assert (a.result(), b.result()) == (9.0, 16.0)
    # side by side, not one after the other: the workers' own timestamps overlap (a busy
    # machine can delay a start, never serialise two running tasks)
    ia, ib = BackgroundTask(_interval_of_sleep, 1.0), BackgroundTask(_interval_of_sleep, 1.0)
    (a0, a1), (b0, b1) = ia.result(), ib.result()
    assert a0 < b1 and b0 < a1
    with pytest.raises(ValueError, match="negative -1"):  # the worker's exception, re-raised
        BackgroundTask(_square_after, 0.0, -1.0).result()
    slow = BackgroundTask(_square_after, 60.0, 2.0)
    process = next(iter(slow._pool._processes.values()))
    t0 = time.perf_counter()
    slow.cancel()  # a minute of work: stopped, not waited for
    # The pool's own thread reaps the killed worker too, and when it wins the race
    # `is_alive()` of our handle says True until that thread has stored the exit code
    # (multiprocessing's poll is not thread-safe): ask again until the deadline.
    while process.is_alive() and time.perf_counter() - t0 < 5.0:
        process.join(0.05)
    assert not process.is_alive() and time.perf_counter() - t0 < 5.0


def test_the_old_spelling_is_gone():
    # version 0.1.0 was never released: no alias keeps the renamed keyword alive (issue 34)
    with pytest.raises(TypeError, match="realizations"):
        run_ensemble(CFG, realizations=1, seed=2, equilibrate=1.0, duration=2.0, progress=False, workers=1)
    assert not hasattr(run_ensemble(CFG, 1, seed=2, equilibrate=1.0, duration=2.0, progress=False, workers=1),
                       "realizations")
