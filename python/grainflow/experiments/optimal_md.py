"""MD in the loop (issue 37, part 2): maximise the MD flow itself over the band-limited W of a
given rms, with CMA-ES, each evaluation one `compare` run of that W.

    r = optimal_md((480, 120), rms=0.5, generations=6, realisations=4, duration=2e4, out="runs/optimal_md")
    print(r.winner["gain"], r.to_dict()["history"][-1])

Why CMA-ES (`cma`, N. Hansen's pycma): the search space has (2 modes + 1)^2 - 1 = 24
dimensions; a Gaussian-process surrogate needs many more evaluations than a few hundred to
model 24 dimensions, while CMA-ES needs no model, is invariant to any monotone rescaling of
the objective and to rotations of the coefficients, averages the MD noise over its
population (the recombination weights), and has an ask/tell interface that replays
deterministically from its seed, which makes the loop resumable from its stored evaluations.
Each evaluation's error (the ensemble's, between realisations) is stored with it and used
where a choice is made on noisy values: the winner is the evaluation with the largest lower
bound u_kin - 2 err, never the largest value, and it is then re-measured on fresh seeds (the
optimiser's own value is biased upward by selection).

The search: W = rms * sum_j c_j phi_j / |c| on the basis of `theory.optimal.fourier_basis`
(rms W = rms exactly), sampled by `compare` at the MD cell centres. The starts are the
hydrodynamic optimum (`theory.optimal.hydro.optimal_convection_hydro`) and the two-mode W; the
better-measured one is CMA-ES's mean, with step `sigma0` on the unit sphere. Objective:
-u_kin (noise-corrected, MD's `md.u_kin`) over the two-mode W's measured u_kin.

Each W's flow builds up on its own time (a nearly one-dimensional W that pumps a current can
take 1e5): every candidate's build-up time comes from the hydrodynamic march
(`theory.optimal.hydro.build_up_time`, 32 x 8), and its MD equilibrates for `build_up_factor`
times that (at least `equilibrate`, at most `max_equilibrate`), or the optimiser ranks
transients. Resumable: every evaluation is stored (`evaluations.json`, atomically, with the
MD store of each under `eval_NNNN/`); a rerun with the same arguments replays CMA-ES and
continues. Files: `evaluations.json`, `optimal_md.json` (the result), `starts.json`.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import GrainflowInputError
from ..io import check_output_folder, json_safe, prepare_output_folder, write_json
from ..validation import integer, positive, seed_value

#: the lower confidence bound that picks the winner: u_kin - WINNER_SIGMAS err
WINNER_SIGMAS = 2.0
#: the seed offset of the fresh-seed verification (never used by the search)
FRESH_SEED_OFFSET = 1_000_003


@dataclass
class OptimalMD:
    """The MD-in-the-loop search and its fresh-seed verification (JSON form: `to_dict()`)."""

    lengths: tuple[float, ...]
    rms: float
    modes: int
    evaluations: list[dict] = field(repr=False)
    winner: dict
    two_mode: dict
    verification: dict | None
    settings: dict
    seconds: float = 0.0

    @classmethod
    def load(cls, path) -> OptimalMD:
        """An `optimal_md.json` (its history stands in for the evaluations)."""
        try:
            d = json.loads(Path(path).read_text())
            return cls(tuple(d["lengths"]), d["rms"], d["modes"], d["history"], d["winner"], d["two_mode"],
                       d["verification"], d["settings"], d.get("seconds", 0.0))
        except (OSError, ValueError, KeyError) as exc:
            raise GrainflowInputError(f"{path} is not an optimal_md.json: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        history = [{"index": e["index"], "label": e["label"], "u_kin": e["u_kin"], "u_kin_err": e["u_kin_err"],
                    "gain": e.get("gain"), "equilibrate": e["equilibrate"], "build_up": e["build_up"]}
                   for e in self.evaluations]
        return json_safe({"lengths": list(self.lengths), "rms": self.rms, "modes": self.modes,
                          "winner": self.winner, "two_mode": self.two_mode, "verification": self.verification,
                          "history": history, "settings": self.settings, "seconds": self.seconds,
                          "grainflow_version": __version__})


def fourier_potential(lengths, modes_m, kinds, coefficients) -> Callable:
    """W(x, y) = sum_j c_j sqrt(2) cos|sin(k_j . x): the band-limited W of `fourier_basis`
    at any point (compare samples it at the MD cell centres)."""
    k = 2 * np.pi * np.asarray(modes_m, dtype=float) / np.asarray(lengths, dtype=float)
    c = np.asarray(coefficients, dtype=float)
    kinds = np.asarray(kinds)

    def W(*X):
        out = np.zeros(np.broadcast(*X).shape)
        for kj, cj, kind in zip(k, c, kinds, strict=True):
            phase = sum(ki * xi for ki, xi in zip(kj, X, strict=True))
            out = out + cj * math.sqrt(2) * (np.cos(phase) if kind == 0 else np.sin(phase))
        return out
    return W


def _mean_md_flow(folder: Path) -> list[float] | None:
    """The MD gas's density-weighted mean flow (net current) from a compare folder's fields."""
    import xarray as xr

    path = folder / "fields.nc"
    if not path.exists():
        return None
    with xr.open_dataset(path) as ds:
        n = ds["md_n"].values
        return [float(ds[f"md_j{a}"].values.sum() / n.sum()) for a in "xy"]


def _key(c: np.ndarray) -> str:
    return hashlib.sha256(np.round(np.asarray(c, dtype=float), 12).tobytes()).hexdigest()[:16]


class _Store:
    """evaluations.json: every finished evaluation, keyed by its coefficients."""

    def __init__(self, folder: Path, settings: dict):
        self.folder, self.path = folder, folder / "evaluations.json"
        self.evaluations: list[dict] = []
        if self.path.exists():
            try:
                old = json.loads(self.path.read_text())
            except (OSError, ValueError) as exc:
                raise GrainflowInputError(f"{self.path} is damaged or not an optimal-md store: {exc}") from None
            # more generations continue the same search: every other setting must match
            same = {k: v for k, v in json_safe(settings).items() if k != "generations"}
            if {k: v for k, v in old.get("settings", {}).items() if k != "generations"} != same:
                raise GrainflowInputError(f"{self.path} was written with other settings ({old.get('settings')}); "
                                          "use another --out or the same arguments")
            self.evaluations = old["evaluations"]
        self.settings = settings

    def find(self, c: np.ndarray) -> dict | None:
        key = _key(c)
        return next((e for e in self.evaluations if e["key"] == key), None)

    def add(self, record: dict) -> None:
        self.evaluations.append(record)
        write_json(self.path, {"settings": self.settings, "evaluations": self.evaluations})


def optimal_md(lengths=(480.0, 120.0), *, rms: float = 0.5, modes: int = 2, alpha: float = 0.85,
               delta: float = 0.1643, density: float = 0.028, generations: int = 6, popsize: int | None = None,
               sigma0: float = 0.25, realisations: int = 4, duration: float = 2e4, equilibrate: float = 2000.0,
               build_up_factor: float = 3.0, max_equilibrate: float = 1e5, seed: int = 0, out=None,
               workers: int | None = None, verify: bool = True, verify_realisations: int | None = None,
               verify_duration: float | None = None, second_box=None,
               hydro_shape=(64, 16), hydro_maxiter: int = 12, start_coefficients=None, build_up_shape=(32, 8),
               progress: Callable[[str], None] | None = None) -> OptimalMD:
    """CMA-ES over W of rms `rms` on the MD flow (module docstring). `generations` of
    `popsize` (CMA-ES's default 4 + 3 ln 24 = 13) evaluations, each `realisations` x
    `duration` after the measured build-up; then the winner and the two-mode W re-measured
    on fresh seeds with `verify_realisations` (default 2 x realisations) x `verify_duration`
    (default duration), at `lengths` and at `second_box` (if given: the same integer modes,
    so the same pattern scaled); `verify=False` skips that.
    `start_coefficients` replaces the hydrodynamic optimum as the first start (basis order
    of `fourier_basis(lengths, modes)`); `build_up_shape` is the march's grid. `progress(text)`
    gets a line per step. Eqs. (ukin), (contfull) - (Gfull)."""
    import cma

    from ..theory.kinetics import DeltaModel
    from ..theory.optimal import fourier_basis, reference_potential
    from ..theory.optimal.hydro import build_up_time, optimal_convection_hydro
    from .convection import compare

    t0 = time.perf_counter()
    if len(lengths) != 2:
        raise GrainflowInputError(f"lengths must be (Lx, Ly) (2D, the hydrodynamic build-up is 2D), got {lengths!r}")
    L = (positive("lengths[0]", lengths[0]), positive("lengths[1]", lengths[1]))
    rms, sigma0 = positive("rms", rms), positive("sigma0", sigma0)
    duration, equilibrate = positive("duration", duration), positive("equilibrate", equilibrate)
    build_up_factor, max_equilibrate = positive("build_up_factor", build_up_factor), positive("max_equilibrate",
                                                                                              max_equilibrate)
    generations = integer("generations", generations, minimum=0)
    realisations = integer("realisations", realisations, minimum=3)
    verify_realisations = integer("verify_realisations", verify_realisations if verify_realisations is not None
                                  else 2 * realisations, minimum=3)
    seed = seed_value("seed", seed)
    verify_duration = positive("verify_duration", verify_duration if verify_duration is not None else duration)
    if second_box is not None and (len(second_box) != 2 or not all(positive("second_box", v) for v in second_box)):
        raise GrainflowInputError(f"second_box must be (Lx, Ly), got {second_box!r}")
    if out is None:
        raise GrainflowInputError("out is required: the loop stores every evaluation there (resumable)")
    check_output_folder(out, name="out")
    gas = DeltaModel(alpha, delta, density)
    basis = fourier_basis(L, modes, shape=(32, 8))
    folder = prepare_output_folder(out)
    assert folder is not None
    settings = {"lengths": list(L), "rms": rms, "modes": modes, "alpha": alpha, "delta": delta, "density": density,
                "generations": generations, "popsize": popsize, "sigma0": sigma0, "realisations": realisations,
                "duration": duration, "equilibrate": equilibrate, "build_up_factor": build_up_factor,
                "max_equilibrate": max_equilibrate, "seed": seed, "hydro_shape": list(hydro_shape),
                "build_up_shape": list(build_up_shape)}
    store = _Store(folder, settings)
    say = progress or (lambda _msg: None)

    def measure(c_unit: np.ndarray, label: str, *, box=L, run_seed: int | None = None, n_real=realisations,
                sub: str | None = None, run_duration: float = duration) -> dict:
        c_unit = c_unit / np.linalg.norm(c_unit)
        found = store.find(c_unit) if sub is None else None
        if found is not None:
            return found
        index = len(store.evaluations)
        b = _build_up(box, c_unit)
        built = b["time"] if b["time"] is not None else max_equilibrate
        eq = float(min(max(equilibrate, build_up_factor * built), max_equilibrate))
        s = seed + 7919 * index if run_seed is None else run_seed
        name = sub or f"eval_{index:04d}"
        say(f"{name} ({label}): build-up {built:.4g}, equilibrate {eq:.4g}, {n_real} x {run_duration:g}")
        c = compare(fourier_potential(box, basis.m, basis.kind, rms * c_unit), box, alpha=alpha, delta=delta,
                    density=density, realisations=n_real, duration=run_duration, equilibrate=eq, seed=s,
                    out=folder / name, workers=workers)
        md = c.md
        record = {"index": index, "key": _key(c_unit), "label": label, "coefficients": c_unit.tolist(),
                  "lengths": list(box), "seed": s, "realisations": n_real, "duration": run_duration, "equilibrate": eq,
                  "build_up": b["time"], "build_up_u_kin_steady": b["u_kin_steady"],
                  "u_kin": md["u_kin"], "u_kin_err": md["u_kin_err"], "events": c.events,
                  "wall_seconds": c.wall_seconds,
                  "u_kin_hydro": c.hydro.get("u_kin") if c.hydro is not None else None,
                  # the flow along the hydrodynamic field of this W (a far smaller error than u_kin's
                  # when the flow is below the noise) and the net current
                  "hydro_field_amplitude": md.get("hydro_field_amplitude"),
                  "hydro_field_amplitude_err": md.get("hydro_field_amplitude_err"),
                  "u_kin_mode": md.get("u_kin_mode"), "u_kin_mode_err": md.get("u_kin_mode_err"),
                  "mean_flow": _mean_md_flow(folder / name)}
        if sub is None:
            store.add(record)
        say(f"{name}: u_kin = {md['u_kin']:.4g} +- {md['u_kin_err']:.2g}")
        return record

    def _build_up(box, c_unit) -> dict:
        """The march's build-up time on build_up_shape, on a grid twice as fine if W is too
        strong for it, else none (then the MD equilibrates max_equilibrate)."""
        from ..hydro import SolverError

        grid = tuple(build_up_shape)
        for _ in range(2):
            try:
                W_grid = fourier_basis(box, modes, shape=grid).field(rms * c_unit)
                return build_up_time(W_grid, box, gas, shape=grid, chunk=min(max(box[0], 500.0), max_equilibrate),
                                     t_max=max_equilibrate, time_budget=600.0)
            except (GrainflowInputError, SolverError) as exc:
                reason = str(exc)
                grid = (2 * grid[0], 2 * grid[1])
        say(f"no build-up time ({reason[:120]}): equilibrating {max_equilibrate:g}")
        return {"time": None, "u_kin_steady": None, "failed": reason}

    # the starts
    c_two = basis.coefficients_of(reference_potential(L, "l2", (32, 8)))
    starts_path = folder / "starts.json"
    if start_coefficients is not None:
        c_hydro = np.asarray(start_coefficients, dtype=float)
        if c_hydro.shape != (basis.size,):
            raise GrainflowInputError(f"start_coefficients must be {basis.size} numbers (the basis of modes "
                                      f"<= {modes}), got shape {c_hydro.shape}")
    elif starts_path.exists():
        c_hydro = np.asarray(json.loads(starts_path.read_text())["hydro_optimum"], dtype=float)
    else:
        say("the hydrodynamic optimum (start)")
        h = optimal_convection_hydro(L, gas, rms=rms, modes=modes, shape=hydro_shape, maxiter=hydro_maxiter)
        c_hydro = np.asarray(h.coefficients, dtype=float)
        write_json(starts_path, {"hydro_optimum": c_hydro.tolist(), "hydro_gain": h.gain, "rms": rms})
    two = measure(c_two, "the two-mode W")
    hyd = measure(c_hydro, "the hydrodynamic optimum")
    reference = max(two["u_kin"], 1e-300)
    x0 = np.asarray(hyd["coefficients"] if hyd["u_kin"] >= two["u_kin"] else two["coefficients"])
    options: dict[str, Any] = {"seed": seed + 1, "verbose": -9, "maxiter": max(generations, 1)}
    if popsize is not None:
        options["popsize"] = integer("popsize", popsize, minimum=2)
    es = cma.CMAEvolutionStrategy(x0, sigma0, options)
    for g in range(generations):
        candidates = es.ask()
        values = []
        for j, x in enumerate(candidates):
            rec = measure(np.asarray(x), f"generation {g + 1}, candidate {j + 1}")
            values.append(-rec["u_kin"] / reference)
        es.tell(candidates, values)
        say(f"generation {g + 1}: best {-min(values):.3g} x the two-mode W")
    evaluations = store.evaluations
    for e in evaluations:
        e["gain"] = e["u_kin"] / reference
    winner = max(evaluations, key=lambda e: e["u_kin"] - WINNER_SIGMAS * e["u_kin_err"])
    verification = None
    if verify:
        verification = {}
        boxes = [("box", L)] + ([("second_box", tuple(float(v) for v in second_box))] if second_box else [])
        for tag, box in boxes:
            fresh = seed + FRESH_SEED_OFFSET + (0 if tag == "box" else 17)
            w = measure(np.asarray(winner["coefficients"]), "winner, fresh seeds", box=box, run_seed=fresh,
                        n_real=verify_realisations, sub=f"verify_{tag}_winner", run_duration=verify_duration)
            t = measure(c_two, "two-mode W, fresh seeds", box=box, run_seed=fresh + 1, n_real=verify_realisations,
                        sub=f"verify_{tag}_two_mode", run_duration=verify_duration)
            gain = w["u_kin"] / t["u_kin"] if t["u_kin"] > 0 else None
            err = (abs(gain) * math.hypot(w["u_kin_err"] / w["u_kin"], t["u_kin_err"] / t["u_kin"])
                   if gain is not None and w["u_kin"] > 0 else None)
            verification[tag] = {"lengths": list(box), "winner": w, "two_mode": t, "gain": gain, "gain_err": err,
                                 "seed": fresh}
    result = OptimalMD(L, rms, modes, evaluations, winner, two, verification, settings, time.perf_counter() - t0)
    write_json(folder / "optimal_md.json", result.to_dict())
    return result


def ship_winner(result: OptimalMD, folder) -> tuple[Path, Path]:
    """Write the verified winner as `W_<Lx>x<Ly>.npy` (its values at the MD cell centres, unit
    cells: `compare --potential W.npy --potential-grid cells`) and `W_<Lx>x<Ly>.json` (the
    protocol that verified it: equilibrate, duration, realisations, seed, the measured gain
    and its error, at the box and the second box, and the command that re-measures it).
    Refuses a result without a fresh-seed verification."""
    if not result.verification or "box" not in result.verification:
        raise GrainflowInputError("the result has no fresh-seed verification: run optimal_md with verify=True")
    Lx, Ly = result.lengths
    nx, ny = int(round(Lx)), int(round(Ly))
    if not (abs(nx - Lx) < 1e-9 and abs(ny - Ly) < 1e-9):
        raise GrainflowInputError(f"the box {result.lengths} is not a whole number of unit cells")
    from ..theory.optimal import fourier_basis

    basis = fourier_basis(result.lengths, result.modes, shape=(8, 8))
    c = result.rms * np.asarray(result.winner["coefficients"], dtype=float)
    x = (np.arange(nx) + 0.5)[:, None] * np.ones((1, ny))
    y = (np.arange(ny) + 0.5)[None, :] * np.ones((nx, 1))
    W = fourier_potential(result.lengths, basis.m, basis.kind, c)(x, y)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem = folder / f"W_{nx}x{ny}"
    npy = stem.with_suffix(".npy")
    tmp = npy.with_name(npy.name + ".tmp.npy")
    np.save(tmp, W)
    tmp.replace(npy)
    v = result.verification["box"]
    protocol = {
        "lengths": [Lx, Ly], "rms": result.rms, "modes": result.modes, "potential_grid": "cells",
        "max_abs_W": float(np.abs(W).max()), "rms_W_cells": float(np.sqrt(np.mean(W * W))),
        "coefficients": list(map(float, c)), "basis": "sqrt(2) cos|sin(2 pi m.x/L), theory.optimal.fourier_basis",
        "equilibrate": v["winner"]["equilibrate"], "duration": v["winner"]["duration"],
        "realisations": v["winner"]["realisations"], "seed": v["winner"]["seed"],
        "gain": v["gain"], "gain_err": v["gain_err"], "u_kin": v["winner"]["u_kin"],
        "u_kin_err": v["winner"]["u_kin_err"], "u_kin_two_mode": v["two_mode"]["u_kin"],
        "u_kin_two_mode_err": v["two_mode"]["u_kin_err"], "two_mode_seed": v["two_mode"]["seed"],
        "second_box": result.verification.get("second_box"), "settings": result.settings,
        "command": (f"grainflow compare --potential {npy.name} --potential-grid cells --lx {Lx:g} --ly {Ly:g} "
                    f"--density {result.settings['density']:g} --realisations {v['winner']['realisations']} "
                    f"--duration {v['winner']['duration']:g} --equilibrate {v['winner']['equilibrate']:g} "
                    f"--seed {v['winner']['seed']}"),
        "grainflow_version": __version__}
    js = stem.with_suffix(".json")
    write_json(js, protocol)
    return npy, js
