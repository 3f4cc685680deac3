"""Issue 30's MD check: does the optimal W flow more than the two-mode W of the same rms, by the
gain the O(W^2) theory predicts?

The box is Fig. K's 960 x 240 at W0 = 0.5, where MD/O(W0^2) = 0.94 +- 0.18 for the two-mode W.
The gas is the paper's (alpha 0.85, Delta 0.1643, n = 0.028). Both W have rms 0.5. The optimal W
is `optimal_convection(..., modes=2, state=the gas)`. Each W is one `compare(W, lengths, ...)`
call (issue 34): MD projected on that W's own predicted flow through the one estimator, so that
`ratio_md_perturbative` = 1 means MD = theory, beside the nonlinear hydrodynamics of the same W.
Both use the same equilibration (6600, measured for this box by Fig. K's pilots) and the same
realisations x duration.

    python examples/optimal_md_check.py --realisations 16 --duration 6e4 --out /tmp/optimal_md

Resumable (one store per W). It prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from grainflow.experiments.convection import compare
from grainflow.experiments.optimal_md import fourier_potential
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.optimal import optimal_convection
from grainflow.theory.periodic import two_mode_potential

LENGTHS = (960.0, 240.0)
DENSITY = 0.028
RMS = 0.5            # the two-mode W0 = 0.5 has rms 0.5
EQUILIBRATE = 6600.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--realisations", type=int, default=16)
    parser.add_argument("--duration", type=float, default=6e4)
    parser.add_argument("--modes", type=int, default=2)
    parser.add_argument("--seed", type=int, default=31)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--out", type=Path, default=Path("optimal_md"))
    args = parser.parse_args()
    gas = DeltaModel(0.85, 0.1643, DENSITY)
    state = gas.reference_state()
    opt = optimal_convection(LENGTHS, modes=args.modes, state=state)
    # the band-limited W at any point (the same series experiments.optimal_md evaluates)
    optimal_W = fourier_potential(LENGTHS, opt.basis_modes, opt.basis_kind, RMS * opt.coefficients)

    potentials = {"two-mode": two_mode_potential(LENGTHS, RMS), "optimal": optimal_W}
    result: dict = {"lengths": list(LENGTHS), "density": DENSITY, "rms_W": RMS, "modes": args.modes,
                    "predicted_gain": opt.gain, "realisations": args.realisations, "duration": args.duration,
                    "equilibrate": EQUILIBRATE}
    for k, (name, W) in enumerate(potentials.items()):
        c = compare(W, LENGTHS, density=DENSITY, realisations=args.realisations, duration=args.duration,
                    equilibrate=EQUILIBRATE, seed=args.seed + k, out=args.out / name, workers=args.workers)
        md = c.md
        result[name] = {"u_kin_theory": c.u_kin_perturbative, "u_kin_md": md["u_kin"], "u_kin_md_err": md["u_kin_err"],
                        "amplitude_md_over_theory": c.ratio_md_perturbative,
                        "amplitude_md_over_theory_err": c.ratio_md_perturbative_err,
                        "amplitude_md_over_hydro": c.ratio_md_hydro, "amplitude_md_over_hydro_err": c.ratio_md_hydro_err,
                        "effective_samples": md["mode_amplitude_effective_samples"],
                        "u_kin_md_along_theory": md["u_kin_mode"], "u_kin_md_along_theory_err": md["u_kin_mode_err"],
                        "events": c.events, "wall_seconds": c.wall_seconds, "max_abs_W": c.potential["max_abs"]}
    a, b = result["optimal"], result["two-mode"]
    gain = a["u_kin_md_along_theory"] / b["u_kin_md_along_theory"]
    rel = math.hypot(a["u_kin_md_along_theory_err"] / a["u_kin_md_along_theory"],
                     b["u_kin_md_along_theory_err"] / b["u_kin_md_along_theory"])
    result.update(measured_gain_along_theory=gain, measured_gain_along_theory_err=abs(gain) * rel)
    if a["u_kin_md"] > 0 and b["u_kin_md"] > 0:  # both resolved above their noise
        g = a["u_kin_md"] / b["u_kin_md"]
        result.update(measured_gain_u_kin=g, measured_gain_u_kin_err=g * math.hypot(
            a["u_kin_md_err"] / a["u_kin_md"], b["u_kin_md_err"] / b["u_kin_md"]))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
