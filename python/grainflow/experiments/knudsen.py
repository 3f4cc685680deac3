"""Where the theory holds: `compare` over boxes of growing size (Knudsen number 0.4 to
0.03) and the extrapolation of the MD/theory ratios to Kn -> 0 (Fig. K).

The gas is the paper's (alpha 0.85, Delta 0.1643, n = 0.028) in Lx/Ly = 4 boxes; the
flow predicted by either theory grows steeply with the box at fixed density, so the
larger boxes resolve it with fewer events while Kn = l / Ly falls as 1/Ly.

Durations: each box starts with `realisations` x `duration` and is extended (more
realisations, same seeds) until the MD mode amplitude's relative standard error is at
most `target_error`: the number of realisations follows from the spread measured in
the first ones, never from the theory.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import GrainflowInputError
from .convection import Comparison, compare

ALPHA, DELTA, DENSITY = 0.85, 0.1643, 0.028


@dataclass(frozen=True)
class Box:
    """One box of the scan: Ly, W0, aspect ratio, the first realisations and their length,
    the relative error to reach on the mode amplitude and the cap on realisations."""

    ly: float
    w0: float
    aspect: float = 4.0
    realisations: int = 4
    duration: float = 1e4
    target_error: float = 0.1
    max_realisations: int = 32

    @property
    def lengths(self) -> tuple[float, float]:
        return (self.aspect * self.ly, self.ly)

    @property
    def key(self) -> str:
        # the duration is part of the ensemble's identity: another duration, another store
        return f"W{self.w0:g}_Lx{self.aspect * self.ly:g}_Ly{self.ly:g}_T{self.duration:g}"


@dataclass(frozen=True)
class ScanPreset:
    boxes: tuple[Box, ...]
    description: str
    seed: int = 1




@dataclass
class Extrapolation:
    """ratio(Kn) = r0 + r1 Kn (+ r2 Kn^2) by weighted least squares; `value` = r0 with its error."""

    value: float | None
    err: float | None
    slope: float | None
    fit: str
    points: int = 0
    coefficients: tuple[float, ...] = ()

    def to_dict(self) -> dict:
        return {"value": self.value, "err": self.err, "slope": self.slope, "fit": self.fit, "points": self.points,
                "coefficients": list(self.coefficients)}

    def __call__(self, kn):
        kn = np.asarray(kn, dtype=float)
        return sum(c * kn**i for i, c in enumerate(self.coefficients))


def extrapolate(kn, ratio, err) -> Extrapolation:
    """A polynomial in Kn through the measured ratios, evaluated at Kn = 0.

    The form is fixed by the number of points, not by the data: linear (r0 + r1 Kn, the
    first correction beyond Navier-Stokes: Burnett terms are one order higher in Kn than
    the Navier-Stokes fluxes) for 2 or 3 points, quadratic for 4 or more (the next order,
    which keeps one degree of freedom to test the form). Errors: the covariance of the
    weighted fit, scaled by the reduced chi^2 when that exceeds 1 (then the scatter, not
    the error bars, sets the uncertainty)."""
    pts = [(k, r, e) for k, r, e in zip(kn, ratio, err, strict=False)
           if r is not None and e is not None and math.isfinite(r) and math.isfinite(e) and e > 0]
    if len(pts) < 2:
        return Extrapolation(None, None, None, f"r0 + r1 Kn: needs 2 points with errors, has {len(pts)}", len(pts))
    k, r, e = (np.array(v, dtype=float) for v in zip(*pts, strict=False))
    degree = 1 if len(k) <= 3 else 2
    A = np.stack([k**i for i in range(degree + 1)], axis=1) / e[:, None]
    b = r / e
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    dof = len(k) - degree - 1
    chi2 = float(np.sum((A @ coef - b) ** 2))
    scale = max(1.0, chi2 / dof) if dof > 0 else 1.0
    err0 = math.sqrt(cov[0, 0] * scale)
    form = "r0 + r1 Kn" if degree == 1 else "r0 + r1 Kn + r2 Kn^2"
    desc = (f"{form}, weighted least squares over Kn = {k.min():.3g}..{k.max():.3g} ({len(k)} points"
            + (f", chi2/dof = {chi2 / dof:.2g}" if dof > 0 else ", exact") + ")")
    return Extrapolation(float(coef[0]), err0, float(coef[1]), desc, len(k), tuple(float(c) for c in coef))


def fit_coefficients(records: list[dict]) -> dict | None:
    """xi and gamma of the MD gas from its coefficient-free baroclinic source in several boxes.

    Each box gives g_kx - g_ky = (n_kx - n_ky)/W0 (`estimators.response_coefficients`),
    and Eq. (heatlin) says g_kx - g_ky = gamma [1/(1 + xi^2 kx^2) - 1/(1 + xi^2 ky^2)]: two
    or more boxes of one gas at different sizes fix xi and gamma (weighted least squares,
    errors from the Jacobian, scaled by chi^2/dof when there are spare boxes). Boxes beyond
    Navier-Stokes order put their own Kn dependence into the fit: the result says what
    first-Sonine xi and gamma would have to be to reproduce the measured sources."""
    from scipy.optimize import least_squares

    pts = []
    for r in records:
        resp = (r.get("md") or {}).get("response") or {}
        g, e = resp.get("g_difference"), resp.get("g_difference_err")
        if g is None or e is None or not (math.isfinite(g) and math.isfinite(e) and e > 0):
            continue
        lx, ly = r["lengths"]
        pts.append((2 * math.pi / lx, 2 * math.pi / ly, g, e, r["knudsen"]))
    if len(pts) < 2:
        return None
    kx, ky, g, e, kn = (np.array(v, dtype=float) for v in zip(*pts, strict=False))
    xi0 = float(records[0]["perturbative"]["response"]["xi"])
    gamma0 = float(records[0]["perturbative"]["response"]["gamma"])

    def model(p):
        xi, gamma = p
        return gamma * (1 / (1 + xi**2 * kx**2) - 1 / (1 + xi**2 * ky**2))

    fit = least_squares(lambda p: (model(p) - g) / e, x0=(xi0, gamma0), x_scale=(xi0, abs(gamma0)),
                        bounds=([0.0, -np.inf], [np.inf, np.inf]))
    J = fit.jac
    cov = np.linalg.pinv(J.T @ J)
    dof = len(g) - 2
    chi2 = float(np.sum(fit.fun**2))
    scale = max(1.0, chi2 / dof) if dof > 0 else 1.0
    err = np.sqrt(np.diag(cov) * scale)
    return {"xi": float(fit.x[0]), "xi_err": float(err[0]), "gamma": float(fit.x[1]), "gamma_err": float(err[1]),
            "xi_kinetic": xi0, "gamma_kinetic": gamma0, "boxes": len(g), "knudsen": kn.tolist(),
            "chi2_per_dof": chi2 / dof if dof > 0 else None,
            "fit": "g_kx - g_ky = gamma [1/(1 + xi^2 kx^2) - 1/(1 + xi^2 ky^2)], weighted least squares"}


@dataclass
class KnudsenScan:
    comparisons: list[Comparison]
    extrapolated_md_hydro: dict = field(default_factory=dict)
    extrapolated_md_perturbative: dict = field(default_factory=dict)
    fitted_coefficients: dict = field(default_factory=dict)

    def records(self) -> list[dict]:
        return [c.to_dict() for c in self.comparisons]

    def to_dict(self) -> dict:
        return {"records": self.records(),
                "extrapolated_ratio_md_hydro": {k: v.to_dict() for k, v in self.extrapolated_md_hydro.items()},
                "extrapolated_ratio_md_perturbative": {k: v.to_dict()
                                                       for k, v in self.extrapolated_md_perturbative.items()},
                "fitted_coefficients": self.fitted_coefficients}


def run_scan(preset: ScanPreset, out, *, executor=None, workers: int | None = None, seed: int | None = None,
             progress: bool = True, say: Callable[[str], None] = print) -> KnudsenScan:
    """`compare` for every box of the preset (stores under out/<box key>), then the
    extrapolations per W0 (Lx/Ly = 4 boxes only). The presets of the reproduction are
    `reproduce.presets.KNUDSEN_PRESETS`."""
    if not isinstance(preset, ScanPreset):
        raise GrainflowInputError(f"preset must be a ScanPreset (e.g. reproduce.presets.KNUDSEN_PRESETS['quick']), "
                                  f"got {preset!r}")
    out = Path(out)
    seed = preset.seed if seed is None else seed
    comps = []
    for box in preset.boxes:
        say(f"compare {box.key}")
        c = compare("two-mode", box.lengths, alpha=ALPHA, delta=DELTA, density=DENSITY, w0=box.w0,
                    realisations=box.realisations, duration=box.duration, seed=seed, executor=executor,
                    workers=workers, out=out / box.key, progress=progress, target_error=box.target_error,
                    max_realisations=box.max_realisations, enskog_check=True)
        say(f"  Kn {c.knudsen:.3f}: MD/hydro {_fmt(c.ratio_md_hydro, c.ratio_md_hydro_err)}, "
            f"MD/perturbative {_fmt(c.ratio_md_perturbative, c.ratio_md_perturbative_err)} "
            f"({c.realisations} x {c.duration:g}, {c.wall_seconds:.0f} s)")
        comps.append(c)
    scan = KnudsenScan(comps)
    for w0 in sorted({float(c.w0 or 0.0) for c in comps}, reverse=True):  # the scan's W is the two-mode W
        sel = [c for c in comps if c.w0 == w0 and abs(c.lengths[0] / c.lengths[1] - 4.0) < 1e-9]
        kn = [c.knudsen for c in sel]
        scan.extrapolated_md_hydro[f"{w0:g}"] = extrapolate(
            kn, [c.ratio_md_hydro for c in sel], [c.ratio_md_hydro_err for c in sel])
        scan.extrapolated_md_perturbative[f"{w0:g}"] = extrapolate(
            kn, [c.ratio_md_perturbative for c in sel], [c.ratio_md_perturbative_err for c in sel])
    # xi and gamma from the boxes of the weakest potential (linear response)
    weakest = min(float(c.w0 or 0.0) for c in comps)
    fitted = fit_coefficients([c.to_dict() for c in comps if c.w0 == weakest])
    if fitted is not None:
        scan.fitted_coefficients[f"{weakest:g}"] = fitted
    return scan


def _fmt(v, e) -> str:
    return "-" if v is None else f"{v:.3g} +- {e:.2g}"
