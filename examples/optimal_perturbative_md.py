"""Issue 37: the O(W^2) optimum of 480 x 120 (modes <= 2, the paper's gas, rms 0.5) in MD on fresh
seeds, 8 x 4e4 after 2000, at 480 x 120 and the same pattern at 240 x 60: the third row of the
findings' table beside the hydrodynamic optimum and the two-mode W.

    python examples/optimal_perturbative_md.py --out runs/optimal_perturbative

About 4 min on one core. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from grainflow.experiments.convection import compare
from grainflow.experiments.optimal_md import fourier_potential
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.optimal import optimal_convection


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("optimal_perturbative"))
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    gas = DeltaModel(0.85, 0.1643, 0.028)
    opt = optimal_convection((480.0, 120.0), modes=2, state=gas.reference_state())
    out: dict = {"gain_perturbative_480": opt.gain}
    for box, seed in (((480.0, 120.0), 2000003), ((240.0, 60.0), 2000005)):
        W = fourier_potential(box, opt.basis_modes, opt.basis_kind, 0.5 * opt.coefficients)
        c = compare(W, box, density=0.028, realisations=8, duration=4e4, equilibrate=2000.0, seed=seed,
                    out=args.out / f"{int(box[0])}", workers=args.workers)
        out[f"{int(box[0])}x{int(box[1])}"] = {
            "u_kin": c.md["u_kin"], "u_kin_err": c.md["u_kin_err"],
            "hydro_u_kin": c.hydro["u_kin"] if c.hydro else None, "perturbative_u_kin": c.u_kin_perturbative,
            "ratio_md_hydro": c.ratio_md_hydro, "ratio_md_hydro_err": c.ratio_md_hydro_err,
            "events": c.events, "wall_seconds": c.wall_seconds, "seed": seed}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
