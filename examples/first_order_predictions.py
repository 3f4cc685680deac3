"""Issue 36, item 3: the first-order velocity of the held intruder by heat-flux creep
(`theory.phoresis.first_order_velocity`) for every MD point of the issue, computed before the
comparison and written to a JSON record: the pure dipole W1 e^{-r/R} cos(theta) at W1 = +-3, 2.25,
1.5, 0.75 on the bounce-back (no-slip), specular (slip) and diffuse walls; the Janus W0 = +-4, 3
(its part linear in W0 is the dipole p W0, so only it has a first-order velocity); the dipole at
alpha = 0.6 and 0.95 with Delta scaled to the same temperature (test (b)). R = 6, the 24^3 box,
n = 0.2, the Enskog gas, periodic.

    python examples/first_order_predictions.py --out docs/data/phoresis/first_order_predictions.json
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from grainflow.io import write_json
from grainflow.potentials import dipole, janus
from grainflow.theory.phoresis import first_order_velocity

#: (alpha, Delta) pairs at the same steady temperature T = 0.991 (the paper's gas first)
GASES = {0.85: 0.1643, 0.6: 0.42310264029929306, 0.95: 0.05566559712871978}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    rows = []
    cases = [("dipole", w1, b, 0.85) for w1 in (3.0, -3.0, 2.25, 1.5, 0.75) for b in ("no-slip", "slip", "diffuse")]
    cases += [("janus", w0, "no-slip", 0.85) for w0 in (4.0, -4.0, 3.0)]
    cases += [("dipole", 3.0, "no-slip", a) for a in (0.6, 0.95)]
    t0 = time.time()
    for shape, amplitude, boundary, alpha in cases:
        W = dipole(amplitude, 6.0) if shape == "dipole" else janus(amplitude, 1.0, 6.0)
        r = first_order_velocity(W, radius=6.0, box=24.0, alpha=alpha, delta=GASES[alpha], density=0.2,
                                 boundary=boundary)
        rows.append({"potential": shape, "amplitude": amplitude, "boundary": boundary, "alpha": alpha,
                     "delta": GASES[alpha], "V_z": r.velocity[2], "V_z_unbounded": r.velocity_unbounded[2],
                     "slip_coefficient": r.slip_coefficient, "surface_heat_flux_z": r.surface_heat_flux[2],
                     "pressure": r.pressure, "kinetic_share": r.kinetic_share})
        print(f"{shape:6s} {amplitude:+5.2f} {boundary:8s} alpha {alpha:.2f}: V_z = {r.velocity[2]:+.3e}")
    write_json(args.out, {"what": __doc__.splitlines()[0], "computed": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                                   time.gmtime()),
                          "wall_seconds": time.time() - t0, "rows": rows})


if __name__ == "__main__":
    main()
