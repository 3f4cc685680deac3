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

from ..md import MDConfig, Simulation
from ..theory.kinetics import DeltaModel, contact_value, packing_fraction


def henderson_chi(phi: float) -> float:
    """Contact value of the hard-disk pair correlation (Henderson): `kinetics.contact_value` in 2D."""
    return contact_value(phi, 2)


def homogeneous_comparison(*, alpha: float = 0.85, delta: float = 0.1643, n_particles: int = 100,
                           lengths=(120.0, 30.0), seeds=range(4), equilibrate: float = 2e3,
                           duration: float = 5e4) -> dict:
    """MD of the homogeneous (W = 0) driven gas against the kinetic theory, disks or spheres
    (the dimension is len(lengths)): the temperature, the kurtosis a2 and the collision
    frequency, with standard errors from the spread between seeds, beside the first-Sonine
    theory (dilute, and with the Enskog factors: the Delta model's T_st does not depend on the
    density in Enskog's theory, the collision rate does)."""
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
    D = len(lengths)
    density = n_particles / math.prod(float(v) for v in lengths)
    theory = DeltaModel(alpha, delta, density, dim=D)
    enskog = DeltaModel(alpha, delta, density, dim=D, pressure="enskog", transport="enskog")
    phi = packing_fraction(density, 1.0, D)
    k = len(temps)

    def mean_err(v):
        return float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(k)) if k > 1 else float("nan")

    T, T_err = mean_err(temps)
    a2, a2_err = mean_err(a2s)
    nu, nu_err = mean_err(freqs)
    # the Boltzmann collision frequency at the measured temperature and a2 (2D: 2 sqrt(pi) n sqrt(T),
    # 3D: 4 sqrt(pi) n sqrt(T), times 1 - a2/16), and its Enskog correction chi
    nu_boltzmann = (2 if D == 2 else 4) * math.sqrt(math.pi) * density * math.sqrt(T) * (1 - a2 / 16)
    chi = contact_value(phi, D)
    return {
        "dim": D, "seeds": k, "density": density, "packing_fraction": phi, "area_fraction": phi,
        "T_md": T, "T_md_err": T_err, "T_theory": theory.steady_temperature,
        "T_theory_enskog": enskog.steady_temperature,
        "T_theory_with_md_a2": DeltaModel(alpha, delta, density, dim=D, a2=a2).steady_temperature,
        "a2_md": a2, "a2_md_err": a2_err, "a2_theory": theory.a2, "a2_theory_enskog": enskog.a2,
        "collision_frequency_md": nu, "collision_frequency_md_err": nu_err,
        "collision_frequency_boltzmann": nu_boltzmann,
        "collision_frequency_enskog": nu_boltzmann * chi,
        "enskog_chi": chi,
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
