"""Joining simulation and theory (the only place that imports both).

`homogeneous_comparison`: the homogeneous (W = 0) driven gas simulated with
several seeds against the Delta-model kinetic theory: temperature, kurtosis a2
and collision frequency, with standard errors from the spread between seeds.
"""

from __future__ import annotations

import math

import numpy as np

from .kinetics import DeltaModel
from .md import MDConfig, Simulation


def henderson_chi(phi: float) -> float:
    """Contact value of the hard-disk pair correlation (Henderson)."""
    return (1 - 7 * phi / 16) / (1 - phi) ** 2


def homogeneous_comparison(*, alpha: float = 0.85, delta: float = 0.1643, n_particles: int = 100,
                           lengths=(120.0, 30.0), seeds=range(4), equilibrate: float = 2e3,
                           duration: float = 5e4) -> dict:
    """MD of the homogeneous gas vs kinetic theory (issue "kinetic theory": against simulation)."""
    temps, a2s, freqs = [], [], []
    for seed in seeds:
        cfg = MDConfig(n_particles=n_particles, lengths=tuple(lengths), alpha=alpha, delta=delta, potential="none")
        sim = Simulation(cfg, int(seed))
        sim.run(equilibrate, progress=False)
        before = sim.counts()["collisions"]
        sim.start_measuring()
        sim.run(duration, progress=False)
        m = sim.velocity_moments()
        temps.append(m["temperature"])
        a2s.append(m["a2"])
        freqs.append(2 * (sim.counts()["collisions"] - before) / (n_particles * duration))
    density = n_particles / (lengths[0] * lengths[1])
    theory = DeltaModel(alpha, delta, density)
    phi = math.pi * density / 4
    k = len(temps)

    def mean_err(v):
        return float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(k)) if k > 1 else float("nan")

    T, T_err = mean_err(temps)
    a2, a2_err = mean_err(a2s)
    nu, nu_err = mean_err(freqs)
    # the Boltzmann collision frequency at the measured temperature, and its Enskog correction
    nu_boltzmann = math.sqrt(2 * math.pi) * density * math.sqrt(2 * T) * (1 - a2 / 16)
    return {
        "seeds": k, "density": density, "area_fraction": phi,
        "T_md": T, "T_md_err": T_err, "T_theory": theory.steady_temperature,
        "T_theory_with_md_a2": DeltaModel(alpha, delta, density, a2=a2).steady_temperature,
        "a2_md": a2, "a2_md_err": a2_err, "a2_theory": theory.a2,
        "collision_frequency_md": nu, "collision_frequency_md_err": nu_err,
        "collision_frequency_boltzmann": nu_boltzmann,
        "collision_frequency_enskog": nu_boltzmann * henderson_chi(phi),
        "enskog_chi": henderson_chi(phi),
    }
