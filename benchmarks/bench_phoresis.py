"""Timings of grainflow.theory.phoresis (one core; best of 3):
an arbitrary potential with lmax = 8 at one xi, and a 41-point Janus scan.

    .venv/bin/python benchmarks/bench_phoresis.py
"""

import time

import numpy as np

from grainflow.theory.phoresis import janus_velocity, velocities


def W(r, theta, phi):
    s, c = np.sin(theta), np.cos(theta)
    return (np.exp(-r) * (1 + 0.5 * c + 0.3 * np.sin(3 * phi) * s**3 + 0.2 * c**5 + 0.1 * s**8 * np.cos(8 * phi))
            + 0.1 * np.exp(-r / 2) * (s * np.cos(phi)) ** 4)


def best_of(f, repeat=3):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


t_l8 = best_of(lambda: velocities(W, radius=1.0, xi=0.85, gamma=1.0, eta=1.0, lmax=8))
t_scan = best_of(lambda: [janus_velocity(x) for x in np.geomspace(1e-2, 1e2, 41)])
print(f"arbitrary W, lmax = 8, one xi: {t_l8:.3f} s   (target < 1 s)")
print(f"Janus scan, 41 points:          {t_scan:.3f} s   (target < 5 s)")
