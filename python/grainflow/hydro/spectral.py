"""The Fourier machinery of the solver: rfft2, spectral derivatives, the 3/2-padded grid."""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft


class Spectral:
    """rfft2 on an (nx, ny) periodic grid, derivatives, and the 3/2-padded grid."""

    def __init__(self, lengths, shape):
        self.Lx, self.Ly = lengths
        self.nx, self.ny = shape
        self.mx, self.my = 3 * self.nx // 2, 3 * self.ny // 2
        kx = 2 * np.pi * sfft.fftfreq(self.nx, self.Lx / self.nx)
        ky = 2 * np.pi * sfft.rfftfreq(self.ny, self.Ly / self.ny)
        kx[self.nx // 2] = 0.0  # Nyquist: zero derivative (keeps D skew-symmetric on real fields)
        ky[-1] = 0.0 if self.ny % 2 == 0 else ky[-1]
        # derivatives have no content on the Nyquist lines (kx = nx/2 row, ky = ny/2
        # column), so every rate lives in the projected space the state lives in
        keep = np.ones((self.nx, self.ny // 2 + 1))
        keep[self.nx // 2, :] = 0.0
        keep[:, -1] = 0.0
        self.ikx, self.iky = 1j * kx[:, None] * keep, 1j * ky[None, :] * keep
        self.k2 = kx[:, None] ** 2 + ky[None, :] ** 2

    def fwd(self, f):
        return sfft.rfft2(f, norm="forward")

    def inv(self, F):
        return sfft.irfft2(F, s=(self.nx, self.ny), norm="forward")

    def project(self, f):
        """Drop the Nyquist modes: derivatives vanish there, so nothing would damp them."""
        F = self.fwd(f)
        F[self.nx // 2, :] = 0.0
        F[:, -1] = 0.0
        return self.inv(F)

    def dx(self, F):
        return self.ikx * F

    def dy(self, F):
        return self.iky * F

    def to_fine(self, F):
        """Coarse coefficients -> values on the padded grid (Nyquist modes dropped)."""
        nx, ny, mx, my = self.nx, self.ny, self.mx, self.my
        G = np.zeros((mx, my // 2 + 1), dtype=complex)
        h = nx // 2
        G[:h, : ny // 2] = F[:h, : ny // 2]
        G[mx - h + 1:, : ny // 2] = F[nx - h + 1:, : ny // 2]
        return sfft.irfft2(G, s=(mx, my), norm="forward")

    def from_fine(self, g):
        """Values on the padded grid -> coarse coefficients (truncation, Nyquist dropped)."""
        nx, ny, mx = self.nx, self.ny, self.mx
        G = sfft.rfft2(g, norm="forward")
        F = np.zeros((nx, ny // 2 + 1), dtype=complex)
        h = nx // 2
        F[:h, : ny // 2] = G[:h, : ny // 2]
        F[nx - h + 1:, : ny // 2] = G[mx - h + 1:, : ny // 2]
        return F
