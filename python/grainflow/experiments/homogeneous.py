"""Joining simulation and theory.

`homogeneous_comparison`: the homogeneous (W = 0) driven gas simulated with
several seeds against the Delta-model kinetic theory: temperature, kurtosis a2
and collision frequency, with standard errors from the spread between seeds.
`dimensionless_numbers`: Re, Ma, Kn of a flow. The flow estimators (`flow_estimates`,
`ensemble_fields`, `reflection_symmetrize`) live in `grainflow.estimators`, the one
estimator module; they are importable from here too.
"""

from __future__ import annotations

import math

import numpy as np

from ..estimators.flow import ensemble_fields, flow_estimates, reflection_symmetrize  # noqa: F401  (their home moved)
from ..md import MDConfig, Simulation
from ..theory.kinetics import DeltaModel, contact_value


def henderson_chi(phi: float) -> float:
    """Contact value of the hard-disk pair correlation (Henderson): `kinetics.contact_value` in 2D."""
    return contact_value(phi, 2)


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


def dimensionless_numbers(u_kin: float, *, model: DeltaModel, length: float, density_field=None,
                          temperature: float | None = None) -> dict:
    """The numbers the paper estimates by hand, for a flow speed u_kin in a box whose
    shorter side is `length`: Reynolds u L / nu (nu = eta0 / (m n0)), Mach u / c with
    the adiabatic sound speed of the 2D gas c = sqrt(2 T / m), Knudsen l / L (l the
    mean free path), and the density contrast (max - min) / mean of `density_field`."""
    T = model.steady_temperature if temperature is None else float(temperature)
    nu = model.eta0 / (model.mass * model.density)
    out = {"reynolds": u_kin * length / nu, "mach": u_kin / math.sqrt(2 * T / model.mass),
           "knudsen": model.mean_free_path / length, "kinematic_viscosity": nu,
           "mean_free_path": model.mean_free_path, "length": length}
    if density_field is not None:
        n = np.asarray(density_field, dtype=float)
        out["density_contrast"] = float((n.max() - n.min()) / n.mean())
    return out
