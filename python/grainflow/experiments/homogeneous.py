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

from ..errors import GrainflowInputError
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


# --- the homogeneous state's velocity distribution (issue 35) ---------------------------------

def free_streaming_moments(c2, dim: int, *, cut: float = 0.3) -> dict[str, float]:
    """The free-streaming response of a gas whose reduced squared speeds c^2 = m v^2/(2T) are the
    samples `c2`: f = F(v^2/2 + W) gives, per unit W/T, n1/n0 = -F(0)/F_M(0) in 2D (the
    distribution at rest) and n1/n0 = -<1/c^2>/2 in 3D; T1/W = -1 - (T/n0) n1/W (the kinetic-energy
    moment of f1 = W dF/d(eps)). A Maxwellian gives n1/n0 = -W/T, T1 = 0. The slow grains set both:
    F/F_M is fitted linear in c^2 on [0, cut] (15 bins of the histogram of c^2 over the Maxwellian
    density x^(D/2-1) e^(-x)/Gamma(D/2)); in 3D that fit integrates <1/c^2> below sqrt(cut) (where
    the samples' 1/c^2 has an infinite variance) and the samples above it."""
    c2 = np.asarray(c2, dtype=float)
    edges = np.linspace(0.0, cut, 16)
    counts, _ = np.histogram(c2, bins=edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    # the Maxwellian's probability of each bin, exactly (the regularised incomplete gamma)
    from scipy.special import gammainc

    maxwellian = np.diff(gammainc(dim / 2, edges))
    ratio = counts / c2.size / maxwellian  # F/F_M per bin
    slope, g0 = np.polyfit(mid, ratio, 1)
    if dim == 2:
        n1 = -float(g0)
    else:
        # <1/c^2> = int_0^inf 4 pi F(c) dc: below sqrt(cut) the fit F = F_M (g0 + slope c^2)
        from scipy.integrate import quad

        inner = quad(lambda c: 4 / math.sqrt(math.pi) * math.exp(-c * c) * (g0 + slope * c * c), 0,
                     math.sqrt(cut))[0]
        outer = float(np.sum(1.0 / c2[c2 >= cut])) / c2.size
        n1 = -0.5 * (inner + outer)
    return {"n1_free_streaming": n1, "T1_free_streaming": -1.0 - n1, "distribution_at_rest": float(g0)}


def velocity_distribution(lengths, *, density: float, alpha: float = 0.85, delta: float = 0.1643,
                          seeds=range(2), equilibrate: float = 2000.0, duration: float = 2e4,
                          interval: float = 5.0, orders=(2, 3, 4)) -> dict:
    """The homogeneous (W = 0) driven gas's velocity distribution in MD, disks or spheres (the
    dimension is len(lengths)): per seed, the speeds of every grain every `interval` for
    `duration` after `equilibrate`, reduced by that seed's temperature; the Sonine coefficients
    a_p (`theory.response.sonine_coefficient`) and the free-streaming response of the measured F
    (`free_streaming_moments`) beside the first-Sonine values, with standard errors from the
    spread between seeds. The kinetic response takes the measured a_p
    (`kinetics.response(..., sonine=)`)."""
    from ..theory.response import sonine_coefficient
    from ..validation import integer, lengths_for, positive

    L = lengths_for("lengths", lengths)
    D = len(L)
    density, interval = positive("density", density), positive("interval", interval)
    duration = positive("duration", duration)
    equilibrate = float(equilibrate)
    if equilibrate < 0:
        raise GrainflowInputError(f"equilibrate must be >= 0, got {equilibrate}")
    seeds = [integer("seed", s, minimum=0) for s in seeds]
    if len(seeds) < 2:
        raise GrainflowInputError("seeds: give at least two (the errors are their spread)")
    orders = [integer("Sonine order", p, minimum=2) for p in orders]
    steps = int(round(duration / interval))
    if steps < 1:
        raise GrainflowInputError(f"duration {duration} is shorter than one interval {interval}")
    n_particles = int(round(density * math.prod(L)))
    config = MDConfig(n_particles=n_particles, lengths=L, alpha=alpha, delta=delta, potential=None, w0=0.0)
    rows = []
    for seed in seeds:
        sim = Simulation(config, seed)
        sim.run(equilibrate, progress=False)
        samples = []
        for _ in range(steps):
            sim.run(interval, progress=False)
            state = sim.state()
            samples.append(sum(state[f"v{a}"] ** 2 for a in config.grid.axes))
        v2 = np.concatenate(samples)
        T = config.mass * float(v2.mean()) / D
        c2 = config.mass * v2 / (2 * T)
        row = {"seed": seed, "temperature": T, "samples": int(v2.size), "events": int(sim.events)}
        row |= {f"a{p}": sonine_coefficient(c2, p, D) for p in orders}
        row |= free_streaming_moments(c2, D)
        rows.append(row)
    out: dict = {"dim": D, "lengths": list(L), "density": n_particles / math.prod(L), "n_particles": n_particles,
                 "alpha": alpha, "delta": delta, "seeds": seeds, "equilibrate": equilibrate, "duration": duration,
                 "interval": interval, "rows": rows}
    keys = ["temperature", *(f"a{p}" for p in orders), "n1_free_streaming", "T1_free_streaming",
            "distribution_at_rest"]
    for key in keys:
        values = np.array([r[key] for r in rows])
        out[key], out[f"{key}_err"] = float(values.mean()), float(values.std(ddof=1) / math.sqrt(values.size))
    theory = DeltaModel(alpha, delta, out["density"], dim=D)
    out["a2_theory"] = theory.a2
    out["T_theory"] = theory.steady_temperature
    # the free-streaming response of the measured Sonine series (what the kinetic model uses)
    # beside the direct estimate: their difference is the series' truncation
    from ..theory.response import response

    gas = DeltaModel(alpha, delta, out["density"], dim=D, a2=out["a2"])
    r = response([1.0], gas, sonine={p: out[f"a{p}"] for p in orders if p > 2})
    out["n1_free_streaming_sonine"] = float(r.n1_free_streaming * gas.steady_temperature / gas.density)
    out["T1_free_streaming_sonine"] = float(r.T1_free_streaming)
    out["events"] = int(sum(r["events"] for r in rows))
    return out
