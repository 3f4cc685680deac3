"""Issue 37, part 1: the optimal W on the nonlinear hydrodynamics, against rms, beside the O(W^2)
optimum, and the rms up to which the O(W^2) design holds.

The box is Fig. K's 960 x 240, the paper's gas (alpha 0.85, Delta 0.1643, n = 0.028), W with
Fourier modes |m_x|, |m_y| <= 2, the hydrodynamics on 64 x 16. At each rms: the hydro optimum
(`optimal_convection_hydro`, u_kin with the net current, as MD measures it), the O(W^2)
optimum's and the two-mode W's nonlinear flows, their gains over the two-mode W, and the O(W^2)
gain. Then `perturbative_validity` (the rms at which the O(W^2) optimum's nonlinear flow falls
below 90 % of its O(W^2) flow), and the build-up time of the two-mode W and of the hydro optimum
at rms 0.5 (`build_up_time`: the conservative march from rest to 1 - 1/e of the steady u_kin).

    python examples/optimal_hydro.py --out docs/data/optimal/hydro_960x240.json

About 1 - 2 hours on one core (`--rms 0.05,0.5,2 --maxiter 8`: ~40 min). It prints and writes one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from grainflow.io import json_safe, write_json
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.optimal import fourier_basis, reference_potential
from grainflow.theory.optimal.hydro import (
    GAIN_RMS,
    build_up_time,
    hydro_gains,
    perturbative_validity,
)

LENGTHS = (960.0, 240.0)
DENSITY = 0.028


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rms", default=",".join(f"{r:g}" for r in GAIN_RMS))
    parser.add_argument("--modes", type=int, default=2)
    parser.add_argument("--maxiter", type=int, default=12)
    parser.add_argument("--nx", type=int, default=64)
    parser.add_argument("--ny", type=int, default=16)
    parser.add_argument("--t-max", type=float, default=3e5, help="the build-up march's longest time")
    parser.add_argument("--build-up-budget", type=float, default=1800.0, help="its wall seconds")
    parser.add_argument("--out", type=Path, default=Path("hydro_960x240.json"))
    args = parser.parse_args()
    gas = DeltaModel(0.85, 0.1643, DENSITY)
    shape = (args.nx, args.ny)
    rms = [float(v) for v in args.rms.split(",")]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    validity = perturbative_validity(LENGTHS, gas, modes=args.modes, shape=shape)
    result: dict = {
        "lengths": list(LENGTHS), "density": DENSITY, "alpha": 0.85, "delta": 0.1643, "modes": args.modes,
        "shape": list(shape), "maxiter": args.maxiter,
        "perturbative_validity_rms": validity["rms"],
        "perturbative_validity_ratios": {f"{k:.6g}": v for k, v in sorted(validity["ratios"].items())},
        "perturbative_validity_currents": {f"{k:.6g}": v for k, v in sorted(validity["currents"].items())},
        "rms": [], "gains": {}, "coefficients_hydro_optimum": [],
    }
    basis = fourier_basis(LENGTHS, args.modes, shape=shape)
    result.update(basis_modes=basis.m.tolist(), basis_kind=basis.kind.tolist())
    # one rms at a time, the record rewritten after each (a long scan keeps what it has done)
    for r in rms:
        scan = hydro_gains(LENGTHS, gas, rms=[r], modes=args.modes, shape=shape, maxiter=args.maxiter)
        result["rms"].append(r)
        for name in scan.data_vars:
            if scan[name].dims == ("rms",):
                result["gains"].setdefault(name, []).append(float(scan[name].values[0]))
        result["gains"].setdefault("mean_flow_hydro_optimum", []).append(
            scan["mean_flow_hydro_optimum"].values[0].tolist())
        result["coefficients_hydro_optimum"].append(scan["coefficients_hydro_optimum"].values[0].tolist())
        result["wall_seconds"] = time.perf_counter() - t0
        write_json(args.out, json_safe(result))
        print(f"rms {r:g} done ({result['wall_seconds']:.0f} s): gain {result['gains']['gain_hydro_optimum'][-1]:.3g}",
              flush=True)
    half = int(np.argmin(np.abs(np.asarray(result["rms"]) - 0.5)))
    c_half = np.asarray(result["coefficients_hydro_optimum"][half])
    # on the search's grid: a strong optimum is beyond 32 x 8 (this step failed there on 2026-12-25)
    build = {"two-mode": build_up_time(0.5 * reference_potential(LENGTHS, "l2", shape), LENGTHS, gas, shape=shape,
                                       chunk=500.0),
             "hydro optimum": build_up_time(basis.field(c_half), LENGTHS, gas, shape=shape, chunk=5000.0,
                                            t_max=args.t_max, time_budget=args.build_up_budget)}
    result["build_up"] = {name: {k: b[k] for k in ("time", "fraction", "u_kin_steady", "mean_flow_steady", "shape",
                                                   "wall_seconds")} | {"times": b["times"], "u_kin": b["u_kin"],
                                                                       "mean_flow_x": b["mean_flow_x"]}
                          for name, b in build.items()}
    result["wall_seconds"] = time.perf_counter() - t0
    text = json.dumps(json_safe(result), indent=1)
    write_json(args.out, json_safe(result))
    print(text if len(text) < 4000 else json.dumps({k: result[k] for k in ("perturbative_validity_rms", "gains",
                                                                          "rms")}, indent=1))
    assert math.isfinite(result["wall_seconds"])


if __name__ == "__main__":
    main()
