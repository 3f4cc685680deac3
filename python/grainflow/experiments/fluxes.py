"""The heat flux and the normal-stress difference of the gas's response to one mode of W, measured
in MD (issue 35): W = w0 cos(k x) at +w0 and -w0, as `experiments.response.measure_response`, but
the fields are sampled from the grains' states every `interval` (the engine integrates only the
count, momentum and kinetic energy per cell), binned in slabs along x:

    q_x(x)    = sum over grains in the slab of v_x m v^2/2, per slab volume   (kinetic heat flux)
    P_xx(x), P_perp(x) = sum of m v_x^2, m |v_perp|^2/(D - 1), per slab volume   (kinetic stress)
    j_x(x)    = sum of v_x, per slab volume (zero in the steady state: a check)

With W = W_k cos(k x) the heat flux answers as q = q_k sin(k x) and the stresses as cos(k x); the
parts odd in the sign of w0, per unit w0, are the linear responses (their errors from the
realisations, paired by seed). These are the kinetic (streaming) parts; the collisional
transfer of momentum and energy across the line of centres comes from the engine, summed exactly at
every collision (`grainflow_md::Transfer`: per slab, dp^a r^a and the exchanged energy (dE_j -
dE_i)/2 times r^x, weighted by the line's share of the slab), as q_collisional,
stress_anisotropy_collisional and pressure_xx_collisional.

The theory beside them: the Navier-Stokes q = k (kappa0 T1 + mu0 n1) (Eq. heatfull) and the kinetic
(BGK) response's streaming heat flux and kinetic normal-stress difference (`kinetics.response`).
Each (sign, realisation) is kept as a file in `store` (resumable), seeded seed + realisation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GrainflowInputError
from ..io import json_safe
from ..validation import positive

QUANTITIES = ("count", "jx", "pxx", "pperp", "qx", "energy")


@dataclass
class FluxResponse:
    """The kinetic heat flux and normal-stress difference of one mode's response (module docstring),
    per unit W_k: q (sin k x amplitude of the streaming heat flux), stress_anisotropy (cos k x
    amplitude of P_xx - P_perp, kinetic), pressure_xx (cos amplitude of the kinetic P_xx), the checks
    j (sin amplitude of the mass flux, zero) and n, T from the same samples; the theories beside."""

    dim: int
    lengths: list
    density: float
    mode: int
    k: float
    k_mean_free_path: float
    w0: float
    q_response: float
    q_response_err: float
    stress_anisotropy: float
    stress_anisotropy_err: float
    pressure_xx: float
    pressure_xx_err: float
    j_response: float
    j_response_err: float
    n_response: float
    n_response_err: float
    T_response: float
    T_response_err: float
    theory: dict
    realisations: int
    duration: float
    equilibrate: float
    interval: float
    seed: int
    samples: int
    wall_seconds: float
    alpha: float = 0.85
    delta: float = 0.1643
    events: int = 0
    #: the collisional parts (the engine's line-of-centres transfer per slab, every collision):
    #: q_collisional (sin k x), stress_anisotropy_collisional and pressure_xx_collisional (cos k x);
    #: the momentum balance makes pressure_xx + pressure_xx_collisional = -n0 per unit W
    q_collisional: float = float("nan")
    q_collisional_err: float = float("nan")
    stress_anisotropy_collisional: float = float("nan")
    stress_anisotropy_collisional_err: float = float("nan")
    pressure_xx_collisional: float = float("nan")
    pressure_xx_collisional_err: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import fields

        return json_safe({f.name: getattr(self, f.name) for f in fields(self)})


def sample_slabs(config, seed: int, *, equilibrate: float, duration: float, interval: float) -> dict:
    """One realisation: equilibrate, then every `interval` bin the grains in slabs of one cell along
    x and add, per slab, the count and the sums of v_x, m v_x^2, m |v_perp|^2/(D-1), v_x m v^2/2 and
    m v^2/2 (QUANTITIES). Returns the sums, the number of samples and the events (a worker task)."""
    from ..md import Simulation

    sim = Simulation(config, int(seed))
    sim.run(float(equilibrate), progress=False)
    sim.start_measuring(transfer=True)  # the engine's collisional transfer per slab (every collision)
    grid = config.grid
    nx, h, m, D = grid.shape[0], config.cell_size, config.mass, grid.dim
    sums = np.zeros((len(QUANTITIES), nx))
    steps = int(round(duration / interval))
    for _ in range(steps):
        sim.run(interval, progress=False)
        positions, velocities = sim._engine.state()
        slab = np.minimum((positions[:, 0] // h).astype(int), nx - 1)
        v2 = np.sum(velocities**2, axis=1)
        vx = velocities[:, 0]
        perp = (v2 - vx**2) / (D - 1)
        for q, weights in enumerate((None, vx, m * vx**2, m * perp, vx * 0.5 * m * v2, 0.5 * m * v2)):
            sums[q] += np.bincount(slab, weights=weights, minlength=nx)
    m = sim.measured()
    transfer = np.stack([m[f"transfer_stress_{a}"] for a in grid.axes] + [m["transfer_heat_x"]])
    return {"sums": sums, "samples": steps, "events": int(sim.events), "seed": int(seed), "transfer": transfer,
            "measured_time": float(m["time"])}


def _profiles(result: dict, config) -> dict[str, np.ndarray]:
    """The slab averages: densities per unit volume of each sampled sum, n and T."""
    grid = config.grid
    volume = config.cell_size * math.prod(grid.lengths[1:])
    s = result["sums"] / (result["samples"] * volume)
    count, jx, pxx, pperp, qx, energy = s
    with np.errstate(invalid="ignore", divide="ignore"):
        T = 2.0 / grid.dim * energy / count  # the sampled kinetic temperature (no flow: j = 0)
    out = {"n": count, "jx": jx, "pxx": pxx, "pperp": pperp, "anisotropy": pxx - pperp, "qx": qx, "T": T}
    if result.get("transfer") is not None:
        # the collisional transfer: per slab volume and measured time (`grainflow_md::Transfer`)
        c = np.asarray(result["transfer"]) / (float(result["measured_time"]) * volume)
        D = grid.dim
        out["pxx_c"], out["qx_c"] = c[0], c[D]
        out["anisotropy_c"] = c[0] - c[1:D].mean(axis=0)
    return out


def measure_fluxes(lengths, *, density: float, mode: int = 10, w0: float = 0.2, alpha: float = 0.85,
                   delta: float = 0.1643, realisations: int = 4, duration: float = 2e4, interval: float = 2.0,
                   equilibrate: float | None = None, seed: int = 0, executor=None, workers: int | None = None,
                   store=None) -> FluxResponse:
    """The streaming heat flux and normal-stress difference of the response to W = w0 cos(2 pi mode x/Lx)
    (module docstring): `realisations` per sign, each `duration` sampled every `interval` after
    `equilibrate` (None: max(1000, 3/(nu k^2)), as `measure_response`)."""
    import concurrent.futures as cf

    from ..io import prepare_output_folder, read_npz_or_none, write_npz
    from ..md import MDConfig
    from ..md.ensemble import _default_executor
    from ..theory.kinetics import DeltaModel
    from ..validation import ensemble_run, finite, integer, lengths_for
    from .modes import _cosine, _elastic_dilute, _mean_err, odd_even
    from .phoresis import GASES, is_equilibrium

    L = lengths_for("lengths", lengths)
    D = len(L)
    density, interval = positive("density", density), positive("interval", interval)
    mode = integer("mode", mode, minimum=1)
    w0 = finite("w0", w0)
    if w0 == 0:
        raise GrainflowInputError("w0 = 0: there is no response to measure")
    duration = ensemble_run(realisations, duration, 0.0 if equilibrate is None else equilibrate, seed)
    if duration < interval:
        raise GrainflowInputError(f"duration {duration} is shorter than one interval {interval}")
    cells_x = int(round(L[0]))
    if 2 * mode >= cells_x / 2:
        raise GrainflowInputError(f"mode {mode} needs 4 x mode < {cells_x} slabs along x")
    n_particles = int(round(density * math.prod(L)))
    n0 = n_particles / math.prod(L)
    k = 2 * math.pi * mode / L[0]
    if is_equilibrium(alpha, delta):
        eta, mean_free_path = _elastic_dilute(n0, D)  # the elastic control: T = T_init = 1
    else:
        model = DeltaModel(alpha, delta, n0, dim=D)
        eta, mean_free_path = model.eta0, model.mean_free_path
    tau = 1.0 / (eta / n0 * k * k)
    equilibrate_used = max(1000.0, 3.0 * tau) if equilibrate is None else float(equilibrate)
    folder = prepare_output_folder(store, name="store")
    t0 = time.perf_counter()
    configs = {name: MDConfig(n_particles=n_particles, lengths=L, alpha=alpha, delta=delta,
                              potential=_cosine(sign * w0, k), block=duration)
               for sign, name in ((1.0, "plus"), (-1.0, "minus"))}
    results: dict[tuple[str, int], dict] = {}
    todo = []
    for name in configs:
        for r in range(int(realisations)):
            path = Path(folder) / name / f"realisation_{r:03d}.npz" if folder else None
            stored = read_npz_or_none(path) if path else None
            if stored is not None and int(stored["seed"]) == seed + r and float(stored["duration"]) == duration \
                    and float(stored["interval"]) == interval and float(stored["equilibrate"]) == equilibrate_used \
                    and "transfer" in stored:
                results[(name, r)] = {"sums": stored["sums"], "samples": int(stored["samples"]),
                                      "events": int(stored["events"]), "seed": int(stored["seed"]),
                                      "transfer": stored["transfer"], "measured_time": float(stored["measured_time"])}
            else:
                todo.append((name, r, path))
    if todo:
        own = executor is None
        pool: cf.Executor = executor if executor is not None else _default_executor(workers)
        try:
            futures = {pool.submit(sample_slabs, configs[name], seed + r, equilibrate=equilibrate_used,
                                   duration=duration, interval=interval): (name, r, path) for name, r, path in todo}
            for future in cf.as_completed(futures):
                name, r, path = futures[future]
                res = future.result()
                results[(name, r)] = res
                if path is not None:  # nothing finished is lost: one file per realisation
                    write_npz(path, sums=res["sums"], samples=res["samples"], events=res["events"], seed=res["seed"],
                              transfer=res["transfer"], measured_time=res["measured_time"], duration=duration,
                              interval=interval, equilibrate=equilibrate_used)
        finally:
            if own:
                pool.shutdown(cancel_futures=True)
    x = (np.arange(cells_x) + 0.5) * L[0] / cells_x
    cos, sin = np.cos(k * x), np.sin(k * x)
    amplitudes: dict[str, dict[str, list]] = {name: {} for name in configs}
    for (name, _r), res in sorted(results.items()):
        p = _profiles(res, configs[name])
        amp = amplitudes[name]
        for key, basis in (("n", cos), ("T", cos), ("pxx", cos), ("anisotropy", cos), ("qx", sin), ("jx", sin),
                           ("pxx_c", cos), ("anisotropy_c", cos), ("qx_c", sin)):
            amp.setdefault(key, []).append(2.0 / cells_x * float(np.sum(p[key] * basis)))
    numbers: dict[str, float] = {}
    for key, out in (("n", "n_response"), ("T", "T_response"), ("pxx", "pressure_xx"),
                     ("anisotropy", "stress_anisotropy"), ("qx", "q_response"), ("jx", "j_response"),
                     ("pxx_c", "pressure_xx_collisional"), ("anisotropy_c", "stress_anisotropy_collisional"),
                     ("qx_c", "q_collisional")):
        odd, _ = odd_even(np.asarray(amplitudes["plus"][key]), np.asarray(amplitudes["minus"][key]), w0)
        numbers[out], numbers[f"{out}_err"] = _mean_err(odd)
    theory = flux_theory(k, alpha=alpha, delta=delta, density=n0, dim=D, gases=GASES)
    samples = sum(res["samples"] for res in results.values())
    return FluxResponse(dim=D, lengths=list(L), density=n0, mode=mode, k=k, k_mean_free_path=k * mean_free_path,
                        w0=w0, theory=theory, realisations=int(realisations), duration=duration,
                        equilibrate=equilibrate_used, interval=interval, seed=int(seed), samples=int(samples),
                        wall_seconds=time.perf_counter() - t0, alpha=float(alpha), delta=float(delta),
                        events=int(sum(res["events"] for res in results.values())), **numbers)


def flux_theory(k: float, *, alpha: float, delta: float, density: float, dim: int, gases: dict,
                sonine: dict | None = None, a2: float | None = None) -> dict:
    """Per gas, the Navier-Stokes heat flux k (kappa0 T1 + mu0 n1) and the kinetic response's streaming
    heat flux and kinetic normal-stress difference at k, per unit W_k (the elastic gas at T = 1:
    equilibrium, no flux, no stress difference)."""
    from ..theory.kinetics import DeltaModel
    from ..theory.response import ElasticGas, response
    from .phoresis import is_equilibrium

    out = {}
    for gas, options in gases.items():
        model: ElasticGas | DeltaModel
        if is_equilibrium(alpha, delta):
            model = ElasticGas(density, 1.0, dim=dim, pressure=options["pressure"], transport=options["transport"])
        else:
            model = DeltaModel(alpha, delta, density, dim=dim, a2=a2, **options)
        ns = response([k], model, closure="navier-stokes")
        kin = response([k], model, sonine=sonine)
        out[gas] = {"q": float(ns.q[0]), "q_kinetic": float(kin.q[0]),
                    "q_kinetic_streaming": float(kin.q[0] - kin.q_collisional[0]),
                    "stress_anisotropy_kinetic": float(kin.stress_anisotropy[0]),
                    "n_response_kinetic": float(kin.n1[0]), "T_response_kinetic": float(kin.T1[0])}
    return out


def transport_fit(k, n1, T1, q, q_err, *, n0: float, dim: int) -> dict:
    """The transport coefficients that MD's response obeys: a weighted least-squares fit of the
    Navier-Stokes heat flux q/k = kappa T1 + mu n1 (Eq. heatfull, per unit W_k) to the measured
    (k, n1, T1, q +- q_err) of several modes, with the fit's errors (from q_err; n1 and T1 are 10 -
    100 times more precise) and chi^2 per degree of freedom; and, mode by mode, the cooling slope the
    energy balance k q = -(D/2) n0 G_T T1 (G_n = 0) implies, G_T = -k q/((D/2) n0 T1)."""
    from ..validation import numbers

    k, n1, T1, q, q_err = (numbers(name, v) for name, v in
                           (("k", k), ("n1", n1), ("T1", T1), ("q", q), ("q_err", q_err)))
    if len({a.size for a in (k, n1, T1, q, q_err)}) != 1:
        raise GrainflowInputError("k, n1, T1, q and q_err must have one value per mode each")
    if k.size < 2:
        raise GrainflowInputError("two coefficients need at least two modes")
    if np.any(q_err <= 0) or np.any(k <= 0):
        raise GrainflowInputError("k and q_err must be positive")
    sigma = q_err / k  # the error of q/k
    A = np.column_stack([T1, n1]) / sigma[:, None]
    b = q / k / sigma
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    residual = b - A @ coef
    dof = max(k.size - 2, 1)
    return {"kappa": float(coef[0]), "kappa_err": float(math.sqrt(cov[0, 0])), "mu": float(coef[1]),
            "mu_err": float(math.sqrt(cov[1, 1])), "correlation": float(cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1])),
            "chi2_per_dof": float(residual @ residual / dof), "modes": int(k.size),
            "G_T_energy_balance": (-k * q / (dim / 2 * n0 * T1)).tolist()}
