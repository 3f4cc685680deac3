"""SHA-256 fingerprints of MD trajectories: positions, velocities, the measured integrals
and the event counts after a fixed run, for the engine's main paths (2D Delta rule in the
two-mode potential; 2D elastic; 3D spheres; a 3D held obstacle with each surface rule).
An engine refactor must leave every fingerprint unchanged (issue 29: the sim.rs split).

    python benchmarks/trajectory_hashes.py [--check FILE.json] [--write FILE.json]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import numpy as np

from grainflow.md import MDConfig, Simulation

CASES = {
    "2d_delta_two_mode": dict(n_particles=100, lengths=(120.0, 30.0), alpha=0.85, delta=0.1643,
                              potential="two-mode", w0=2.0),
    "2d_elastic_two_mode": dict(n_particles=100, lengths=(120.0, 30.0), alpha=1.0, delta=0.0,
                                potential="two-mode", w0=0.5),
    "3d_delta_three_mode": dict(n_particles=400, lengths=(30.0, 20.0, 16.0), alpha=0.85, delta=0.1643,
                                potential="three-mode", w0=1.0),
    "3d_obstacle_bounce_back": dict(n_particles=300, lengths=(16.0, 16.0, 16.0), alpha=0.85, delta=0.1643,
                                    potential="none", obstacle={"centre": [8.0, 8.0, 8.0], "radius": 3.0,
                                                                "rule": "bounce_back"}),
    "3d_obstacle_specular": dict(n_particles=300, lengths=(16.0, 16.0, 16.0), alpha=0.85, delta=0.1643,
                                 potential="none", obstacle={"centre": [8.0, 8.0, 8.0], "radius": 3.0,
                                                             "rule": "specular"}),
}


def fingerprint(config: dict, seed: int = 7, duration: float = 400.0) -> dict:
    sim = Simulation(MDConfig(**config), seed)
    sim.run(duration / 2, progress=False)
    sim.start_measuring()
    sim.run(duration / 2, progress=False)
    h = hashlib.sha256()
    for _, v in sorted(sim.state().items()):
        h.update(np.ascontiguousarray(v, dtype=float).tobytes())
    for name, v in sorted(sim.measured().items()):
        if name.startswith("transfer_"):  # the collisional transfer (issue 35) is off here: zeros, not hashed
            continue
        h.update(np.ascontiguousarray(v, dtype=float).tobytes())
    # the cell potential's own fingerprint: numpy's cos/exp may differ in the last bit on
    # another CPU, and then so does every trajectory (a different input, not an engine change)
    potential = hashlib.sha256(np.ascontiguousarray(sim.cell_values(), dtype=float).tobytes()).hexdigest()
    return {"sha256": h.hexdigest(), "potential_sha256": potential, "events": int(sim.events), "counts": sim.counts()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check")
    parser.add_argument("--write")
    args = parser.parse_args()
    found = {name: fingerprint(cfg) for name, cfg in CASES.items()}
    print(json.dumps(found, indent=1))
    if args.write:
        with open(args.write, "w") as f:
            json.dump(found, f, indent=1)
    if args.check:
        with open(args.check) as f:
            wanted = json.load(f)
        bad = [k for k in wanted if wanted[k] != found.get(k)]
        print("identical" if not bad else f"DIFFERENT: {bad}")
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
