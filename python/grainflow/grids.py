"""Uniform periodic grids and their Fourier wavenumbers.

One convention everywhere (docs/conventions.md): x_i = i L / n,
i = 0..n-1, axis 0 = x, `indexing="ij"`. The discrete Fourier transform of a
field f on this grid is numpy's unnormalised one, F_k = sum_j f_j e^{-i k x_j},
so that the Fourier coefficient of the paper's orthonormal basis psi (Eq. psi)
is hat f = sqrt(V) F_k / N.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import scipy.fft as sfft

from .errors import GrainflowInputError
from .validation import check_memory, field_array, lengths_for, shape_of


def coordinates(lengths: Sequence[float], shape: Sequence[int]) -> list[np.ndarray]:
    """1D coordinate arrays x_i = i L / n of a periodic grid."""
    return [np.arange(n) * (L / n) for L, n in zip(lengths, shape, strict=False)]


def mesh(lengths: Sequence[float], shape: Sequence[int]) -> list[np.ndarray]:
    """Full coordinate arrays (indexing="ij")."""
    return list(np.meshgrid(*coordinates(lengths, shape), indexing="ij"))


def wavenumbers(lengths: Sequence[float], shape: Sequence[int], *, sparse: bool = True) -> list[np.ndarray]:
    """Angular wavenumbers k = 2 pi alpha / L per axis, broadcastable to `shape`."""
    ks = [2.0 * np.pi * np.fft.fftfreq(n, d=L / n) for L, n in zip(lengths, shape, strict=False)]
    return list(np.meshgrid(*ks, indexing="ij", sparse=sparse))


def spectral_gradient(F_hat: np.ndarray, k: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The gradient of the real periodic field whose full FFT is F_hat (k from
    `wavenumbers`): the one spectral-derivative kernel of the theory modules."""
    return [sfft.ifftn(1j * ki * F_hat).real for ki in k]


def mode_indices(shape: Sequence[int]) -> list[np.ndarray]:
    """Integer mode numbers alpha (signed) per axis, broadcastable to `shape`."""
    return list(np.meshgrid(*[np.rint(np.fft.fftfreq(n, d=1.0 / n)).astype(int) for n in shape],
                            indexing="ij", sparse=True))


def sample_potential(W, lengths, shape=None, *, name: str = "W") -> np.ndarray:
    """Potential values on the grid: `W` is an array, or a callable W(x, y[, z]) with `shape`
    that returns an array of exactly that shape (a broadcast (nx,) or scalar is refused: it
    would silently make W constant along an axis)."""
    if callable(W):
        if shape is None:
            raise GrainflowInputError(f"{name} is a callable: pass shape=(nx, ny[, nz]) as well")
        shape = shape_of("shape", shape)
        L = lengths_for("lengths", lengths, len(shape))
        check_memory("shape", 8.0 * 24 * math.prod(shape), f"a grid of shape {shape}")
        values = W(*mesh(L, shape))
        if np.shape(values) != shape:
            raise GrainflowInputError(f"{name}(x, ...) returned shape {np.shape(values)}, not the grid's {shape}: "
                                      "return an array over the mesh (np.full_like(x, c) for a constant)")
        return field_array(f"{name}(x, ...)", values)
    arr = field_array(name, W)
    if shape is not None and shape_of("shape", shape) != arr.shape:
        raise GrainflowInputError(f"shape={tuple(shape)} does not match {name}.shape={arr.shape}")
    lengths_for("lengths", lengths, arr.ndim)
    return arr


def spectral_tail_fraction(values: np.ndarray, fraction: float = 1.0 / 3.0) -> float:
    """Share of the (mean-free) spectral energy of `values` in the outer band of
    modes, |alpha_i| > (1 - fraction) * n_i / 2 along any axis (the outer
    `fraction` of the resolved index range): a resolution measure, 0 for a
    field well resolved by the grid."""
    F = np.fft.fftn(values)
    F.flat[0] = 0.0
    power = np.abs(F) ** 2
    total = power.sum()
    if total == 0.0:
        return 0.0
    outer = np.zeros(values.shape, dtype=bool)
    for axis, alpha in enumerate(mode_indices(values.shape)):
        n = values.shape[axis]
        outer = outer | (np.abs(alpha) > (1.0 - fraction) * n / 2.0)
    return float(power[outer].sum() / total)


def pad_spectrum(F: np.ndarray, shape: Sequence[int]) -> np.ndarray:
    """Embed the unnormalised DFT `F` of a grid into a larger grid of `shape`,
    so that ifftn of the result (times prod(shape)/F.size) is the trigonometric
    interpolant of the original samples. An even grid's Nyquist coefficient is
    split equally between +n/2 and -n/2, which keeps the interpolant real."""
    out = F
    for axis, m in enumerate(shape):
        n = out.shape[axis]
        if m < n:
            raise ValueError("pad_spectrum only enlarges")
        src = np.moveaxis(out, axis, 0)
        dst = np.zeros((m,) + src.shape[1:], dtype=complex)
        h = n // 2
        if n % 2 == 0:
            dst[:h] = src[:h]
            if n - h - 1 > 0:
                dst[m - (n - h - 1):] = src[h + 1:]
            dst[h] += 0.5 * src[h]
            dst[m - h] += 0.5 * src[h]
        else:
            dst[: h + 1] = src[: h + 1]
            dst[m - h:] = src[h + 1:]
        out = np.moveaxis(dst, 0, axis)
    return out


def fold_spectrum(F: np.ndarray, shape: Sequence[int]) -> np.ndarray:
    """Unnormalised DFT on a coarse grid of `shape` of the band-limited field
    whose DFT on a finer grid is `F`: sampling the field at the coarse points
    folds (aliases) every fine mode onto its residue modulo n. Exact."""
    out = F
    for axis, n in enumerate(shape):
        src = np.moveaxis(out, axis, 0)
        m = src.shape[0]
        p = m - 1 - m // 2  # numpy order: positions 0..p hold signed 0..p, the rest signed k - m
        dst = np.zeros((n,) + src.shape[1:], dtype=src.dtype)
        for first, last, shift in ((0, p + 1, 0), (p + 1, m, -m)):
            k = first
            while k < last:  # contiguous runs of residues: a handful of slice additions
                r = (k + shift) % n
                run = min(n - r, last - k)
                dst[r:r + run] += src[k:k + run]
                k += run
        out = np.moveaxis(dst, 0, axis)
    return out


def spectral_sample(f: np.ndarray, lengths: Sequence[float], *points: np.ndarray) -> np.ndarray:
    """The trigonometric interpolant of f (given on the grid x_i = i L/n of each axis) on the
    tensor grid of `points` (one 1D array of coordinates per axis): separable DFT matrices,
    the Nyquist modes split symmetrically so that the interpolant of a real field is real."""
    f = np.asarray(f, dtype=float)
    if f.ndim != len(points) or f.ndim != len(lengths):
        raise GrainflowInputError(f"spectral_sample needs one coordinate array per axis of f ({f.ndim}), got "
                                  f"{len(points)} arrays and {len(lengths)} lengths")
    F = np.fft.fftn(f) / f.size

    def basis(n, L, pts):
        k = np.fft.fftfreq(n, 1.0 / n)
        E = np.exp(2j * np.pi * np.outer(np.asarray(pts, dtype=float), k) / L)
        if n % 2 == 0:
            E[:, n // 2] = np.cos(2 * np.pi * (n // 2) * np.asarray(pts, dtype=float) / L)
        return E

    E = [basis(n, L, p) for n, L, p in zip(f.shape, lengths, points, strict=True)]
    if f.ndim == 2:
        return np.real(E[0] @ F @ E[1].T)
    out = F
    for axis, Ek in enumerate(E):  # contract axis k of the spectrum with its DFT matrix
        out = np.moveaxis(np.tensordot(Ek, out, axes=([1], [axis])), 0, axis)
    return np.real(out)


def spectral_interpolant(values: np.ndarray, lengths: Sequence[float]) -> Callable:
    """W(x, y[, z]) as the trigonometric interpolant of `values` on the grid x_i = i L/n,
    evaluated on tensor grids (`np.meshgrid(..., indexing="ij")` arrays, as the solvers and
    the MD cell grid pass them)."""
    values = np.asarray(values, dtype=float)
    L = tuple(float(v) for v in lengths)

    def W(*X):
        X = [np.asarray(x, dtype=float) for x in X]
        if len(X) != values.ndim or any(x.shape != X[0].shape for x in X) or X[0].ndim != values.ndim:
            raise GrainflowInputError(f"this interpolated potential is evaluated on {values.ndim}D meshgrid arrays")
        axes = [np.moveaxis(x, k, 0).reshape(x.shape[k], -1)[:, 0] for k, x in enumerate(X)]
        return spectral_sample(values, L, *axes)

    return W
