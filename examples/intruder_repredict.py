"""Issue 35, item 3: the held intruder's O(W^2) velocity (the Janus W = W0 e^{-r/R}(1 + cos theta),
R = 6, in the 24^3 box of the n = 0.2 gas, no slip, periodic) predicted with the gas's
Navier-Stokes response and with its kinetic response (first-Sonine and MD's own distribution),
each net of the equilibrium structure (`kinetics.thermal_response`) and through its screened form
(`phoresis_md.predict(..., response=)`). Nothing is fitted to MD.

    python examples/intruder_repredict.py --distribution docs/data/response/distribution3d.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from grainflow.kinetics import DeltaModel, response, thermal_response
from grainflow.phoresis_md import GASES, predict
from grainflow.potentials import janus


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--distribution", type=Path, required=True)
    parser.add_argument("--w0", type=float, default=4.0)
    args = parser.parse_args()
    d = json.loads(args.distribution.read_text())
    W = janus(args.w0, 1.0, 6.0)
    common = dict(radius=6.0, box=24.0, alpha=0.85, delta=0.1643, density=0.2, boundary="no-slip")
    base = predict(W, **common)
    k = np.geomspace(1e-3, 3.0, 600)
    density = base.density
    gases = {"kinetic": (DeltaModel(0.85, 0.1643, density, dim=3, **GASES["enskog"]), None),
             "kinetic, MD's F": (DeltaModel(0.85, 0.1643, density, dim=3, a2=d["a2"], **GASES["enskog"]),
                                 {3: d["a3"], 4: d["a4"]})}
    rows = {"navier-stokes": {"V_z": base.velocity[2], "gamma": base.gamma, "xi": base.xi}}
    for name, (gas, sonine) in gases.items():
        p = predict(W, **common, response=thermal_response(response(k, gas, sonine=sonine)))
        rows[name] = {"V_z": p.velocity[2], "gamma": p.gamma, "xi": p.xi, "fit_rms": p.response_fit["rms"],
                      "over_ns": p.velocity[2] / base.velocity[2]}
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
