"""Issue 35, item 3: the O(W^2) flow of Fig. K's W0 = 0.5 boxes re-predicted with the response
measured one mode at a time (`examples/response_scan.py`), through `solve(..., response=)`,
beside the Navier-Stokes prediction (dilute and Enskog) and the kinetic (BGK) response of the
Enskog gas, with the first-Sonine distribution and with MD's own (`grainflow distribution`).
Nothing is fitted: the measured table n1(k) is interpolated in k; a box whose modes lie outside it
is said so.

    python examples/response_repredict.py --scan docs/data/response/response2d \
        --distribution docs/data/response/distribution2d.json
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from grainflow.errors import GrainflowInputError
from grainflow.kinetics import DeltaModel, response
from grainflow.theory.periodic import solve, two_mode_potential

BOXES = ((480.0, 120.0), (960.0, 240.0), (240.0, 60.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scan", type=Path, default=Path("response2d"))
    parser.add_argument("--w0", type=float, default=0.5)
    parser.add_argument("--distribution", type=Path, default=None,
                        help="the homogeneous gas's measured distribution (grainflow distribution --json)")
    args = parser.parse_args()
    distribution = json.loads(args.distribution.read_text()) if args.distribution else None
    rows = sorted((json.loads(p.read_text()) for p in args.scan.glob("M*.json")), key=lambda d: d["k"])
    k = np.array([d["k"] for d in rows])
    n1 = np.array([d["n_response"] for d in rows])
    err = np.array([d["n_response_err"] for d in rows])
    gas = DeltaModel(0.85, 0.1643, 0.028)
    enskog = DeltaModel(0.85, 0.1643, 0.028, pressure="enskog", transport="enskog")
    for L in BOXES:
        W = two_mode_potential(L, args.w0)
        ns = solve(W, L, shape=(64, 16), state=gas.reference_state()).attrs["u_kin"]
        ens = solve(W, L, shape=(64, 16), state=enskog.reference_state()).attrs["u_kin"]
        out = {"lengths": list(L), "k_lambda": [2 * math.pi / Li * gas.mean_free_path for Li in L],
               "enskog_over_ns": ens / ns}
        kinetic = {"kinetic_over_ns": (enskog, None)}
        if distribution is not None:
            md_gas = DeltaModel(0.85, 0.1643, 0.028, pressure="enskog", transport="enskog", a2=distribution["a2"])
            kinetic["kinetic_md_over_ns"] = (md_gas, {p: distribution[f"a{p}"] for p in (3, 4)})
        for key, (model, sonine) in kinetic.items():
            def n1_of(q, model=model, sonine=sonine):
                return response(q, model, sonine=sonine).n1
            out[key] = solve(W, L, shape=(64, 16), state=gas.reference_state(), response=n1_of).attrs["u_kin"] / ns
        try:
            md = solve(W, L, shape=(64, 16), state=gas.reference_state(), response={"k": k, "n1": n1}).attrs["u_kin"]
        except GrainflowInputError as exc:
            out["md_response_over_ns"] = None
            out["why"] = str(exc)
        else:
            # the flow goes with n1(kx) - n1(ky): its error from the bracketing table points
            kx, ky = 2 * math.pi / L[0], 2 * math.pi / L[1]
            difference = np.interp(kx, k, n1) - np.interp(ky, k, n1)
            rel = math.hypot(_interp_err(k, err, kx), _interp_err(k, err, ky)) / abs(difference)
            out.update(md_response_over_ns=md / ns, md_response_over_ns_err=rel * md / ns)
        print(json.dumps(out))


def _interp_err(k: np.ndarray, err: np.ndarray, q: float) -> float:
    i = min(max(int(np.searchsorted(k, q)), 1), len(k) - 1)
    t = (q - k[i - 1]) / (k[i] - k[i - 1])
    return math.hypot((1 - t) * err[i - 1], t * err[i])


if __name__ == "__main__":
    main()
