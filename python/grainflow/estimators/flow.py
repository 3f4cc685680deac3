"""The one flow estimator of grainflow, for MD realisations and every theory alike
(docs/conventions.md, "Comparing a flow with a theory").

    est = flow_estimates(fields, shape=(sx, sy), weight="density")

`fields` is a `md.fields.CellFields` (R realisations of per-cell n, j = n u, e; a theory is
one noise-free "realisation", `CellFields.from_theory`) or a sequence of MD datasets.
For R >= 3 the non-linear estimators carry jackknife errors from the spread between
realisations; a projection's error also uses the blocks inside each realisation
(`estimators.blocks`) when the datasets carry them.

The weight says what normalises the flow (sums over cells c of volume h^D):

- weight="density": the measured density, inside every estimate (and every jackknife
  subsample): u_kin^2 = sum |j|^2/n / sum n (Eq. ukin with the local density) and the
  amplitude along a shape s, A = sum(j . s) / sum(n |s|^2); the amplitude of the nonlinear
  hydrodynamics' own flow along itself is exactly 1 (`compare`, Fig. K);
- weight="uniform": a fixed density n0 (the mean, unless given): v = j/n0,
  u_kin^2 = h^D sum |j|^2/n / N with N the measured particle number of the whole run, and
  A = sum(v . s) / sum |s|^2 per realisation, its mean and standard error (Fig. 1, Fig. B).

With R > 1, |mean j|^2 is replaced by |mean j|^2 - var(mean j) everywhere (the square of a
noisy mean overestimates |j|^2 by its variance). Keys:

- `u_kin` (its `_err`, `_raw`, `_squared`): the flow's kinetic energy over the cells;
- `u_kin_modes`: the same on the Fourier modes |m_i| <= kmax of v = j/n0 (Parseval),
  which keeps the flow's scales and drops most of the noise;
- with `shape` (one array per axis): `mode_amplitude` (+ `_err`, `_err_realisations`,
  `_error_from`, `_effective_samples`, `_few_samples`, `_blocks`), `u_kin_mode` = A times
  the shape's rms, `correlation_mode` (the weighted cosine of the flow and the shape,
  noise-corrected, jackknife error) and `correlation_mode_raw`;
- with `hydro_shape`: `hydro_field_amplitude` and `correlation_hydro` likewise (None without);
- `density_contrast` (max - min)/mean, `density_ratio`, `temperature_range` and their
  extremes, on coarse blocks of `block` cells (so that the empty cells of a finite MD run
  do not decide them; a theory gets the same blocks).

With `symmetrize` (and a potential symmetric under every axis reflection) each
realisation's j is first averaged over those reflections (`reflection_symmetrize`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import xarray as xr

from ..errors import GrainflowInputError
from ..md.fields import CellFields
from .blocks import block_mode_amplitude
from .statistics import FEW_SAMPLES, jackknife, kinetic_sums

WEIGHTS = ("density", "uniform")


def coarse_blocks(field: np.ndarray, block: Sequence[int]) -> np.ndarray:
    """Sum of a (..., n1, .., nD) field over blocks of b1 x .. x bD cells (edge cells
    dropped where a block does not divide the grid); D = len(block)."""
    D = len(block)
    sizes = field.shape[-D:]
    kept = tuple(n // b for n, b in zip(sizes, block, strict=True))
    f = field[(...,) + tuple(slice(0, m * b) for m, b in zip(kept, block, strict=True))]
    shape = f.shape[:-D] + tuple(x for m, b in zip(kept, block, strict=True) for x in (m, b))
    return f.reshape(shape).sum(axis=tuple(range(f.ndim - D + 1, f.ndim + D, 2)))


def default_block(shape: Sequence[int]) -> tuple[int, ...]:
    """Blocks of (shortest side)/8 on a side (8 blocks across the shortest side), at least one cell."""
    side = max(1, min(shape) // 8)
    return (side,) * len(shape)


def reflection_symmetrize(*fields: np.ndarray):
    """`reflection_symmetrize(jx, jy[, jz], W)`: average a cell vector field (its last
    D axes the box axes x, y[, z]) over the reflections x -> -x, y -> -y[, z -> -z] of
    the periodic box, if the cell potential W has all of them (returns None otherwise).
    A steady flow driven by W has the symmetries of W; the part of the noise that is
    odd under them (all but 1/2^D of it) is removed. Component k is odd under the
    reflection of axis k and even under the others."""
    *components, W = fields
    D = np.ndim(W)
    if len(components) != D:
        raise GrainflowInputError(f"reflection_symmetrize needs {D} components for a {D}D potential, "
                                  f"got {len(components)}")
    tol = 1e-12 * max(1.0, float(np.abs(W).max()))
    if not all(np.allclose(W, np.flip(W, axis=k), rtol=0, atol=tol) for k in range(D)):
        return None
    out = []
    for k, c in enumerate(components):
        c = np.asarray(c, dtype=float)
        total = np.zeros_like(c)
        for mask in range(2**D):  # every combination of reflected axes
            flipped, sign = c, 1.0
            for axis in range(D):
                if mask >> axis & 1:
                    flipped = np.flip(flipped, axis=axis - D)
                    sign = -sign if axis == k else sign
            total += sign * flipped
        out.append(total / 2**D)
    return tuple(out)


def _u_from_u2(u2: float, err: float, R: int) -> tuple[float, float]:
    """u = sqrt(max(u2, 0)) and its error: sigma(u^2)/(2u) for a resolved signal, the noise
    floor sqrt(sigma(u^2)) for none (NaN below three realisations)."""
    u = math.sqrt(max(u2, 0.0))
    return u, (math.sqrt(max(u2, 0.0) + err) - u) if R >= 3 else float("nan")


def _as_fields(fields) -> CellFields:
    if isinstance(fields, CellFields):
        return fields
    if isinstance(fields, str | bytes) or not isinstance(fields, Sequence | tuple | list):
        raise GrainflowInputError(f"fields must be CellFields or a sequence of MD datasets, got {type(fields).__name__}")
    return CellFields.from_datasets(fields, minimum=3)  # the noise correction and its error need 3


def _shape_array(shape, name: str, D: int, cells: tuple[int, ...]) -> np.ndarray:
    s = np.stack([np.asarray(c, dtype=float) for c in shape])
    if s.shape != (D, *cells):
        raise GrainflowInputError(f"{name} must hold {D} arrays of shape {cells}, got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise GrainflowInputError(f"{name} is not finite everywhere")
    return s


def flow_estimates(fields, *, shape=None, weight: str = "uniform", n0: float | None = None, kmax: int = 2,
                   symmetrize: bool = False, hydro_shape=None, block: Sequence[int] | None = None) -> dict:
    """Every flow estimate of one field set (the module docstring says which, and how)."""
    f = _as_fields(fields)
    if weight not in WEIGHTS:
        raise GrainflowInputError(f"weight must be one of {', '.join(WEIGHTS)}, got {weight!r}")
    n, j, e = f.densities()
    R, D, cells = f.realisations, f.dim, f.shape
    symmetric = None
    if symmetrize and f.W is not None:
        symmetric = reflection_symmetrize(*(j[:, k] for k in range(D)), f.W)
        if symmetric is not None:
            j = np.stack(symmetric, axis=1)
    shapes = {}
    if shape is not None:
        shapes["mode"] = _shape_array(shape, "shape", D, cells)
    if hydro_shape is not None:
        shapes["hydro"] = _shape_array(hydro_shape, "hydro_shape", D, cells)
    h = f.cell_size
    N = float(n.mean(axis=0).sum() * h**D)
    volume = float(np.prod(f.lengths))
    n0 = N / volume if n0 is None else float(n0)
    stacked = np.concatenate([n[:, None], j], axis=1)  # (R, 1 + D, cells...)
    out: dict = {"realisations": R, "weight": weight, "n0": n0, "N": N, "kmax": kmax,
                 "symmetrized": symmetric is not None}

    # u_kin over the cells
    if weight == "density":
        def u_kin_sq(s, corrected=True):
            num, den = kinetic_sums(s[:, 0], s[:, 1:], corrected=corrected)
            return num / den
    else:
        def u_kin_sq(s, corrected=True):
            num, _ = kinetic_sums(s[:, 0], s[:, 1:], corrected=corrected)
            return num * h**D / N  # 2K/(mN) = u_kin^2
    u2, u2_err = jackknife(stacked, u_kin_sq)
    out["u_kin"], out["u_kin_err"] = _u_from_u2(u2, u2_err, R)
    out["u_kin_raw"] = math.sqrt(max(u_kin_sq(stacked, corrected=False), 0.0))
    out["u_kin_squared"], out["u_kin_squared_err"] = u2, u2_err

    # u_kin on the low Fourier modes of v = j/n0
    v = j / n0  # (R, D, cells...)
    c = np.fft.fftn(v, axes=tuple(range(-D, 0))) / np.prod(cells)
    keep = np.ones(cells, dtype=bool)
    for k, nk in enumerate(cells):
        wave = np.abs(np.fft.fftfreq(nk, 1.0 / nk)) <= kmax
        keep &= wave.reshape([-1 if i == k else 1 for i in range(D)])
    keep[(0,) * D] = False  # the mean flow (centre-of-mass drift) is not convection
    ck = c[:, :, keep]  # (R, D, modes)

    def k_modes(s, corrected=True):
        p = np.abs(s.mean(0)) ** 2
        if corrected and s.shape[0] > 1:
            p = p - (s.real.var(0, ddof=1) + s.imag.var(0, ddof=1)) / s.shape[0]
        return float(p.sum())

    u2m, u2m_err = jackknife(ck, k_modes)
    out["u_kin_modes"], out["u_kin_modes_err"] = _u_from_u2(u2m, u2m_err, R)
    out["u_kin_modes_raw"] = math.sqrt(max(k_modes(ck, corrected=False), 0.0))
    out["u_kin_modes_squared"], out["u_kin_modes_squared_err"] = u2m, u2m_err

    # projections on the shapes
    for key, s in shapes.items():
        name = "mode_amplitude" if key == "mode" else "hydro_field_amplitude"
        out.update(_projection(f, stacked, v, s, key, name, weight, n0))
    if "hydro" not in shapes:
        out.update(hydro_field_amplitude=None, hydro_field_amplitude_err=None,
                   correlation_hydro=None, correlation_hydro_err=None)
    out.update(_ranges(n, j, e, f.mass, block or default_block(cells)))
    return out


def _projection(f: CellFields, stacked: np.ndarray, v: np.ndarray, s: np.ndarray, key: str, name: str, weight: str,
                n0: float) -> dict:
    """The amplitude of the flow along the shape s, its correlation with it and their errors."""
    R, D = f.realisations, f.dim
    norm = float(np.sum(s**2))
    if norm <= 0:
        raise GrainflowInputError(f"the {key} shape is zero everywhere")
    rms = math.sqrt(norm / np.prod(f.shape))
    out: dict = {}
    if weight == "density":
        s2 = _component_sum([s[k] * s[k] for k in range(D)])

        def numerator(x):  # sum_c (mean j) . s, summed component by component, then over cells
            return float(_component_sum([x[:, 1 + k].mean(0) * s[k] for k in range(D)]).sum())

        def amplitude(x):
            return numerator(x) / float((x[:, 0].mean(0) * s2).sum())

        def correlation(x, corrected=True):
            num = numerator(x)
            jj, _ = kinetic_sums(x[:, 0], x[:, 1:], corrected=corrected)
            ss = float((x[:, 0].mean(0) * s2).sum())
            return num / math.sqrt(jj * ss) if jj > 0 and ss > 0 else float("nan")

        amp, amp_err = jackknife(stacked, amplitude)
    else:
        per_realisation = np.sum(v * s, axis=tuple(range(1, D + 2))) / norm
        amp = float(per_realisation.mean())
        amp_err = float(per_realisation.std(ddof=1) / math.sqrt(R)) if R > 1 else float("nan")

        def correlation(x, corrected=True):
            vbar = x.mean(0)
            num = float(np.sum(vbar * s))
            vv = float(np.sum(vbar**2))
            if corrected and x.shape[0] > 1:
                vv -= float(np.sum(x.var(0, ddof=1)) / x.shape[0])
            return num / math.sqrt(vv * norm) if vv > 0 else float("nan")

        stacked = v
    out[name], out[f"{name}_err"] = amp, amp_err
    out[f"correlation_{key}"], out[f"correlation_{key}_err"] = jackknife(stacked, correlation)
    out[f"correlation_{key}_raw"] = correlation(stacked, corrected=False)
    if key != "mode":
        return out
    out.update(mode_amplitude_err_realisations=amp_err, mode_amplitude_error_from="realisations",
               mode_amplitude_effective_samples=float(R), mode_amplitude_few_samples=R < FEW_SAMPLES)
    # the blocks inside each realisation too (their fields are not symmetrised: the
    # projection onto a shape with W's symmetries is the same either way)
    blocks = block_mode_amplitude(f.datasets, s, weight=weight, n0=n0) if f.datasets else None
    if blocks is not None:
        out.update(mode_amplitude_err=blocks["err"], mode_amplitude_error_from="blocks",
                   mode_amplitude_effective_samples=blocks["effective_samples"],
                   mode_amplitude_few_samples=blocks["few_samples"], mode_amplitude_blocks=blocks)
    out.update(u_kin_mode=amp * rms, u_kin_mode_err=out["mode_amplitude_err"] * rms,
               u_kin_mode_err_realisations=amp_err * rms)
    return out


def _component_sum(terms: list[np.ndarray]) -> np.ndarray:
    """a_0 + a_1 (+ a_2), in that order (so that a 2D sum rounds as the written a x + b y)."""
    total = terms[0]
    for t in terms[1:]:
        total = total + t
    return total


def _ranges(n: np.ndarray, j: np.ndarray, e: np.ndarray, mass: float, block: Sequence[int]) -> dict:
    """Density contrast and ratio, temperature range, on coarse blocks of the ensemble means."""
    D = j.shape[1]
    nbar, jbar, ebar = n.mean(0), j.mean(0), e.mean(0)
    cn = coarse_blocks(nbar, block)
    with np.errstate(invalid="ignore", divide="ignore"):
        cu = [coarse_blocks(jbar[k], block) / cn for k in range(D)]
        cT = 2 / D * (coarse_blocks(ebar, block) / cn - 0.5 * mass * sum(x**2 for x in cu))
    cn = cn / math.prod(block)
    finite_T = cT[np.isfinite(cT)]
    return dict(
        density_contrast=float((cn.max() - cn.min()) / cn.mean()),
        density_ratio=float(cn.max() / cn.min()) if cn.min() > 0 else float("inf"),
        density_min=float(cn.min()), density_max=float(cn.max()),
        temperature_range=float(finite_T.max() - finite_T.min()) if finite_T.size else float("nan"),
        temperature_min=float(finite_T.min()) if finite_T.size else float("nan"),
        temperature_max=float(finite_T.max()) if finite_T.size else float("nan"),
        block=list(block),
    )


def ensemble_fields(datasets) -> xr.Dataset:
    """Ensemble-mean fields per cell with standard errors (`CellFields.mean_fields`)."""
    return CellFields.from_datasets(datasets, minimum=2).mean_fields()


__all__ = ["WEIGHTS", "coarse_blocks", "default_block", "ensemble_fields", "flow_estimates", "reflection_symmetrize"]
