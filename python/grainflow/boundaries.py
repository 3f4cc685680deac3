"""The intruder's surface, one table for the theory, the MD engine and the first-order
(thermal-creep) candidate: `BOUNDARIES[name]` is a `Boundary`.

    no-slip   the MD engine's "bounce_back" rule (a grain's velocity is reversed at the
              wall: no slip on average); Stokes drag zeta = 6 pi eta R; thermal creep
              c_T = 3/4
    slip      the engine's "specular" rule (the normal velocity is reversed: perfect slip);
              zeta = 4 pi eta R; c_T = 0
    diffuse   the engine's "diffuse" rule (Maxwell's wall: grains re-emitted thermally at the
              far gas temperature); no slip in the continuum limit: zeta = 6 pi eta R;
              c_T = 3/4 (Maxwell's own case)

The creep coefficient c_T of u_s = c_T (eta/(rho T)) grad_s T: Maxwell's first approximation
3/4 for a diffuse wall (Maxwell 1879; Sone's hard-sphere value for the Knudsen-layer-corrected
slip is ~1.1, same sign) holds for bounce-back as well, because in Maxwell's half-range argument
the wall shear of a bounce-back wall, twice the incoming half-range flux, vanishes at leading
order under the same condition as the diffuse wall's. A specular wall takes no tangential
momentum: no creep at first order (mirror symmetry). issue 27 measured it refuted by its sign
in MD (docs/findings.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import GrainflowInputError


@dataclass(frozen=True)
class Boundary:
    """One surface of the intruder: its name, the engine's surface rule, the Stokes drag
    zeta / (eta R) of a sphere with it, its thermal-creep coefficient c_T, and the
    continuum boundary condition the hydrodynamic theory applies for it ("no-slip" or
    "slip")."""

    name: str
    engine_rule: str
    drag_over_eta_r: float
    creep_coefficient: float
    hydrodynamic: str


BOUNDARIES: dict[str, Boundary] = {
    "no-slip": Boundary("no-slip", "bounce_back", 6 * math.pi, 0.75, "no-slip"),
    "slip": Boundary("slip", "specular", 4 * math.pi, 0.0, "slip"),
    "diffuse": Boundary("diffuse", "diffuse", 6 * math.pi, 0.75, "no-slip"),
}


def boundary(name, argument: str = "boundary") -> Boundary:
    """The `Boundary` of a name ("no-slip", "slip" or "diffuse"), or an error naming the argument."""
    if not isinstance(name, str) or name not in BOUNDARIES:
        raise GrainflowInputError(f"{argument} must be one of {', '.join(BOUNDARIES)}, got {name!r}")
    return BOUNDARIES[name]


__all__ = ["BOUNDARIES", "Boundary", "boundary"]
