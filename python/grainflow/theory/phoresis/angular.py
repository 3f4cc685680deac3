"""Angular algebra of the phoresis theory: Wigner 3j and Gaunt coefficients, the ladder
operators' closed-form angular vectors G^par (Eq. Gpar) and G^tau (Eq. Gtau) with their
selection rules, and the spherical-harmonic analysis of W (Eq. expansionlm): `Multipoles`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.special import sph_harm_y

from ...errors import GrainflowInputError, TruncationWarning
from ...validation import integer

# --- angular algebra: Wigner 3j, Gaunt, ladder operators ----------------------------

def lm_index(lmax: int) -> list[tuple[int, int]]:
    return [(l, m) for l in range(lmax + 1) for m in range(-l, l + 1)]


@lru_cache(maxsize=None)
def wigner_3j(j1: int, j2: int, j3: int, m1: int, m2: int, m3: int) -> float:
    """Wigner 3j symbol (integer arguments) by Racah's formula."""
    if m1 + m2 + m3 != 0 or not abs(j1 - j2) <= j3 <= j1 + j2:
        return 0.0
    if abs(m1) > j1 or abs(m2) > j2 or abs(m3) > j3:
        return 0.0
    f = math.factorial
    tri = f(j1 + j2 - j3) * f(j1 - j2 + j3) * f(-j1 + j2 + j3) / f(j1 + j2 + j3 + 1)
    pref = math.sqrt(tri * f(j1 + m1) * f(j1 - m1) * f(j2 + m2) * f(j2 - m2) * f(j3 + m3) * f(j3 - m3))
    total = 0.0
    for k in range(max(0, j2 - j3 - m1, j1 - j3 + m2), min(j1 + j2 - j3, j1 - m1, j2 + m2) + 1):
        total += (-1) ** k / (f(k) * f(j1 + j2 - j3 - k) * f(j1 - m1 - k) * f(j2 + m2 - k)
                              * f(j3 - j2 + m1 + k) * f(j3 - j1 - m2 + k))
    return (-1) ** (j1 - j2 - m3) * pref * total


@lru_cache(maxsize=None)
def gaunt(l1: int, m1: int, l2: int, m2: int, l3: int, m3: int) -> float:
    """int Y_l1m1 Y_l2m2 Y_l3m3 dOmega (no conjugates)."""
    return (math.sqrt((2 * l1 + 1) * (2 * l2 + 1) * (2 * l3 + 1) / (4 * math.pi))
            * wigner_3j(l1, l2, l3, 0, 0, 0) * wigner_3j(l1, l2, l3, m1, m2, m3))


def _ladder(l: int, m: int) -> list[tuple[np.ndarray, int]]:
    """L Y_lm = sum_k c_k Y_{l, m_k}: list of (complex 3-vector c_k, m_k)."""
    out = [(np.array([0, 0, m], dtype=complex), m)]
    up = math.sqrt(l * (l + 1) - m * (m + 1))
    down = math.sqrt(l * (l + 1) - m * (m - 1))
    if up:   # L+ Y_lm = up Y_{l,m+1}; L_x = (L+ + L-)/2, L_y = (L+ - L-)/(2i)
        out.append((np.array([up / 2, up / 2j, 0]), m + 1))
    if down:
        out.append((np.array([down / 2, -down / 2j, 0]), m - 1))
    return out


# e_r = sum_mu E[mu] Y_1mu, Cartesian components (x, y, z)
_ER = {-1: math.sqrt(2 * math.pi / 3) * np.array([1, 1j, 0]),
       0: math.sqrt(4 * math.pi / 3) * np.array([0, 0, 1], dtype=complex),
       1: math.sqrt(2 * math.pi / 3) * np.array([-1, 1j, 0])}


def _int_YY(l1, m1, l2, m2) -> float:
    """int Y_l1m1 Y_l2m2 dOmega = (-1)^m1 delta_l1l2 delta_m1,-m2."""
    return float((-1) ** m1) if (l1 == l2 and m1 == -m2) else 0.0


@lru_cache(maxsize=None)
def G_par(l: int, m: int, lp: int, mp: int) -> np.ndarray:
    """G^par_{lm;l'm'} = -1/(l'+1) int Y_lm grad_par Y_l'm' dOmega, Eq. (Gpar), closed form.

    grad_par Y = -e_r x (i L Y): ladder coefficients of L and Gaunt integrals of e_r."""
    acc = np.zeros(3, dtype=complex)
    for c, m2 in _ladder(lp, mp):
        for mu, e in _ER.items():
            g = gaunt(l, m, 1, mu, lp, m2)
            if g:
                acc += g * np.cross(e, c)   # int Y_lm (e_r x c Y_l'm2)
    return (1j / (lp + 1)) * acc           # -1/(l'+1) * (-i) * acc


@lru_cache(maxsize=None)
def G_tau(l: int, m: int, lp: int, mp: int) -> np.ndarray:
    """G^tau_{lm;l'm'} = -1/(l'+1) int Y_lm e_r x grad_par Y_l'm' dOmega, Eq. (Gtau), closed form.

    e_r x grad_par Y = r x grad Y = i L Y (ladder coefficients)."""
    acc = np.zeros(3, dtype=complex)
    for c, m2 in _ladder(lp, mp):
        acc += _int_YY(l, m, lp, m2) * c
    return (-1j / (lp + 1)) * acc


def allowed_par(l, m, lp, mp) -> bool:
    """Selection rule Eq. (selectionPar): l - l' = +-1 and m + m' in {0, +-1}."""
    return abs(l - lp) == 1 and abs(m + mp) <= 1


def allowed_tau(l, m, lp, mp) -> bool:
    """Selection rule Eq. (selectionTau): l = l', m != m', m + m' in {0, +-1}."""
    return l == lp and m != mp and abs(m + mp) <= 1


# --- spherical-harmonic analysis ----------------------------------------------------

def sphere_quadrature(L: int):
    """Gauss-Legendre in cos(theta) (L+1 nodes) x uniform phi (2L+1 points):
    exact for the product of two band-limited functions of degree <= L."""
    mu, wmu = np.polynomial.legendre.leggauss(L + 1)
    nphi = 2 * L + 1
    phi = 2 * np.pi * np.arange(nphi) / nphi
    theta = np.arccos(mu)
    T, P = np.meshgrid(theta, phi, indexing="ij")
    weights = np.outer(wmu, np.full(nphi, 2 * np.pi / nphi))
    return T, P, weights


def _Y_table(lm, T, P) -> np.ndarray:
    return np.stack([sph_harm_y(l, m, T, P) for l, m in lm])  # (n_lm, ntheta, nphi)


@dataclass
class Multipoles:
    """w_lm(r) of a potential (complex, orthonormal, Condon-Shortley):
    `evaluate(r)` returns an array (n_lm, len(r)) in the order of `lm`."""

    lm: list[tuple[int, int]]
    evaluate: Callable[[np.ndarray], np.ndarray]
    truncation: float = 0.0
    source: str = "mapping"

    @property
    def lmax(self) -> int:
        return max(l for l, _ in self.lm)

    @classmethod
    def from_mapping(cls, coefficients: Mapping) -> "Multipoles":
        """{(l, m): w_lm(r)}: integer degrees l >= 0 and orders |m| <= l (1.5 or True is refused,
        not truncated), each w_lm a callable of r."""
        if not isinstance(coefficients, Mapping):
            raise GrainflowInputError(f"the multipoles must be a mapping {{(l, m): w_lm(r)}}, got "
                                      f"{type(coefficients).__name__}")
        if not coefficients:
            raise GrainflowInputError("the multipole mapping is empty")
        checked: dict[tuple[int, int], Callable] = {}
        for key, func in coefficients.items():
            if not (isinstance(key, tuple) and len(key) == 2):
                raise GrainflowInputError(f"multipole keys must be (l, m) pairs of integers, got {key!r}")
            l = integer(f"multipole key {key!r}: l", key[0], minimum=0)  # noqa: E741
            m = integer(f"multipole key {key!r}: m", key[1])
            if abs(m) > l:
                raise GrainflowInputError(f"multipole key {key!r}: |m| must be <= l")
            if not callable(func):
                raise GrainflowInputError(f"multipole {key!r}: w_lm must be a callable of r, got {func!r}")
            if (l, m) in checked:
                raise GrainflowInputError(f"multipole key {key!r} is given twice")
            checked[(l, m)] = func
        lm = sorted(checked)
        funcs = [checked[k] for k in lm]

        def evaluate(r):
            r = np.asarray(r, dtype=float)
            return np.stack([np.broadcast_to(np.asarray(f(r), dtype=complex), r.shape) for f in funcs])

        return cls(list(lm), evaluate)

    @classmethod
    def from_function(cls, W: Callable, *, radius: float, lmax: int | None = None, tol: float = 1e-8,
                      probe_lmax: int = 24) -> "Multipoles":
        """Spherical-harmonic analysis of a callable W(r, theta, phi) on radial shells."""
        L = probe_lmax if lmax is None else int(lmax)
        if L < 1:
            raise GrainflowInputError(f"lmax must be >= 1, got {lmax}")
        # analyse beyond the kept degrees (for the truncation estimate and to keep aliasing small)
        Lq = probe_lmax + 4 if lmax is None else max(2 * L, L + 8)
        T, P, wq = sphere_quadrature(Lq)
        lm_all = lm_index(Lq)
        Yc = np.conj(_Y_table(lm_all, T, P)) * wq  # (n_lm, nt, np)

        def analyse(r):
            r = np.asarray(r, dtype=float)
            try:
                raw = W(r[:, None, None], T[None], P[None])
            except Exception as exc:  # a user's function: say whose error it is
                raise GrainflowInputError(f"your potential raised: {type(exc).__name__}: {exc}") from exc
            try:
                raw = np.asarray(raw)
            except (TypeError, ValueError) as exc:
                raise GrainflowInputError(f"W must return numbers, got {type(raw).__name__} ({exc})") from None
            if np.iscomplexobj(raw):  # casting would drop the imaginary part with a mere warning
                if np.any(raw.imag != 0):
                    raise GrainflowInputError("W must be real-valued (a potential energy): your W returned "
                                              f"complex values, |imaginary part| up to {np.abs(raw.imag).max():.3g}")
                raw = raw.real
            if raw.dtype == object or not (np.issubdtype(raw.dtype, np.number) or raw.dtype == bool):
                raise GrainflowInputError(f"W must return numbers, got an array of dtype {raw.dtype}")
            vals = raw.astype(float)
            try:
                vals = np.broadcast_to(vals, (r.size,) + T.shape)
            except ValueError:
                raise GrainflowInputError(f"W(r, theta, phi) must return an array of the broadcast shape of its "
                                          f"arguments {(r.size,) + T.shape}, got shape {vals.shape}") from None
            if not np.all(np.isfinite(vals)):
                raise GrainflowInputError("W returned non-finite values")
            return Yc.reshape(Yc.shape[0], -1) @ vals.reshape(r.size, -1).T

        # choose lmax from the decay of the power per degree on a few shells
        probe_r = radius * np.array([1.0, 1.1, 1.5, 2.0, 3.0])
        coef = analyse(probe_r)
        deg = np.array([l for l, _ in lm_all])
        power = np.array([np.sum(np.abs(coef[deg == l]) ** 2) for l in range(Lq + 1)])
        total = power.sum()
        if total == 0:
            raise GrainflowInputError("W vanishes on the shells around the intruder")
        if lmax is None:
            L = min(L, Lq)
            tail = np.sqrt(np.cumsum(power[::-1])[::-1] / total)  # tail[l] = rel. norm of degrees >= l
            keep = [l for l in range(1, Lq + 1) if tail[l] <= tol]
            L = (keep[0] - 1) if keep else probe_lmax
            L = max(L, 1)
            if not keep:
                warnings.warn(f"W is not resolved by degree {probe_lmax}: relative tail {tail[probe_lmax]:.1e} "
                              f"> tol {tol:g}; pass a larger lmax", TruncationWarning, stacklevel=3)
        truncation = float(np.sqrt(power[L + 1:].sum() / total))
        if lmax is not None and truncation > tol:
            warnings.warn(f"lmax = {L} leaves a relative truncation {truncation:.1e} > tol = {tol:g}",
                          TruncationWarning, stacklevel=3)
        # components at the rounding level of the quadrature (1e-13 of the largest on the probe
        # shells) are dropped: a pure dipole must stay one, with no spurious l = 0, 2 pairs
        amp = np.abs(coef).max(1)
        keep_idx = [i for i, (l, m) in enumerate(lm_all) if l <= L and amp[i] > 1e-13 * amp.max()]
        lm = [lm_all[i] for i in keep_idx]
        Yc = Yc[keep_idx]  # analyse only the kept degrees from now on

        def evaluate(r):
            return analyse(np.atleast_1d(r))

        return cls(lm, evaluate, truncation, "function")


