"""Bad and edge inputs to the public Python API, as a physicist in a notebook would try them
(issue 28). `python tests/api_cases.py` prints the count table.

A case is a call (given a folder of fixtures) and what it must do:

    "error"  raise a GrainflowError whose message names the argument (any of `names`),
             before doing the work, and leave no file behind that `after` objects to;
    "ok"     return, and pass `check` (a result that is right, not merely produced).

`classify` says what it did: clear, ok (as expected), or unclear (another exception, or a
message that does not name the argument), silent (returned where it should have refused,
or a wrong result), hang (over the time limit), crash (an exception on valid input),
damaged (stored data lost or changed).

Most cases come from `SPECS`: for each entry point, its valid call and, per argument, the
kinds of bad value (`BAD`); the rest are written out (`HAND`), the issue's examples first.
Every argument of a Spec also gets the values every argument must survive (`GENERIC`, issue
34 item 9): a string, an empty sequence, a complex number, the values outside its physical
domain that its kind defines (`DOMAIN`), and, for a path, one that cannot be written (under
a file, under /proc) or read; `Spec.accepts` lists the generic values an argument takes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import sys
import threading
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

OUTCOMES = ("clear", "ok", "unclear", "silent", "hang", "crash", "damaged")


@dataclass
class Case:
    name: str
    call: Callable[[Path], Any]
    expect: str = "error"
    names: tuple[str, ...] = ()
    check: Callable[[Any, Path], bool] | None = None
    after: Callable[[Path], bool] | None = None
    timeout: float = 30.0


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang()


def classify(case: Case, d: Path) -> tuple[str, str]:
    """(outcome, detail) of one case, run in-process with a time limit (SIGALRM: the main
    thread only; elsewhere no limit)."""
    from grainflow.errors import GrainflowError

    use_alarm = threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer")
    if use_alarm:
        old = signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, case.timeout)
    try:
        try:
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                result = case.call(d)
        finally:
            if use_alarm:
                signal.setitimer(signal.ITIMER_REAL, 0)
                signal.signal(signal.SIGALRM, old)
    except Hang:
        return "hang", f"over {case.timeout} s"
    except GrainflowError as exc:
        message = str(exc)
        if case.expect == "ok":
            return "crash", f"{type(exc).__name__}: {message}"
        if case.after is not None and not case.after(d):
            return "damaged", f"refused ({message}) but left data behind or changed"
        if case.names and not any(n.lower() in message.lower() for n in case.names):
            return "unclear", f"{type(exc).__name__}: {message} (does not name {' / '.join(case.names)})"
        return "clear", message
    except (KeyboardInterrupt, SystemExit) as exc:
        return "crash", f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # noqa: BLE001 - classifying is the point
        if case.expect == "ok":
            return "crash", f"{type(exc).__name__}: {exc}"
        return "unclear", f"{type(exc).__name__}: {exc}"
    if case.expect == "error":
        if case.after is not None and not case.after(d):
            return "damaged", "returned, and the stored data changed"
        return "silent", f"returned {_short(result)}"
    if case.check is not None:
        try:
            good = case.check(result, d)
        except Exception as exc:  # noqa: BLE001
            return "silent", f"check raised {type(exc).__name__}: {exc}"
        if not good:
            return "silent", f"wrong result {_short(result)}"
    if case.after is not None and not case.after(d):
        return "damaged", "the stored data changed"
    return "ok", ""


def _short(obj) -> str:
    text = repr(obj).replace("\n", " ")
    return text if len(text) < 120 else text[:117] + "..."


# --- bad values by kind ---------------------------------------------------------------------
NAN, INF = float("nan"), float("inf")
BAD = {
    "positive": [0.0, -1.0, NAN, INF, True, "2", 1 + 1j, None, [1.0]],
    "finite": [NAN, INF, -INF, True, "2", 1 + 1j, None],
    "nonnegative": [-1.0, NAN, INF, True, "2"],
    "count": [0, -1, 2.5, True, "3", None, 2**70],
    "count0": [-1, 2.5, True, "3", 2**70],
    "bool": ["no", "yes", 1, 0.0, None],
    "seed": [-1, 2**64, 2.5, True, "1", None],
    "enum": ["bogus", 1, None],
    "fraction": [0.0, -0.1, 1.5, NAN, True],
    "lengths2": [(40.0,), (40.0, -20.0), (40.0, NAN), "40,20", (True, 20.0), (40.0, 20.0, 10.0, 5.0), 40.0],
    "shape2": [(16.9, 8.2), (1, 8), (16,), "16x8", (16, -8), (True, 8), (16.0, 8)],
    # a restitution coefficient alpha in (0, 1]
    "restitution": [0.0, -0.5, 1.5, NAN, True, "0.9", None],
    # a number density of disks (per sigma^2): >= 0, below close packing (n = 1.155)
    "density": [0.0, -0.1, NAN, INF, True, "0.2", None],
    # a scan: a non-empty sequence of finite (positive) numbers
    "scan": [[NAN, 1.0], [1.0, INF], "1,2", [1.0, 1j], [True, 2.0], [1.0, "2"], [[1.0], [2.0, 3.0]], 1.0, None],
    "scan+": [[-1.0, 1.0], [0.0, 1.0], [NAN, 1.0], "1,2", [1.0, 1j], [True, 2.0], [1.0, "2"],
              [[1.0], [2.0, 3.0]], 1.0, None],
    # wavenumbers: one or a sequence of finite numbers
    "wavenumbers": [[0.1, NAN], [0.1, "0.2"], [0.1, 1j], [True], None, [[0.1], [0.2, 0.3]], "0.1"],
    # a progress or result hook: None or a callable
    "callback": [3, True, "print", [print]],
    # "outfile", "outdir", "infile": a file to write, a folder to write into, a file to read (below)
}


class At:
    """A path in the fixture folder (resolved when the case runs): `At("afile/x")`."""

    def __init__(self, rel: str):
        self.rel = rel

    def __call__(self, d: Path) -> Path:
        return d / self.rel

    def __repr__(self):
        return f"{{fixtures}}/{self.rel}"


#: paths that cannot be written: under a file, under /proc (even root cannot create files
#: there), a folder where a file is due
UNWRITABLE_FILE = [At("afile/x.out"), "/proc/grainflow-api/x.out", "/proc/x.out", At("adir")]
UNWRITABLE_DIR = [At("afile"), At("afile/sub"), "/proc/grainflow-api/store"]
UNREADABLE = [At("missing.toml"), At("adir"), At("binary.bin"), At("damaged.json")]
BAD.update(outfile=UNWRITABLE_FILE, outdir=UNWRITABLE_DIR, infile=UNREADABLE)

#: what every argument of every Spec gets (issue 34, item 9): a string that is no number,
#: an empty sequence, a complex number
GENERIC = {"string": "abc", "empty": [], "complex": 1 + 1j}
#: per kind, the values outside its physical domain (a length <= 0, alpha > 1, a density
#: beyond close packing, ...): every argument of a kind with a domain is probed there
DOMAIN = {
    "positive": [0.0, -1.0], "nonnegative": [-1.0], "finite": [INF], "count": [0, -1], "count0": [-1],
    "seed": [-1, 2**64], "fraction": [0.0, 1.5], "lengths2": [(40.0, -20.0), (40.0, 0.0)],
    "shape2": [(16, -8), (1, 8)], "restitution": [0.0, 1.5], "density": [-0.1, 5.0, 1e6],
    "scan+": [[-1.0, 1.0]], "scan": [[]],
}
#: kinds whose values are paths: "abc" is a valid relative path, so the string they get is
#: one that cannot be written (or read) instead
PATH_KINDS = ("outfile", "outdir", "infile")


def kind_values(kind, accepts=()) -> list:
    """The bad values of an argument of `kind` (a key of BAD or an explicit list): its own,
    its domain's and the generic ones it does not accept, without repeats."""
    own = list(BAD[kind]) if isinstance(kind, str) else list(kind)
    extra = list(DOMAIN.get(kind, [])) if isinstance(kind, str) else []
    for label, value in GENERIC.items():
        if label in accepts or (label == "string" and kind in PATH_KINDS):
            continue
        extra.append(value)
    out, seen = [], set()
    for value in own + extra:
        if value is None and "none" in accepts:  # an optional argument: None is its default
            continue
        key = _short(value) + type(value).__name__
        if key not in seen:
            seen.add(key)
            out.append(value)
    return out


@dataclass
class Spec:
    """An entry point: its valid call f(*args(d), **kwargs) and, per argument, the kind of
    its bad values (a key of BAD) or an explicit list."""

    name: str
    func: Callable[..., Any]
    args: Callable[[Path], tuple] | tuple
    kwargs: dict
    bad: dict[str, str | list]
    timeout: float = 30.0
    #: also run the valid call as an "ok" case (off for the expensive ones)
    valid: bool = True
    #: per argument, the generic values (keys of GENERIC, or "none") it takes as valid
    accepts: dict = dataclasses.field(default_factory=dict)
    #: per argument, the words a clear message may name it by (default: its name)
    names: dict = dataclasses.field(default_factory=dict)


def _from_specs(specs) -> list[Case]:
    cases = []
    for spec in specs:
        for arg, kind in spec.bad.items():
            for value in kind_values(kind, spec.accepts.get(arg, ())):
                def call(d, spec=spec, arg=arg, value=value):
                    value = value(d) if isinstance(value, At) else value
                    args = spec.args(d) if callable(spec.args) else spec.args
                    if isinstance(arg, int):
                        args = tuple(value if i == arg else a for i, a in enumerate(args))
                        return spec.func(*args, **spec.kwargs)
                    return spec.func(*args, **{**spec.kwargs, arg: value})
                label = arg if isinstance(arg, str) else f"arg{arg}"
                names = spec.names.get(arg) or ((label,) if isinstance(arg, str) else spec_positional_names(spec, arg))
                if isinstance(value, At) or (kind in PATH_KINDS and isinstance(value, str)):  # names the file
                    names = (*names, value.rel if isinstance(value, At) else value)
                cases.append(Case(f"{spec.name} {label}={_short(value)}", call, "error", tuple(names),
                                  timeout=spec.timeout))
        if not spec.valid:
            continue
        # the valid call itself works
        cases.append(Case(f"{spec.name} valid", lambda d, spec=spec: spec.func(
            *(spec.args(d) if callable(spec.args) else spec.args), **spec.kwargs), "ok", timeout=spec.timeout))
    return cases


def spec_positional_names(spec: Spec, index: int) -> tuple[str, ...]:
    import inspect
    try:
        params = list(inspect.signature(spec.func).parameters)
    except (TypeError, ValueError):
        return ()
    return (params[index],) if index < len(params) else ()


# --- the entry points -----------------------------------------------------------------------
def _W2():
    x = np.arange(16) * 40.0 / 16
    y = np.arange(8) * 20.0 / 8
    X, Y = np.meshgrid(x, y, indexing="ij")
    return np.cos(2 * np.pi * X / 40.0) + np.cos(2 * np.pi * Y / 20.0) * np.sin(2 * np.pi * X / 40.0)


def _missing(*args, **kwargs):
    """Stands in for an entry point an older grainflow lacks (to count its cases there)."""
    raise NotImplementedError("not in this version")


def _specs() -> list[Spec]:
    from grainflow import kinetics, phoresis_md, potentials
    from grainflow.md import CellGrid, MDConfig
    from grainflow.theory import periodic, phoresis, quiescent

    W2 = _W2()
    two_mode = potentials.two_mode_potential((40.0, 20.0), 1.0)
    return [
        Spec("periodic.solve", periodic.solve, (W2, (40.0, 20.0)), dict(xi=3.0, gamma=1.0, eta0=1.0),
             {"xi": "positive", "gamma": "finite", "eta0": "positive", "dealias": "bool", 1: "lengths2",
              0: [np.full((16, 8), NAN), W2 + 1j, np.array([["a"] * 8] * 16), np.ones(16), np.ones((1, 8)),
                  [[1, 2], [3]], "W"]}),
        Spec("periodic.solve(callable)", periodic.solve, (two_mode, (40.0, 20.0)),
             dict(xi=3.0, gamma=1.0, eta0=1.0, shape=(16, 8)),
             {"shape": "shape2", "state": [3, "abc", {"xi": 3.0}], 0: [3, None, Fn("W -> 'a'", lambda x, y: "a")]}),
        Spec("periodic.two_mode_ukin", periodic.two_mode_ukin, (40.0, 20.0, 3.0, 1.0, 1.0, 1.0), {},
             {0: "positive", 1: "positive", 2: "positive", 4: "positive", 3: "finite", 5: "finite"}),
        Spec("periodic.two_mode_xi_scan", periodic.two_mode_xi_scan, ((40.0, 20.0), [1.0, 3.0, 10.0]),
             dict(shape=(16, 8)), {"gamma": "finite", "eta0": "positive", "W0": "finite", "shape": "shape2",
                                   1: [[3.0, 1.0, 10.0], [1.0, -3.0], [1.0, NAN], [], [1.0, 1.0], "1,3", [True, 2.0]],
                                   0: "lengths2"}),
        Spec("periodic.scan_xi", periodic.scan_xi, (W2, (40.0, 20.0), [1.0, 3.0]), {},
             {2: [[3.0, 1.0], [0.0, 1.0], [], [NAN]], "gamma": "finite", "eta0": "positive", "dealias": "bool",
              "progress": "callback", 1: "lengths2", 0: [np.full((16, 8), NAN), np.ones(16), None]}),
        Spec("quiescent.assess", quiescent.assess, (W2, (2.5, 2.5)), {},
             {"levels": [0, -3, 2.5, True, 10**7, "9"], "tol": "positive", "periodic": "bool",
              "xi": [0.0, -1.0, NAN, True], 1: [(0.0, 2.5), (-1.0, 2.5), (NAN, 2.5), "2.5", (2.5,)],
              0: [np.full((16, 8), NAN), W2 + 1j, None]}),
        Spec("phoresis.velocities", phoresis.velocities,
             (lambda r, t, p: np.exp(-r) * (1 + np.cos(t)),), dict(radius=1.0, xi=1.0, gamma=1.0, eta=1.0),
             {"radius": "positive", "xi": "positive", "gamma": "finite", "eta": "positive",
              "lmax": [0, -1, 2.5, True, 300, 100000, "4"], "boundary": "enum",
              "quadrature_tol": [0.0, -1.0, NAN, True, "1e-3"], "estimate_error": "bool", "tol": "positive",
              "r_max": "positive", "breakpoints": [[-1.0], [NAN], [1j], ["2"]],
              0: [None, 3, {(1.5, 1): _decay}, {(1, 2): _decay}, {},
                  Fn("complex W", lambda r, t, p: (1 + 1j) * np.exp(-r) * np.cos(t)),
                  Fn("W -> 'W'", lambda r, t, p: "W"), Fn("W -> ones(3)", lambda r, t, p: np.ones(3))]},
             accepts={"breakpoints": ("empty",), "r_max": ("none",)}, names={0: ("W", "multipole")}),
        Spec("phoresis.janus_velocity", phoresis.janus_velocity, (1.0,), {},
             {0: "positive", "radius": "positive", "W0": "finite", "p": "finite", "gamma": "finite",
              "eta": "positive", "boundary": "enum"}),
        Spec("phoresis.active_particle_velocity", phoresis.active_particle_velocity, (1.0,), {},
             {0: "positive", "radius": "positive", "A0": "finite", "p": "finite", "Gamma": "positive",
              "c0": "positive", "kT": "positive", "eta": "positive", "a00": "finite", "a10": "finite",
              "activity": [{0.5: 1.0}, {-1: 1.0}, {0: NAN}, {0: "1"}, {}, [1.0]]},
             accepts={"a00": ("none",), "a10": ("none",)}),
        Spec("kinetics.DeltaModel", kinetics.DeltaModel, (0.85, 0.1643, 0.028), {},
             {0: [0.0, -0.5, 1.5, NAN, True, "0.9", None], 1: "nonnegative", 2: "positive",
              "dim": [1, 4, 2.0, True, "2", None], "approximation": "enum", "pressure": "enum",
              "transport": "enum", "a2": [-3.0, 5.0, NAN, True, "0.1"], "mass": "positive", "diameter": "positive"}),
        Spec("kinetics.enskog_factors", kinetics.enskog_factors, (0.2, 3), {},
             {0: [-0.1, NAN, True, 2.0, "0.2"], 1: [1, 4, True, 2.5], "alpha": [0.0, 1.5, NAN, True],
              "diameter": "positive"}),
        Spec("kinetics.packing_fraction", kinetics.packing_fraction, (0.2, 1.0, 3), {},
             {0: [-0.1, NAN, True, "0.2"], 1: "positive", 2: [1, 4, True]}),
        Spec("md.MDConfig", MDConfig, (), dict(n_particles=40, lengths=(20.0, 10.0)),
             {"n_particles": [0, -1, 2.5, True, "40", 2**70, None], "lengths": "lengths2",
              "alpha": [0.0, 1.5, NAN, True, "0.9"], "delta": "nonnegative", "w0": "finite",
              "cell_size": [0.0, -1.0, NAN, True, 0.5], "t_init": "positive", "mass": "positive",
              "diameter": "positive", "block": "positive", "density": [0.0, -0.1, NAN, True, 5.0],
              "obstacle": [{"centre": ["a", 5.0], "radius": 2.0}, {"centre": [1j, 5.0], "radius": 2.0},
                           {"centre": [10.0], "radius": 2.0}, {"centre": [25.0, 5.0], "radius": 2.0},
                           {"centre": [10.0, 5.0]}, {"centre": [10.0, 5.0], "radius": -2.0},
                           {"centre": [10.0, 5.0], "radius": "2"}, {"centre": [10.0, 5.0], "radius": 20.0},
                           {"centre": [10.0, 5.0], "radius": 2.0, "rule": "sticky"},
                           {"centre": [10.0, 5.0], "radius": 2.0, "rule": ["specular"]},
                           {"centre": [10.0, 5.0], "radius": 2.0, "colour": "red"}, "centre"],
              "potential_file": [3, b"", ""], "potential": ["bogus", 3, "three-mode"]},
             accepts={"potential_file": ("string",)}),
        Spec("md.CellGrid", CellGrid, (), dict(lx=20.0, ly=10.0),
             {"lx": "positive", "cell_size": [0.0, -1.0, NAN, True, 0.5], "diameter": "positive"}),
        Spec("potentials.two_mode_potential", potentials.two_mode_potential, ((40.0, 20.0),), {},
             {0: "lengths2", "W0": "finite"}),
        Spec("potentials.named_potential", potentials.named_potential, ("two-mode", (40.0, 20.0), 1.0), {},
             {0: ["bogus", 3, None], 1: "lengths2", 2: "finite"}),
        Spec("phoresis_md.predict", phoresis_md.predict, (potentials.dipole(3.0, 6.0),),
             dict(radius=6.0, box=24.0, alpha=0.85, delta=0.1643, density=0.2),
             {"radius": "positive", "box": [0.0, -24.0, NAN, True, "24", (24.0, 24.0)], "alpha": "fraction",
              "delta": "nonnegative", "density": "positive", "boundary": "enum", "gas": "enum",
              "periodic": "bool", "cell_size": [0.0, -1.0, NAN, True], "taper": [(11.0, 8.5), (8.5, 40.0),
                                                                                  (NAN, 11.0), "8.5,11"],
              "n_sources": "count", 0: [None, 3]},
             valid=False),
        Spec("phoresis.creep_velocity", getattr(phoresis, "creep_velocity", _missing), ([0.0, 0.0, 0.02],),
             dict(radius=6.0, eta=0.2, mass_density=0.2, temperature=1.0),
             {"radius": "positive", "eta": "positive", "mass_density": "positive", "temperature": "positive",
              "boundary": "enum", "coefficient": [NAN, INF, True, "2"], 0: [[0.0, 0.02], [NAN, 0.0, 0.0], "T1"]}),
        Spec("potentials.dipole", potentials.dipole, (3.0, 6.0), {},
             {0: "finite", 1: "positive"}),
        Spec("potentials.janus", potentials.janus, (3.0, 1.0, 6.0), {},
             {0: "finite", 1: "finite", 2: "positive"}),
        *_specs_issue34(),
    ]


class Fn:
    """A callable argument with a stable name (case names must not carry memory addresses)."""

    def __init__(self, name: str, f: Callable):
        self.name, self.f = name, f

    def __call__(self, *args):
        return self.f(*args)

    def __repr__(self):
        return self.name


_decay = Fn("exp(-r)", lambda r: np.exp(-r))


def _specs_issue34() -> list[Spec]:
    """The entry points of issue 34 item 9's holes: scans, growth rates, the hydro solve, the
    multipole mapping, the MD files and the ensemble's executor."""
    import concurrent.futures as cf

    import xarray as xr

    from grainflow import hydro, io
    from grainflow.experiments.convection import compare
    from grainflow.md import MDConfig, Simulation, run_ensemble
    from grainflow.theory import kinetics, periodic, phoresis
    from grainflow.theory.phoresis import Multipoles

    model = kinetics.DeltaModel(0.85, 0.1643, 0.028)
    W2 = _W2()
    # an iteration limit: 2**70 is a valid "no limit" (Python ints do not overflow)
    COUNT_LIMIT = [0, -1, 2.5, True, "3", None]
    restitutions = [[0.8, 1.5], [0.0, 0.9], [0.8, NAN], [0.8, "0.9"], [0.8, 1j], [True], "0.8,0.9", 0.8, None]
    return [
        Spec("kinetics.DeltaModel.growth_rates", model.growth_rates, ([0.1, 0.2],), {}, {0: "wavenumbers"}),
        Spec("kinetics.alpha_scan", kinetics.alpha_scan, ([0.8, 0.9], 0.1643, 0.028), {},
             {0: restitutions, 1: "nonnegative", 2: "density", "dim": [1, 4, 2.0, True], "approximation": "enum",
              "bogus": [1.0]}, names={"bogus": ("option",)}),
        Spec("phoresis.speed_scan", phoresis.speed_scan, ("active", [0.5, 1.0, 2.0]), {},
             {0: "enum", 1: [*BAD["scan+"], [1.0, 2.0], [2.0, 1.0, 3.0]], "progress": "callback"}),
        Spec("periodic.scan_aspect_ratio", periodic.scan_aspect_ratio, ([1.0, 2.0],), dict(xi=3.0),
             {0: "scan+", "ly": "positive", "xi": "positive", "gamma": "finite", "eta0": "positive", "W0": "finite",
              "points_per_length": [*BAD["positive"], 1e300], "progress": "callback"},
             names={"points_per_length": ("points_per_length",)}),
        Spec("hydro.scan_w0", hydro.scan_w0, ((40.0, 20.0), model, [0.1, 0.2]), dict(shape=(16, 8)),
             {0: "lengths2", 1: [None, 3, "DeltaModel"], 2: "scan", "shape": "shape2", "tol": "positive",
              "progress": "callback"}, valid=False),
        Spec("hydro.steady_state", hydro.steady_state, (0.1 * W2, (40.0, 20.0), model),
             dict(n0=0.028, shape=(16, 8), time_budget=20),
             {"n0": "density", 1: "lengths2", "shape": "shape2", "tol": "positive", "tau0": "positive",
              "T0": "positive", "cfl": "fraction", "cg_rtol": "positive", "checkpoint_every": "nonnegative",
              "t_max": "positive", "max_steps": COUNT_LIMIT, "newton_maxiter": COUNT_LIMIT, "method": "enum",
              "progress": "bool", "continuation": "bool", "time_budget": "positive", "checkpoint": "outfile",
              0: [np.full((16, 8), NAN), W2 + 1j, np.ones((8, 8)), None], 2: [None, 3, "DeltaModel"],
              "initial": [3, W2, {"n": 1.0}]},
             names={0: ("W", "shape"), 2: ("model",)}, accepts={"T0": ("none",), "t_max": ("none",), "time_budget": ("none",)},
             valid=False),
        Spec("phoresis.Multipoles.from_mapping", Multipoles.from_mapping, ({(1, 0): _decay},), {},
             {0: [{(1.5, 1): _decay}, {(1, 2): _decay}, {(-1, 0): _decay}, {(True, 0): _decay}, {(1, 0.0): _decay},
                  {(1,): _decay}, {"l": _decay}, {(1, 0): 3.0}, [(1, 0)], None]},
             names={0: ("multipole",)}),
        Spec("md.Simulation.save", lambda path: Simulation(_small_config(), 3).save(path),
             lambda d: (d / "saved.ckpt",), {}, {0: "outfile"}, names={0: ("path", "checkpoint")}),
        Spec("md.Simulation.run checkpoint", lambda checkpoint: Simulation(_small_config(), 3).run(
            1.0, progress=False, checkpoint=checkpoint), lambda d: (d / "run.ckpt",), {}, {0: "outfile"}),
        Spec("md.MDConfig.from_toml", MDConfig.from_toml, lambda d: (d / "config.toml",), {}, {0: "infile"},
             names={0: ("path", "configuration")}),
        Spec("md.Simulation(potential_file)", lambda potential_file: Simulation(
            _small_config(potential_file=potential_file), 3), lambda d: (d / "cells.npy",), {},
             {0: [*UNREADABLE, At("foreign.npz"), At("damaged.npy")]}, names={0: ("potential_file", "potential")}),
        Spec("io.write_json", io.write_json, lambda d: (d / "w.json", {"a": 1.0}), {},
             {0: "outfile", 1: [{1, 2}, {"a": 1j}, {"a": b"bytes"}]}, names={0: ("path",), 1: ("obj", "JSON")},
             accepts={1: ("string", "empty")}),
        Spec("io.write_netcdf", io.write_netcdf, lambda d: (xr.Dataset({"a": ("x", [1.0])}), d / "w.nc"), {},
             {1: "outfile", 0: [None, {"a": 1.0}, 3]}, names={1: ("path",), 0: ("dataset", "ds")}),
        Spec("io.read_json", io.read_json, lambda d: (d / "ok.json",), {}, {0: "infile", "keys": [3, None, [1], "a"]},
             names={0: ("path",)}, accepts={"keys": ("empty",)}),
        Spec("io.load_potential", io.load_potential, lambda d: (d / "cells.nc",), {},
             {0: [*UNREADABLE, At("foreign.npz"), At("damaged.npy")], "variable": [3, None, "V"]},
             names={0: ("path", "potential")}),
        Spec("compare out", lambda out: compare("two-mode", (40.0, 20.0), alpha=0.85, delta=0.1643, density=0.028,
                                                w0=1.0, realisations=3, duration=5.0, equilibrate=1.0, out=out),
             lambda d: (d / "cmp-ok",), {}, {0: "outdir"}, names={0: ("out",)}, valid=False),
        Spec("md.run_ensemble", run_ensemble, (_small_config(), 1),
             dict(seed=1, equilibrate=1.0, duration=2.0, progress=False, workers=1),
             {"executor": ["dask", 3, cf.ThreadPoolExecutor, print], "store": "outdir", "on_result": "callback",
              "description": [3, None], "workers": "count", "add": "count0", "progress": "bool", "seed": "seed",
              "duration": "positive", "equilibrate": "nonnegative", 1: "count", 0: [None, {"n_particles": 40}]},
             accepts={"description": ("string",), "workers": ("none",)}, valid=False),
    ]


# --- written out: the issue's examples and the stores --------------------------------------
def _nan_model():
    class NanG:
        """A user's transport model (callables of n, T) whose G returns NaN."""

        mass = 1.0
        steady_temperature = 1.0

        def p(self, n, T):
            return n * T

        def G(self, n, T):
            return np.full(np.broadcast(n, T).shape, np.nan)

        def eta(self, n, T):
            return 0.5 * np.sqrt(T) + 0 * n

        def kappa(self, n, T):
            return 2.0 * np.sqrt(T) + 0 * n

        def mu(self, n, T):
            return 0 * n * T
    return NanG()


def _small_config(**kw):
    from grainflow.md import MDConfig
    return MDConfig(**{"n_particles": 40, "lengths": (20.0, 10.0), "w0": 1.0, "block": 10.0, **kw})


def _no_new(folder: str) -> Callable[[Path], bool]:
    return lambda d: not (d / folder).exists()


def _hand() -> list[Case]:
    from grainflow import hydro, io
    from grainflow.experiments.convection import compare
    from grainflow.md import MDConfig, Simulation, run_ensemble
    from grainflow.theory import periodic, phoresis, quiescent
    from grainflow.theory.kinetics import DeltaModel

    model = DeltaModel(0.85, 0.1643, 0.028)
    W2 = _W2()
    cases: list[Case] = _hand_issue34(model)

    def measuring_twice(d):
        sim = Simulation(_small_config(), 3)
        sim.start_measuring()
        sim.run(5, progress=False)
        before = sim.measured_time
        sim.start_measuring()
        return before, sim.measured_time
    cases.append(Case("Simulation.start_measuring twice discards the measurement", measuring_twice, "error",
                      ("reset",)))

    def measuring_reset(d):
        sim = Simulation(_small_config(), 3)
        sim.start_measuring()
        sim.run(5, progress=False)
        sim.start_measuring(reset=True)
        return sim.measured_time
    cases.append(Case("Simulation.start_measuring(reset=True) restarts", measuring_reset, "ok",
                      check=lambda r, d: r == 0))
    cases.append(Case("Simulation.run(chunks=0)", lambda d: Simulation(_small_config(), 3).run(5, progress=False,
                      chunks=0), "error", ("chunks",)))
    cases.append(Case("Simulation.run(duration=nan)", lambda d: Simulation(_small_config(), 3).run(
        NAN, progress=False), "error", ("duration",)))
    cases.append(Case("Simulation.run(duration=-1)", lambda d: Simulation(_small_config(), 3).run(
        -1.0, progress=False), "error", ("duration",)))
    cases.append(Case("Simulation.run(checkpoint_every=-1)", lambda d: Simulation(_small_config(), 3).run(
        5, progress=False, checkpoint=d / "c.ckpt", checkpoint_every=-1.0), "error", ("checkpoint_every",)))
    for seed in (2**70, 2**64, -1, 2.5, True, "3"):
        cases.append(Case(f"Simulation seed={seed!r}", lambda d, s=seed: Simulation(_small_config(), s), "error",
                          ("seed",)))
    cases.append(Case("Simulation seed=2**64-1", lambda d: Simulation(_small_config(), 2**64 - 1), "ok"))
    cases.append(Case("Simulation(config=dict)", lambda d: Simulation({"n_particles": 4}, 1), "error",
                      ("config",)))
    cases.append(Case("Simulation.save under a file", lambda d: Simulation(_small_config(), 3).save(
        d / "afile" / "c.ckpt"), "error", ("afile",)))
    cases.append(Case("Simulation.save to a missing folder", lambda d: Simulation(_small_config(), 3).save(
        d / "nope" / "deeper" / "c.ckpt"), "ok", check=lambda r, d: Path(r).exists()))
    cases.append(Case("Simulation.load of a foreign npz", lambda d: Simulation.load(d / "foreign.npz"), "error",
                      ("foreign.npz",)))
    cases.append(Case("Simulation.load of a folder", lambda d: Simulation.load(d / "adir"), "error", ("adir",)))

    # MDConfig keeps its own copy of a potential array
    def config_copy(d):
        arr = np.zeros((20, 10))
        cfg = MDConfig(n_particles=40, lengths=(20.0, 10.0), potential=arr)
        arr[:] = 5.0
        return cfg
    cases.append(Case("MDConfig(potential=arr) copies the array", config_copy, "ok",
                      check=lambda cfg, d: float(np.max(np.abs(np.asarray(cfg.potential)))) == 0.0))
    cases.append(Case("MDConfig(potential=NaN array)", lambda d: MDConfig(
        n_particles=40, lengths=(20.0, 10.0), potential=np.full((20, 10), NAN)), "error", ("potential",)))
    cases.append(Case("MDConfig(potential wrong shape)", lambda d: MDConfig(
        n_particles=40, lengths=(20.0, 10.0), potential=np.zeros((7, 3))), "error", ("potential", "shape")))

    # stores: check every argument before writing anything
    for label, kwargs in [("seed=-1", dict(seed=-1)), ("duration=nan", dict(duration=NAN)),
                          ("equilibrate=-1", dict(equilibrate=-1.0)), ("seed=True", dict(seed=True))]:
        def ensemble(d, kwargs=kwargs):
            args = dict(seed=1, equilibrate=1.0, duration=2.0, store=d / "ens", progress=False, workers=1)
            args.update(kwargs)
            return run_ensemble(_small_config(), 1, **args)
        cases.append(Case(f"run_ensemble {label} writes nothing", ensemble, "error",
                          (label.split("=")[0],), after=_no_new("ens")))
    cases.append(Case("run_ensemble realisations=0", lambda d: run_ensemble(
        _small_config(), 0, seed=1, equilibrate=1.0, duration=2.0, store=d / "ens0", progress=False), "error",
        ("realisations",), after=_no_new("ens0")))
    for label, text in [("not JSON", '{"format": '), ("a list", "[1, 2]"), ("no identity", '{"format": 1}'),
                        ("identity a string", '{"format": 1, "identity": "x", "finished": {}}')]:
        def damaged_store(d, label=label, text=text):
            folder = d / f"store {label}"
            folder.mkdir(exist_ok=True)
            (folder / "manifest.json").write_text(text)
            return run_ensemble(_small_config(), 1, seed=1, equilibrate=1.0, duration=2.0, store=folder,
                                progress=False, workers=1)
        cases.append(Case(f"run_ensemble with a damaged manifest ({label})", damaged_store, "error",
                          ("manifest",), after=lambda d, label=label: (d / f"store {label}" / "manifest.json")
                          .exists()))
    cases.append(Case("run_ensemble store under a file", lambda d: run_ensemble(
        _small_config(), 1, seed=1, equilibrate=1.0, duration=2.0, store=d / "afile" / "s", progress=False),
        "error", ("afile", "store")))

    def ensemble_then_fix(d):
        try:
            run_ensemble(_small_config(), 1, seed=-1, equilibrate=1.0, duration=2.0, store=d / "ens2",
                         progress=False, workers=1)
        except Exception:
            pass
        return run_ensemble(_small_config(), 1, seed=1, equilibrate=1.0, duration=2.0, store=d / "ens2",
                            progress=False, workers=1)
    cases.append(Case("run_ensemble: the corrected call after a refused one", ensemble_then_fix, "ok",
                      check=lambda r, d: len(r.datasets) == 1, timeout=60))
    for label, kwargs in [("alpha=1, delta=0", dict(alpha=1.0, delta=0.0)), ("w0=nan", dict(w0=NAN)),
                          ("realisations=2", dict(realisations=2)), ("duration=0", dict(duration=0.0)),
                          ("seed=-3", dict(seed=-3)), ("density=-1", dict(density=-1.0))]:
        def comp(d, kwargs=kwargs):
            args = dict(alpha=0.85, delta=0.1643, density=0.028, w0=1.0, realisations=3, duration=5.0,
                        equilibrate=1.0, out=d / "cmp")
            args.update(kwargs)
            return compare("two-mode", (40.0, 20.0), **args)
        cases.append(Case(f"compare {label} creates nothing", comp, "error",
                          tuple(k for k in kwargs) + (("alpha", "delta", "equilibrium") if "alpha" in kwargs
                                                      else ()), after=_no_new("cmp")))
    cases.append(Case("compare out under a file", lambda d: compare(
        "two-mode", (40.0, 20.0), alpha=0.85, delta=0.1643, density=0.028, w0=1.0, realisations=3, duration=5.0,
        out=d / "afile" / "x"), "error", ("afile", "out")))

    # hydro: NaN is failure, nonsense parameters are refused, hopeless solves stop
    cases.append(Case("steady_state with NaN G", lambda d: hydro.steady_state(
        W2, (40.0, 20.0), _nan_model(), n0=0.028, shape=(16, 8), time_budget=20), "error",
        ("nan", "not finite", "non-finite")))
    for cfl in (-0.4, 0.0, NAN, True, 5.0):
        cases.append(Case(f"steady_state march cfl={cfl!r}", lambda d, c=cfl: hydro.steady_state(
            0.1 * W2, (40.0, 20.0), model, n0=0.028, shape=(16, 8), method="march", cfl=c, time_budget=20),
            "error", ("cfl",)))
    for label, kwargs in [("n0=0", dict(n0=0.0)), ("n0=nan", dict(n0=NAN)), ("tol=0", dict(tol=0.0)),
                          ("method=bogus", dict(method="bogus")), ("max_steps=0", dict(max_steps=0)),
                          ("newton_maxiter=2.5", dict(newton_maxiter=2.5)), ("T0=-1", dict(T0=-1.0)),
                          ("time_budget=0", dict(time_budget=0.0)), ("shape=(16.5, 8)", dict(shape=(16.5, 8))),
                          ("continuation=no", dict(continuation="no")), ("progress=2", dict(progress=2))]:
        def steady(d, kwargs=kwargs):
            args = dict(n0=0.028, shape=(16, 8), time_budget=20)
            args.update(kwargs)
            return hydro.steady_state(0.1 * W2, (40.0, 20.0), model, **args)
        cases.append(Case(f"steady_state {label}", steady, "error", (label.split("=")[0],)))
    cases.append(Case("steady_state W0 = 50 on 8 x 8 stops in seconds", lambda d: hydro.steady_state(
        50 * _W2()[::2, :], (40.0, 20.0), model, n0=0.028, shape=(8, 8)), "error", ("w", "steady", "converge",
                                                                                    "progress", "stall"),
        timeout=60))
    cases.append(Case("steady_state of a 3D model in 2D", lambda d: hydro.steady_state(
        0.1 * W2, (40.0, 20.0), DeltaModel(0.85, 0.1643, 0.2, dim=3), n0=0.2, shape=(16, 8)), "error",
        ("dim", "3d", "dimension")))

    # the periodic solver
    cases.append(Case("periodic.solve(xi=True)", lambda d: periodic.solve(W2, (40.0, 20.0), xi=True, gamma=1.0,
                                                                          eta0=1.0), "error", ("xi",)))
    cases.append(Case("periodic.solve(dealias='no')", lambda d: periodic.solve(
        W2, (40.0, 20.0), xi=3.0, gamma=1.0, eta0=1.0, dealias="no"), "error", ("dealias",)))
    cases.append(Case("periodic.solve callable returning (nx,)", lambda d: periodic.solve(
        lambda x, y: np.cos(x[:, 0]), (40.0, 20.0), xi=3.0, gamma=1.0, eta0=1.0, shape=(16, 8)), "error",
        ("shape", "W")))
    cases.append(Case("periodic.solve callable returning a scalar", lambda d: periodic.solve(
        lambda x, y: 1.0, (40.0, 20.0), xi=3.0, gamma=1.0, eta0=1.0, shape=(16, 8)), "error", ("shape", "W")))
    cases.append(Case("periodic.solve complex W", lambda d: periodic.solve(
        W2 * (1 + 0.5j), (40.0, 20.0), xi=3.0, gamma=1.0, eta0=1.0), "error", ("real", "W")))
    cases.append(Case("periodic.solve with a 3D state in 2D", lambda d: periodic.solve(
        W2, (40.0, 20.0), state=DeltaModel(0.85, 0.1643, 0.2, dim=3).reference_state()), "error",
        ("dim", "state")))
    cases.append(Case("periodic.solve shape=(60000, 60000)", lambda d: periodic.solve(
        lambda x, y: np.cos(x), (40.0, 20.0), xi=3.0, gamma=1.0, eta0=1.0, shape=(60000, 60000)), "error",
        ("memory", "GiB")))
    cases.append(Case("periodic.solve: u_kin finite and positive", lambda d: periodic.solve(W2, (40.0, 20.0), xi=3.0, gamma=1.0,
                                                                       eta0=1.0), "ok",
                      check=lambda r, d: math.isfinite(r.attrs["u_kin"]) and r.attrs["u_kin"] > 0))

    def unsorted_scan(d):
        s1 = periodic.two_mode_xi_scan((40.0, 20.0), [1.0, 3.0, 10.0], shape=(16, 8))
        return s1
    cases.append(Case("two_mode_xi_scan sorted works", unsorted_scan, "ok"))
    cases.append(Case("quiescent.assess(levels=10**7) refuses fast", lambda d: quiescent.assess(
        W2, (2.5, 2.5), levels=10**7), "error", ("levels",), timeout=10))
    cases.append(Case("phoresis.velocities(lmax=300) refuses fast", lambda d: phoresis.velocities(
        lambda r, t, p: np.exp(-r) * (1 + np.cos(t)), radius=1.0, xi=1.0, gamma=1.0, eta=1.0, lmax=300),
        "error", ("lmax",), timeout=10))
    cases.append(Case("phoresis.active_particle_velocity(kT=0)", lambda d: phoresis.active_particle_velocity(
        1.0, kT=0.0), "error", ("kT",)))

    # files
    cases.append(Case("io.load_potential decreasing x", lambda d: io.load_potential(d / "decreasing.nc"),
                      "error", ("decreasing.nc", "increasing", "x")))
    cases.append(Case("io.load_potential foreign npz", lambda d: io.load_potential(d / "foreign.npz"),
                      "error", ("foreign.npz",)))
    cases.append(Case("io.load_potential damaged npy", lambda d: io.load_potential(d / "damaged.npy"),
                      "error", ("damaged.npy",)))
    cases.append(Case("io.load_potential missing", lambda d: io.load_potential(d / "missing.npy"),
                      "error", ("missing.npy",)))
    cases.append(Case("io.write_json under a file", lambda d: io.write_json(d / "afile" / "x.json", {}),
                      "error", ("afile",)))
    cases.append(Case("io.write_json NaN is null", lambda d: io.write_json(d / "nan.json", {"x": NAN}), "ok",
                      check=lambda r, d: json.loads((d / "nan.json").read_text()) == {"x": None}))
    cases.append(Case("io.write_netcdf under a file", lambda d: io.write_netcdf(
        __import__("xarray").Dataset({"a": ("x", [1.0])}), d / "afile" / "x.nc"), "error", ("afile",)))
    cases.append(Case("io.read_json damaged", lambda d: io.read_json(d / "damaged.json"), "error",
                      ("damaged.json",)))
    return cases


def _hand_issue34(model) -> list[Case]:
    """The examples of issue 34 item 9, as the new user called them."""
    import concurrent.futures as cf

    from grainflow import hydro
    from grainflow.md import MDConfig, Simulation, run_ensemble
    from grainflow.theory import kinetics, periodic, phoresis

    cases = [
        Case("issue 34: growth_rates(k='0.1')", lambda d: model.growth_rates("0.1"), "error", ("k",)),
        Case("issue 34: alpha_scan(['0.8', '0.9'])", lambda d: kinetics.alpha_scan(["0.8", "0.9"], 0.1643, 0.028),
             "error", ("alphas",)),
        Case("issue 34: alpha_scan(bogus option)", lambda d: kinetics.alpha_scan([0.8], 0.1643, 0.028, dimension=3),
             "error", ("dimension",)),
        Case("issue 34: speed_scan(xi_over_R='0.1, 1, 10')", lambda d: phoresis.speed_scan("active", "0.1, 1, 10"),
             "error", ("xi_over_R",)),
        Case("issue 34: scan_w0 lengths ('40', 20)", lambda d: hydro.scan_w0(("40", 20.0), model, [0.1],
                                                                             shape=(16, 8)), "error", ("lengths",)),
        Case("issue 34: MDConfig obstacle centre ('10', '5')", lambda d: MDConfig(
            n_particles=40, lengths=(20.0, 10.0), obstacle={"centre": ["10", "5"], "radius": 2.0}), "error",
            ("obstacle centre",)),
        Case("issue 34: speed_scan([])", lambda d: phoresis.speed_scan("active", []), "error", ("xi_over_R",)),
        Case("issue 34: alpha_scan([])", lambda d: kinetics.alpha_scan([], 0.1643, 0.028), "error", ("alphas",)),
        Case("issue 34: scan_w0([])", lambda d: hydro.scan_w0((40.0, 20.0), model, [], shape=(16, 8)), "error",
             ("amplitudes",)),
        Case("issue 34: scan_xi([])", lambda d: periodic.scan_xi(_W2(), (40.0, 20.0), []), "error", ("xis",)),
        Case("issue 34: scan_aspect_ratio([])", lambda d: periodic.scan_aspect_ratio([], xi=3.0), "error",
             ("ratios",)),
        Case("issue 34: two_mode_xi_scan([])", lambda d: periodic.two_mode_xi_scan((40.0, 20.0), []), "error",
             ("xis",)),
        Case("issue 34: scan_aspect_ratio(points_per_length=-5)", lambda d: periodic.scan_aspect_ratio(
            [1.0, 2.0], xi=3.0, points_per_length=-5), "error", ("points_per_length",)),
        Case("issue 34: steady_state n0=5 (beyond close packing)", lambda d: hydro.steady_state(
            0.1 * _W2(), (40.0, 20.0), model, n0=5.0, shape=(16, 8), time_budget=20), "error", ("n0",)),
        Case("issue 34: velocities of a complex W", lambda d: phoresis.velocities(
            lambda r, t, p: (1 + 0.5j) * np.exp(-r) * np.cos(t), radius=1.0, xi=1.0, gamma=1.0, eta=1.0,
            estimate_error=False), "error", ("W", "real")),
        Case("issue 34: velocities({(1.5, 1): w})", lambda d: phoresis.velocities(
            {(1.5, 1): lambda r: np.exp(-r)}, radius=1.0, xi=1.0, gamma=1.0, eta=1.0), "error", ("l", "multipole")),
        Case("issue 34: velocities({(1, 2): w}) |m| > l", lambda d: phoresis.velocities(
            {(1, 2): lambda r: np.exp(-r)}, radius=1.0, xi=1.0, gamma=1.0, eta=1.0), "error", ("|m|", "multipole")),
        Case("issue 34: Simulation.save under /proc", lambda d: Simulation(_small_config(), 3).save(
            "/proc/grainflow/c.ckpt"), "error", ("/proc/grainflow/c.ckpt",)),
        Case("issue 34: MDConfig.from_toml of a binary file", lambda d: MDConfig.from_toml(d / "binary.bin"),
             "error", ("binary.bin",)),
        Case("issue 34: run_ensemble(executor='dask')", lambda d: run_ensemble(
            _small_config(), 1, seed=1, equilibrate=1.0, duration=2.0, executor="dask", progress=False,
            store=d / "ens-dask"), "error", ("executor",), after=_no_new("ens-dask")),
        # what must keep working: a complex-typed W with no imaginary part is a real W
        Case("issue 34: velocities of a complex-typed real W = those of the real W", lambda d: (
            phoresis.velocities(lambda r, t, p: (1 + 0j) * np.exp(-r) * np.cos(t), radius=1.0, xi=1.0, gamma=1.0,
                                eta=1.0, estimate_error=False, lmax=2).V,
            phoresis.velocities(lambda r, t, p: np.exp(-r) * np.cos(t), radius=1.0, xi=1.0, gamma=1.0, eta=1.0,
                                estimate_error=False, lmax=2).V), "ok",
             check=lambda r, d: np.array_equal(r[0], r[1])),
    ]

    def threads(d):
        with cf.ThreadPoolExecutor(1) as pool:
            return run_ensemble(_small_config(), 1, seed=1, equilibrate=1.0, duration=2.0, executor=pool,
                                progress=False)
    cases.append(Case("issue 34: run_ensemble with a ThreadPoolExecutor", threads, "ok",
                      check=lambda r, d: len(r.datasets) == 1, timeout=60))
    return cases


def make_fixtures(d: Path) -> Path:
    import xarray as xr

    d.mkdir(parents=True, exist_ok=True)
    (d / "afile").write_text("a file, not a folder\n")
    (d / "adir").mkdir(exist_ok=True)
    np.savez(d / "foreign.npz", a=np.arange(3), b=np.ones(2))
    (d / "damaged.npy").write_bytes(b"\x93NUMPY\x01\x00garbage")
    (d / "damaged.json").write_text('{"a": 1')
    x = np.linspace(10.0, 0.0, 8, endpoint=False)
    xr.Dataset({"W": (("x", "y"), np.ones((8, 4)))}, coords={"x": x, "y": np.arange(4.0)}).to_netcdf(
        d / "decreasing.nc")
    (d / "binary.bin").write_bytes(bytes(range(256)) * 4)  # no text file: not UTF-8
    (d / "config.toml").write_text('n_particles = 40\nlengths = [20.0, 10.0]\nw0 = 1.0\nblock = 10.0\n')
    np.save(d / "cells.npy", np.zeros((20, 10)))
    (d / "ok.json").write_text('{"a": 1}')
    xr.Dataset({"W": (("x", "y"), np.zeros((20, 10)))}, coords={"x": np.arange(20.0), "y": np.arange(10.0)}
               ).to_netcdf(d / "cells.nc")
    return d


def all_cases() -> list[Case]:
    return _from_specs(_specs()) + _hand()


def table(outcomes: Counter) -> str:
    total = sum(outcomes.values())
    rows = [f"{k:>8s} {outcomes.get(k, 0):5d}" for k in OUTCOMES]
    return "\n".join(["outcome  count", *rows, f"{'total':>8s} {total:5d}"])


def main() -> int:
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        d = make_fixtures(Path(tmp))
        outcomes: Counter = Counter()
        bad = []
        for case in all_cases():
            got, detail = classify(case, d)
            outcomes[got] += 1
            if got not in ("clear", "ok"):
                bad.append(f"{got:8s} {case.name}: {detail}")
        print("\n".join(bad))
        print(table(outcomes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
