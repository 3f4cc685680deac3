"""Nonlinear granular hydrodynamics to steady state on a 2D periodic box
(Supplemental Material, Eqs. contfull - Gfull), beyond the O(W^2) perturbation theory.

    ds = steady_state(W, (Lx, Ly), DeltaModel(0.85, 0.1643, 0.028), n0=0.028, shape=(128, 32))

Fields: density n, momentum density j = m n u (conservative, so that total momentum
changes only by the external force, exactly), temperature T. D = 2.

    dn/dt = -div j                                                      Eq. (contfull)
    dj/dt = -div(j u + p I - Sigma) - n grad W                           Eq. (velfull)
    (D/2) n (dT/dt + u.grad T) = -(D/2) n G - p div u + Sigma : grad u - div q   Eq. (tempfull)
    Sigma = eta (grad u + grad u^T - (2/D) I div u),  q = -kappa grad T - mu grad n

Discretisation: Fourier pseudo-spectral; every nonlinear term is evaluated on the
3/2-padded grid and truncated (3/2 rule). Time stepping: IMEX Euler (the one-stage
IMEX Runge-Kutta pair): the stiff diffusion div(eta grad u) and div(kappa grad T),
with their coefficients frozen at the start of the step, implicitly (preconditioned
conjugate gradients: the operators are symmetric positive definite); everything else
explicitly, with a CFL-limited step. The implicit and explicit copies of the diffusion
cancel at a fixed point, so the converged state solves the steady equations exactly
(the step size only sets how fast it gets there). The march stops when the largest
rate of change of any field, in units n0, sqrt(T0/m), T0 per unit time, is below tol.

Transport model: `DeltaModel` (first-Sonine coefficients evaluated at the local n, T,
`DeltaTransport`), or any object with vectorised callables p, G, eta, kappa, mu of
(n, T) and a `mass` (e.g. `kinetics.ReferenceState`).
"""

from __future__ import annotations

import io
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.fft as sfft
import xarray as xr

from . import __version__
from .errors import GrainflowError, GrainflowInputError
from .io import atomic_write_bytes
from .kinetics import SQ2PI, SQPI2, DeltaModel, nu_eta_star, nu_kappa_star, zeta_star
from .validation import positive

D = 2  # the Delta-model coefficients are for hard disks


class SolverError(GrainflowError, RuntimeError):
    """The march could not reach a steady state. `.result` holds the last good state
    (an xarray Dataset, with the residual history) so nothing is lost."""

    def __init__(self, message: str, result: xr.Dataset | None = None):
        super().__init__(message)
        self.result = result


# --- transport models -------------------------------------------------------------------

class DeltaTransport:
    """The Delta model's hydrodynamic functions at a local state (n, T), vectorised.

    First-Sonine expressions (kinetics.py) evaluated with Delta* = Delta / sqrt(2T/m) and
    a2(T) = a2 + X ln(T/T_st) (the homogeneous normal solution to first order in
    ln(T/T_st), exact slope X at T_st) at each point. Approximations away from T_st,
    all exact at the reference state (tests/test_hydro.py linearises them):
    - eta = T/(sigma v0 nu_eta*(Delta*, a2(T))), mu = (2T^2/(m n)) a2(T)/(sigma v0 nu_kappa*);
    - kappa = (2T/m)(1 + 2 a2(T) + X)/(sigma v0 (nu_kappa* - G_T*)), with X held at its T_st
      value and G_T* = dG/dT / (n sigma v0) at the local T (= (3/2) zeta* + T dzeta*/dT);
    - G = zeta T = n sigma v0 T zeta*(Delta*, a2(T)); p = n T (or Enskog, as DeltaModel).
    """

    def __init__(self, model: DeltaModel):
        self.model = model
        self.mass, self.sigma = model.mass, model.diameter
        self.alpha, self.delta = model.alpha, model.delta
        self.T_st, self.a2_st, self.X = model.steady_temperature, model.a2, model.X
        self.n0, self.T0 = model.density, model.steady_temperature

    def _local(self, T):
        v0 = np.sqrt(2 * T / self.mass)
        return v0, self.delta / v0, self.a2_st + self.X * np.log(T / self.T_st)

    def p(self, n, T):
        return self.model.p(n, T)  # n T, or the Enskog pressure: the one copy, in kinetics.DeltaModel

    def G(self, n, T):
        v0, ds, a2 = self._local(T)
        return n * self.sigma * v0 * T * zeta_star(self.alpha, ds, a2)

    def G_T_star(self, T):
        v0, ds, a2 = self._local(T)
        a = self.alpha
        dz_dds = SQPI2 * (-SQ2PI * a - 4 * ds * (1 - a2 / 16))
        dz_da2 = SQPI2 * (3 * (1 - a * a) / 16 + ds**2 / 8)
        return 1.5 * zeta_star(a, ds, a2) - 0.5 * ds * dz_dds + self.X * dz_da2

    def eta(self, n, T):
        v0, ds, a2 = self._local(T)
        return T / (self.sigma * v0 * nu_eta_star(self.alpha, ds, a2)) + 0 * n

    def kappa(self, n, T):
        v0, ds, a2 = self._local(T)
        return (2 * T / self.mass) * (1 + 2 * a2 + self.X) / (
            self.sigma * v0 * (nu_kappa_star(self.alpha, ds, a2) - self.G_T_star(T))) + 0 * n

    def mu(self, n, T):
        v0, ds, a2 = self._local(T)
        return (2 * T**2 / self.mass) * a2 / (n * self.sigma * v0 * nu_kappa_star(self.alpha, ds, a2))


class CallableTransport:
    """A user's model: callables p, G, eta, kappa, mu of (n, T) (vectorised by numpy
    broadcasting when they accept arrays, element by element otherwise)."""

    def __init__(self, model):
        self.mass = float(getattr(model, "mass", getattr(model, "m", 1.0)))
        for name in ("p", "G", "eta", "kappa", "mu"):
            f = getattr(model, name, None)
            if not callable(f):
                raise GrainflowInputError(f"the transport model needs a callable {name}(n, T)")
            setattr(self, name, self._vectorised(f))

    @staticmethod
    def _vectorised(f):
        def g(n, T):
            try:
                out = np.asarray(f(n, T), dtype=float)
                if out.shape == np.broadcast(n, T).shape:
                    return out
            except (TypeError, ValueError):
                pass
            return np.vectorize(lambda a, b: float(f(a, b)))(n, T)
        return g


def transport_model(model):
    return DeltaTransport(model) if isinstance(model, DeltaModel) else CallableTransport(model)


# --- spectral machinery ------------------------------------------------------------------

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


def _pcg(apply_A, b, x0, precond, rtol, maxiter=500):
    """Preconditioned conjugate gradients for the SPD implicit diffusion operators."""
    x = x0.copy()
    r = b - apply_A(x)
    r0 = math.sqrt(float(np.vdot(r, r).real))
    if r0 == 0.0:
        return x, 0
    z = precond(r)
    p = z.copy()
    rz = float(np.vdot(r, z).real)
    for it in range(1, maxiter + 1):
        Ap = apply_A(p)
        alpha = rz / float(np.vdot(p, Ap).real)
        x += alpha * p
        r -= alpha * Ap
        if math.sqrt(float(np.vdot(r, r).real)) <= rtol * r0:
            return x, it
        z = precond(r)
        rz_new = float(np.vdot(r, z).real)
        p = z + (rz_new / rz) * p
        rz = rz_new
    return x, maxiter


@dataclass
class _State:
    n: np.ndarray
    jx: np.ndarray
    jy: np.ndarray
    T: np.ndarray


class _Solver:
    def __init__(self, W, lengths, model, shape):
        self.sp = Spectral(lengths, shape)
        self.tm = transport_model(model)
        self.m = self.tm.mass
        sp = self.sp
        W_hat = sp.fwd(W)
        self.W_hat = W_hat
        self.dWx_f, self.dWy_f = sp.to_fine(sp.dx(W_hat)), sp.to_fine(sp.dy(W_hat))
        self.cg_iterations = 0

    def rhs(self, s: _State, diagnostics: bool = False):
        """The explicit rates (dn/dt, djx/dt, djy/dt, dT/dt without the implicit diffusion)
        and the frozen diffusion coefficients (coarse grid); with `diagnostics`, also p
        and the heat flux for the output."""
        sp, tm, m = self.sp, self.tm, self.m
        N, JX, JY, TT = (sp.fwd(f) for f in (s.n, s.jx, s.jy, s.T))
        n_f, jx_f, jy_f, T_f = (sp.to_fine(F) for F in (N, JX, JY, TT))
        ux_f, uy_f = jx_f / (m * n_f), jy_f / (m * n_f)
        UX, UY = sp.from_fine(ux_f), sp.from_fine(uy_f)
        dux_dx, dux_dy = sp.to_fine(sp.dx(UX)), sp.to_fine(sp.dy(UX))
        duy_dx, duy_dy = sp.to_fine(sp.dx(UY)), sp.to_fine(sp.dy(UY))
        dn_dx, dn_dy = sp.to_fine(sp.dx(N)), sp.to_fine(sp.dy(N))
        dT_dx, dT_dy = sp.to_fine(sp.dx(TT)), sp.to_fine(sp.dy(TT))
        p_f = tm.p(n_f, T_f)
        eta_f, kappa_f, mu_f = tm.eta(n_f, T_f), tm.kappa(n_f, T_f), tm.mu(n_f, T_f)
        div_u = dux_dx + duy_dy
        sxx = eta_f * (2 * dux_dx - (2 / D) * div_u)
        syy = eta_f * (2 * duy_dy - (2 / D) * div_u)
        sxy = eta_f * (dux_dy + duy_dx)
        # The stiff parts, div(eta grad u) and div(kappa grad T), are left out of the
        # explicit rates and applied implicitly on the coarse grid (`step`), with the
        # same discrete operator that measures the residual: nothing stiff is explicit.
        ex_xx, ex_yy = sxx - eta_f * dux_dx, syy - eta_f * duy_dy  # eta (grad u^T - (2/D) I div u)
        ex_xy, ex_yx = sxy - eta_f * dux_dy, sxy - eta_f * duy_dx
        # momentum: -div(j u + p I - Sigma) - n grad W   (Eq. velfull, conservative form)
        fxx, fxy = jx_f * ux_f + p_f - ex_xx, jx_f * uy_f - ex_xy
        fyx, fyy = jy_f * ux_f - ex_yx, jy_f * uy_f + p_f - ex_yy
        RJX = -(sp.dx(sp.from_fine(fxx)) + sp.dy(sp.from_fine(fxy))) - sp.from_fine(n_f * self.dWx_f)
        RJY = -(sp.dx(sp.from_fine(fyx)) + sp.dy(sp.from_fine(fyy))) - sp.from_fine(n_f * self.dWy_f)
        RN = -(sp.dx(JX) + sp.dy(JY)) / m  # Eq. (contfull), j = m n u: linear in j, mass conserved exactly
        # temperature, Eq. (tempfull) divided by (D/2) n; the kappa part is implicit
        qx, qy = -(kappa_f * dT_dx + mu_f * dn_dx), -(kappa_f * dT_dy + mu_f * dn_dy)
        div_qmu = sp.to_fine(sp.dx(sp.from_fine(-mu_f * dn_dx)) + sp.dy(sp.from_fine(-mu_f * dn_dy)))
        heating = sxx * dux_dx + sxy * (dux_dy + duy_dx) + syy * duy_dy
        rT_f = (-(ux_f * dT_dx + uy_f * dT_dy) - tm.G(n_f, T_f)
                + (2 / (D * n_f)) * (-p_f * div_u + heating - div_qmu))
        RT = sp.from_fine(rT_f)
        explicit = tuple(sp.inv(F) for F in (RN, RJX, RJY, RT))
        coeffs = {"eta": tm.eta(s.n, s.T), "kappa": tm.kappa(s.n, s.T)}
        if not diagnostics:
            return explicit, coeffs
        extras = {"p": sp.inv(sp.from_fine(p_f)), "qx": sp.inv(sp.from_fine(qx)), "qy": sp.inv(sp.from_fine(qy))}
        return explicit, coeffs, extras

    def diffusion(self, b, x):
        """div(b grad x) on the coarse grid (spectral derivatives, pointwise b)."""
        sp = self.sp
        X = sp.fwd(x)
        gx, gy = sp.inv(sp.dx(X)), sp.inv(sp.dy(X))
        return sp.inv(sp.dx(sp.fwd(b * gx)) + sp.dy(sp.fwd(b * gy)))

    def implicit_solve(self, a, b, dt, rhs, x0, rtol):
        """Solve a x - dt div(b grad x) = rhs (SPD) by PCG, preconditioned by the
        constant-coefficient operator with the mean a and b."""
        sp = self.sp
        # preconditioner: the constant-coefficient operator with the mean a and b
        # (measured better here than a Jacobi-scaled variant, 38e3 vs 133e3 iterations)
        abar, bbar = float(np.mean(a)), float(np.mean(b))
        inv_symbol = 1.0 / (abar + dt * bbar * sp.k2)

        def apply_A(x):
            return a * x - dt * self.diffusion(b, x)

        def precond(r):
            return sp.inv(sp.fwd(r) * inv_symbol)

        x, it = _pcg(apply_A, rhs, x0, precond, rtol)
        self.cg_iterations += it
        return x

    def step(self, s: _State, dt: float, explicit, coeffs, rtol: float) -> _State:
        """One IMEX Euler step: explicit rates at s, then backward Euler for the
        diffusion with coefficients frozen at s:
            m n' u' - dt div(eta grad u') = j + dt R_j,   (D/2) n' T' - dt div(kappa grad T') = (D/2) n' (T + dt R_T)."""
        m = self.m
        RN, RJX, RJY, RT = explicit
        n_new = s.n + dt * RN
        eta, kappa = coeffs["eta"], coeffs["kappa"]
        a = m * n_new
        new_u = []
        for R, j in ((RJX, s.jx), (RJY, s.jy)):
            new_u.append(self.implicit_solve(a, eta, dt, j + dt * R, j / (m * s.n), rtol))
        aT = (D / 2) * n_new
        T_new = self.implicit_solve(aT, kappa, dt, aT * (s.T + dt * RT), s.T, rtol)
        P = self.sp.project
        return _State(P(n_new), P(a * new_u[0]), P(a * new_u[1]), P(T_new))


def _colour_period(n: int) -> int:
    """The smallest period >= 3 that divides n: grid points of one colour are then at
    least 3 apart, so their 3 x 3 stencils never overlap (periodic wrap included)."""
    return next(p for p in range(3, n + 1) if n % p == 0)


class _LogForm:
    """The steady equations in the variables the Newton iteration works with:
    s = ln(n/n0), ux/c, uy/c, th = ln(T/T0) (c = sqrt(T0/m)), plus a multiplier lam.

    Why the log form: at the paper's W0 = 2 the density spans e^8.5, and a Fourier
    series of n itself carries truncation errors of ~1e-5 n_max, which is the whole
    density in the sparse cells (the conservative form then stalls there). ln n, u and
    T are smooth everywhere, n = n0 exp(s) is positive on every grid, and
    grad p / n = grad(p/n) + (p/n) grad s, mu grad n = (mu n) grad s stay smooth too.

    Rows (all evaluated on the 3/2-padded grid, Galerkin-truncated):
      ds/dt = -(u.grad s + div u)                                   Eq. (contfull) / n
      (n/n0) du/dt / c                                              Eq. (velfull) / (m n0 c)
      (n/n0) dT/dt / T0                                             Eq. (tempfull) / ((D/2) n0 T0)
    The momentum and temperature rows are weighted by n: their 1/n-amplified terms
    (div Sigma / n, div q / n) are then linear in s, which keeps Newton's quadratic
    term small in the sparse cells (unweighted, a full Newton step that changed s by
    0.1 there raised the residual from 3.8e-4 to 0.40, where the linear model predicts 0).

    State space: Fourier modes with |kx| < (2/3) nx/2 and |ky| < (2/3) ny/2. On those the
    second-order finite-difference Jacobian that preconditions GMRES differs from the
    spectral one by a bounded factor (the central difference of a mode at k h = 2 pi/3
    is 0.41 of its spectral value; at the Nyquist mode it is 0), which keeps GMRES at
    2-40 iterations on any grid; with every mode kept it stalled at 128 x 32.
    The modes outside are pinned to zero by their own rows (-x), and the total mass by
    the last row, mean(n)/n0 - 1 = 0, with lam a uniform source in the s rows that
    makes the system square (it comes out 0: the s rows integrate to zero by mass
    conservation).
    """

    def __init__(self, solver: _Solver, n0: float, T0: float, keep: float = 2.0 / 3.0):
        sp = self.sp = solver.sp
        self.solver, self.tm, self.m = solver, solver.tm, solver.m
        self.shape = (sp.nx, sp.ny)
        self.N = sp.nx * sp.ny
        self.n0, self.T0, self.c = n0, T0, math.sqrt(T0 / solver.m)
        self.hx, self.hy = sp.Lx / sp.nx, sp.Ly / sp.ny
        self.dWx, self.dWy = sp.inv(sp.dx(solver.W_hat)), sp.inv(sp.dy(solver.W_hat))
        kx = np.abs(sfft.fftfreq(sp.nx, 1.0 / sp.nx))[:, None]
        ky = sfft.rfftfreq(sp.ny, 1.0 / sp.ny)[None, :]
        self.keep = ((kx < keep * sp.nx / 2) & (ky < keep * sp.ny / 2)).astype(float)
        self.evaluations = 0
        self.krylov_iterations = 0
        self._pattern = self._jacobian_pattern()

    # -- state <-> unknowns
    def filter(self, f):
        return self.sp.inv(self.sp.fwd(f) * self.keep)

    def fields(self, y):
        N = self.N
        return [y[i * N:(i + 1) * N].reshape(self.shape) for i in range(4)]

    def pack(self, st: _State) -> np.ndarray:
        f = (np.log(st.n / self.n0), st.jx / (self.m * st.n * self.c), st.jy / (self.m * st.n * self.c),
             np.log(st.T / self.T0))
        return np.concatenate([self.filter(g).ravel() for g in f] + [np.zeros(1)])

    def unpack(self, y) -> _State:
        s, ux, uy, th = (self.filter(f) for f in self.fields(y))
        n = self.n0 * np.exp(s)
        return _State(n, self.m * n * ux * self.c, self.m * n * uy * self.c, self.T0 * np.exp(th))

    def weights(self, y):
        """d(row)/d(unknown) of the time derivatives: the pseudo-time 'mass matrix'."""
        s, _, _, th = (self.filter(f) for f in self.fields(y))
        w = np.exp(s).ravel()
        return np.concatenate([np.ones(self.N), w, w, w * np.exp(th).ravel(), np.zeros(1)])

    # -- the spectral residual
    def rows(self, y, diagnostics=False):
        sp, tm, m, c = self.sp, self.tm, self.m, self.c
        S, UX, UY, TH = (sp.fwd(f) * self.keep for f in self.fields(y))
        UX, UY = UX * c, UY * c
        fine = sp.to_fine
        s_f, ux_f, uy_f, th_f = fine(S), fine(UX), fine(UY), fine(TH)
        ds_x, ds_y = fine(sp.dx(S)), fine(sp.dy(S))
        dux_x, dux_y, duy_x, duy_y = fine(sp.dx(UX)), fine(sp.dy(UX)), fine(sp.dx(UY)), fine(sp.dy(UY))
        dth_x, dth_y = fine(sp.dx(TH)), fine(sp.dy(TH))
        w = np.exp(s_f)
        n_f, T_f = self.n0 * w, self.T0 * np.exp(th_f)
        p_f = tm.p(n_f, T_f)
        eta, kappa, mu = tm.eta(n_f, T_f), tm.kappa(n_f, T_f), tm.mu(n_f, T_f)
        p_over_n = p_f / n_f
        PN = sp.from_fine(p_over_n)
        dpn_x, dpn_y = fine(sp.dx(PN)), fine(sp.dy(PN))
        div_u = dux_x + duy_y
        sxx, sxy = eta * (dux_x - duy_y), eta * (dux_y + duy_x)  # Sigma for D = 2 (syy = -sxx)
        SXX, SXY = sp.from_fine(sxx), sp.from_fine(sxy)
        divS_x, divS_y = fine(sp.dx(SXX) + sp.dy(SXY)), fine(sp.dx(SXY) - sp.dy(SXX))
        qx = -(kappa * T_f * dth_x + mu * n_f * ds_x)  # q = -kappa grad T - mu grad n
        qy = -(kappa * T_f * dth_y + mu * n_f * ds_y)
        QX, QY = sp.from_fine(qx), sp.from_fine(qy)
        div_q = fine(sp.dx(QX) + sp.dy(QY))
        r_s = -(ux_f * ds_x + uy_f * ds_y + div_u)
        # (n/n0) du/dt = (n/n0) [-(u.grad) u - grad(p)/(m n) - grad W/m] + div Sigma/(m n0)
        r_ux = (w * (-(ux_f * dux_x + uy_f * dux_y) - (dpn_x + p_over_n * ds_x) / m - self.solver.dWx_f / m)
                + divS_x / (m * self.n0)) / c
        r_uy = (w * (-(ux_f * duy_x + uy_f * duy_y) - (dpn_y + p_over_n * ds_y) / m - self.solver.dWy_f / m)
                + divS_y / (m * self.n0)) / c
        heating = sxx * (dux_x - duy_y) + sxy * (dux_y + duy_x)
        r_T = (w * (-T_f * (ux_f * dth_x + uy_f * dth_y) - tm.G(n_f, T_f))
               + (2 / (D * self.n0)) * (-p_f * div_u + heating - div_q)) / self.T0
        out = [sp.inv(sp.from_fine(f) * self.keep) for f in (r_s, r_ux, r_uy, r_T)]
        if not diagnostics:
            return out
        return out, {"p": sp.inv(sp.from_fine(p_f)), "qx": sp.inv(QX), "qy": sp.inv(QY)}

    def residual(self, y):
        self.evaluations += 1
        N = self.N
        out = np.empty_like(y)
        for i, (x, r) in enumerate(zip(self.fields(y), self.rows(y), strict=False)):
            out[i * N:(i + 1) * N] = (r - (x - self.filter(x))).ravel()
        out[:N] += y[4 * N]
        out[4 * N] = np.mean(np.exp(self.filter(self.fields(y)[0]))) - 1.0
        return out

    def physical_residual(self, y, G) -> float:
        """max of |dn/dt|/n0, |dj/dt|/(n0 c), |dT/dt|/T0 of the discrete steady equations
        (the same measure as the march's), lam included: the log form conserves mass only
        to truncation error, and lam is that defect (reported as `mass_source_rate`).
        G = residual(y): its kept modes are the rows (lam is a k = 0 term, so kept too)."""
        r_s, r_ux, r_uy, r_T = (self.filter(f) for f in self.fields(G))
        s, ux, uy, _ = (self.filter(f) for f in self.fields(y))
        w = np.exp(s)
        dn = w * r_s  # (dn/dt)/n0
        return float(max(np.abs(dn).max(), np.abs(self.m * r_ux + ux * dn).max(),
                         np.abs(self.m * r_uy + uy * dn).max(), np.abs(r_T / w).max()))

    # -- the finite-difference preconditioner
    def fd_rows(self, y):
        """The same rows with second-order central differences (compact div(b grad f))."""
        tm, m, hx, hy, c = self.tm, self.m, self.hx, self.hy, self.c
        s, ux, uy, th = self.fields(y)
        ux, uy = ux * c, uy * c

        def sh(f, k, axis):
            return np.roll(f, -k, axis)

        def cx(f):
            return (sh(f, 1, 0) - sh(f, -1, 0)) / (2 * hx)

        def cy(f):
            return (sh(f, 1, 1) - sh(f, -1, 1)) / (2 * hy)

        def div_b_grad(b, f):
            return sum((0.5 * (b + sh(b, 1, a)) * (sh(f, 1, a) - f) - 0.5 * (b + sh(b, -1, a)) * (f - sh(f, -1, a))) / h**2
                       for a, h in ((0, hx), (1, hy)))
        w = np.exp(s)
        n, T = self.n0 * w, self.T0 * np.exp(th)
        p, eta, kappa, mu = tm.p(n, T), tm.eta(n, T), tm.kappa(n, T), tm.mu(n, T)
        pn = p / n
        dux_x, dux_y, duy_x, duy_y = cx(ux), cy(ux), cx(uy), cy(uy)
        div_u = dux_x + duy_y
        r_s = -(ux * cx(s) + uy * cy(s) + div_u)
        r_ux = (w * (-(ux * dux_x + uy * dux_y) - (cx(pn) + pn * cx(s)) / m - self.dWx / m)
                + (div_b_grad(eta, ux) - cx(eta * duy_y) + cy(eta * duy_x)) / (m * self.n0)) / c
        r_uy = (w * (-(ux * duy_x + uy * duy_y) - (cy(pn) + pn * cy(s)) / m - self.dWy / m)
                + (div_b_grad(eta, uy) + cx(eta * dux_y) - cy(eta * dux_x)) / (m * self.n0)) / c
        sxx, sxy = eta * (dux_x - duy_y), eta * (dux_y + duy_x)
        heating = sxx * (dux_x - duy_y) + sxy * (dux_y + duy_x)
        r_T = (w * (-(ux * cx(T) + uy * cy(T)) - tm.G(n, T))
               + (2 / (D * self.n0)) * (-p * div_u + heating + div_b_grad(kappa, T) + div_b_grad(mu * n, s))) / self.T0
        return np.concatenate([f.ravel() for f in (r_s, r_ux, r_uy, r_T)])

    def _jacobian_pattern(self):
        """For each (field, colour): the perturbed unknowns and the rows they reach (a
        3 x 3 neighbourhood in all four rows), so that one evaluation per colour gives
        all those columns (graph colouring of the stencil)."""
        nx, ny = self.shape
        N, px, py = self.N, _colour_period(nx), _colour_period(ny)
        I, J = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        pattern = []
        for f in range(4):
            for a in range(px):
                for b in range(py):
                    ii, jj = I[a::px, b::py].ravel(), J[a::px, b::py].ravel()
                    rows, cols = [], []
                    for di in (-1, 0, 1):
                        for dj in (-1, 0, 1):
                            r = ((ii + di) % nx) * ny + (jj + dj) % ny
                            for g in range(4):
                                rows.append(g * N + r)
                                cols.append(f * N + ii * ny + jj)
                    pattern.append((f * N + ii * ny + jj, np.concatenate(rows), np.concatenate(cols)))
        return pattern

    def fd_jacobian(self, y, eps=1e-7):
        import scipy.sparse as sps
        base = self.fd_rows(y)
        vals, rows, cols = [], [], []
        for perturbed, r, c in self._pattern:
            yp = y.copy()
            yp[perturbed] += eps
            vals.append(((self.fd_rows(yp) - base) / eps)[r])
            rows.append(r)
            cols.append(c)
        return sps.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                              shape=(4 * self.N, 4 * self.N))

    def bordered_jacobian(self, y):
        """The finite-difference Jacobian bordered with the mass row and the lam column."""
        import scipy.sparse as sps
        N = self.N
        w = np.exp(self.fields(y)[0]).ravel()
        lam_col = sps.csc_matrix((np.ones(N), (np.arange(N), np.zeros(N, dtype=int))), shape=(4 * N, 1))
        mass_row = sps.csc_matrix((w / N, (np.zeros(N, dtype=int), np.arange(N))), shape=(1, 4 * N))
        return sps.bmat([[self.fd_jacobian(y), lam_col], [mass_row, None]], format="csc")

    def preconditioner(self, bordered, weights, tau):
        """(weights/tau - J_FD)^-1 by sparse LU, applied inside the kept modes (the pinned
        modes have the exact inverse)."""
        import scipy.sparse as sps
        import scipy.sparse.linalg as spla
        N = self.N
        lu = spla.splu((sps.diags(weights) / tau - bordered).tocsc())

        def apply(r):
            kept = np.concatenate([self.filter(f).ravel() for f in self.fields(r)])
            z = lu.solve(np.concatenate([kept, r[4 * N:]]))
            out = np.concatenate([self.filter(f).ravel() for f in self.fields(z)] + [z[4 * N:]])
            out[:4 * N] += (r[:4 * N] - kept) / (1.0 + weights[:4 * N] / tau)
            return out
        return apply


def _newton_ptc(system: _LogForm, y, *, tol, maxiter, tau, krylov_rtol=1e-3, on_iteration=None,
                stall_window=40):
    """Pseudo-transient continuation (implicit Euler steps of growing size tau, Newton in
    the limit) on the log-form rows, with GMRES preconditioned by the finite-difference
    Jacobian. A step is accepted when it lowers |residual| (full step, else halved up
    to 3 times); after a full step tau grows (x2 to x10, by the residual ratio), and a
    step with no decrease at any length is retried with tau/4. Stops as stalled when
    `stall_window` iterations have not halved the residual.
    Returns (y, converged, reason)."""
    import scipy.sparse.linalg as spla
    size = y.size
    G = system.residual(y)
    residuals = []
    for it in range(maxiter + 1):
        res = system.physical_residual(y, G)
        residuals.append(res)
        if on_iteration is not None:
            on_iteration(it, y, tau, res)
        if res < tol:
            return y, True, ""
        if it == maxiter:
            break
        if it >= stall_window and res > 0.5 * residuals[it - stall_window]:
            return y, False, f"stalled ({stall_window} iterations without halving the residual)"
        g0 = float(np.linalg.norm(G))
        weights = system.weights(y)
        scale = 1e-7 * (1.0 + float(np.linalg.norm(y)))

        def jv(v, y=y, G=G, weights=weights, scale=scale):
            nv = float(np.linalg.norm(v))
            if nv == 0.0:
                return np.zeros_like(v)
            e = scale / nv
            # tau late-bound on purpose: a retry with a smaller tau reuses this operator
            return weights * v / tau - (system.residual(y + e * v) - G) / e  # noqa: B023

        bordered = system.bordered_jacobian(y)  # once per iteration: a retry only changes tau
        step = None
        while step is None:
            M = system.preconditioner(bordered, weights, tau)
            count = [0]

            def tally(_, count=count):
                count[0] += 1
            d, _ = spla.gmres(spla.LinearOperator((size, size), matvec=jv), G,
                              M=spla.LinearOperator((size, size), matvec=M), rtol=krylov_rtol, restart=60,
                              maxiter=3, callback=tally, callback_type="pr_norm")
            system.krylov_iterations += count[0]
            for alpha in (1.0, 0.5, 0.25, 0.125):
                trial = y + alpha * d
                G_trial = system.residual(trial)
                if np.all(np.isfinite(G_trial)) and np.linalg.norm(G_trial) < g0:
                    step = alpha
                    break
            if step is None:
                tau /= 4.0
                if tau < 1e-8:
                    return y, False, "the pseudo-time step fell below 1e-8: no decrease of the residual in any direction"
        if step == 1.0:
            tau *= min(10.0, max(2.0, g0 / float(np.linalg.norm(G_trial))))
        y, G = trial, G_trial
    return y, False, f"no convergence in {maxiter} Newton iterations"


def _continue_in_amplitude(stage_solve, first=0.5, growth=1.5, smallest=1.0 / 64):
    """Homotopy in the potential's amplitude: solve for lam W with lam -> 1, each stage
    from the last converged state (None: the stage's own barometric start); the step in
    lam grows by `growth` after a success and halves after a failure, down to `smallest`.
    stage_solve(lam, start) -> (y, converged, reason). Returns (y, lam reached, the lams
    solved, the last failure's reason)."""
    lam_done, y_done, dlam, stages, last = 0.0, None, first, [], ""
    while lam_done < 1.0 and dlam >= smallest:
        lam = min(1.0, lam_done + dlam)
        y_try, ok, why = stage_solve(lam, y_done)
        if ok:
            lam_done, y_done, dlam = lam, y_try, dlam * growth
            stages.append(lam)
        else:
            dlam /= 2
            last = why
    return y_done, lam_done, stages, last


def _as_dataset(solver: _Solver, s: _State, extras, history, attrs) -> xr.Dataset:
    sp = solver.sp
    x = np.arange(sp.nx) * sp.Lx / sp.nx
    y = np.arange(sp.ny) * sp.Ly / sp.ny
    ux, uy = s.jx / (solver.m * s.n), s.jy / (solver.m * s.n)
    vort = sp.inv(sp.dx(sp.fwd(uy)) - sp.dy(sp.fwd(ux)))
    dims = ("x", "y")
    data = {
        "n": (dims, s.n, {"long_name": "number density", "units": "sigma^-2"}),
        "ux": (dims, ux, {"long_name": "flow velocity x"}), "uy": (dims, uy, {"long_name": "flow velocity y"}),
        "T": (dims, s.T, {"long_name": "granular temperature"}),
        "p": (dims, extras["p"], {"long_name": "pressure"}),
        "qx": (dims, extras["qx"], {"long_name": "heat flux x"}), "qy": (dims, extras["qy"], {"long_name": "heat flux y"}),
        "vorticity": (dims, vort, {"long_name": "vorticity d_x u_y - d_y u_x"}),
        "residual": ("step", np.asarray([h[2] for h in history]), {"long_name": "max scaled |d/dt| of the fields"}),
        "residual_time": ("step", np.asarray([h[1] for h in history])),
    }
    coords = {"x": ("x", x, {"units": "sigma"}), "y": ("y", y, {"units": "sigma"}),
              "step": ("step", np.asarray([h[0] for h in history], dtype=int))}
    n_mean = float(np.mean(s.n))
    u_kin = math.sqrt(float(np.sum(s.n * (ux**2 + uy**2)) / np.sum(s.n)))  # Eq. (ukin), local density
    attrs = {**attrs, "u_kin": u_kin, "density_contrast": float((s.n.max() - s.n.min()) / n_mean),
             "lengths": [sp.Lx, sp.Ly], "shape": [sp.nx, sp.ny], "grainflow_version": __version__,
             "equation": "Eqs. (contfull)-(Gfull)"}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def initial_state(W, model_tm, n0: float, T0: float) -> _State:
    """The barometric profile n = n0 exp(-W/T0) / <exp(-W/T0)>, T = T0, u = 0: the
    isothermal hydrostatic state, the zeroth- and first-order perturbative profile."""
    w = np.exp(-(W - W.min()) / T0)
    n = n0 * w / w.mean()
    return _State(n, np.zeros_like(n), np.zeros_like(n), np.full_like(n, T0))


def steady_state(W, lengths, model, *, n0: float, shape, t_max: float | None = None, tol: float = 1e-8,
                 checkpoint=None, checkpoint_every: float = 60.0, T0: float | None = None, cfl: float = 0.4,
                 cg_rtol: float = 1e-12, initial: xr.Dataset | None = None, progress: bool = False,
                 max_steps: int = 1_000_000, method: str = "newton", newton_maxiter: int = 100,
                 tau0: float = 1.0, continuation: bool = True,
                 time_budget: float | None = 600.0) -> xr.Dataset:
    """Steady state of Eqs. (contfull)-(Gfull) on a 2D periodic box.

    method="newton" (default): pseudo-transient continuation to Newton on the log form
    of the steady equations (`_LogForm`, `_newton_ptc`): implicit Euler steps of size
    tau0, 2 tau0, ... that become Newton steps; GMRES preconditioned by the sparse LU of
    a finite-difference Jacobian. Converges at the paper's W0 = 2 (density contrast e^8.5).
    If that fails and `continuation`, the potential is ramped in, lam W with lam -> 1,
    each stage from the last converged one (attrs["continuation"] lists the stages).
    method="march": the conservative IMEX Euler march (exact mass conservation at every
    step, CFL-limited), for checks and for models with extra neutral directions (an
    elastic gas, G = 0, conserves energy, so every temperature level is steady).

    W: callable W(x, y) or an array of shape `shape` on x_i = i Lx/nx (conventions.md);
    model: DeltaModel or an object with callables p, G, eta, kappa, mu of (n, T);
    n0: mean density; T0: initial temperature (default: the model's steady temperature
    if it has one, else 1). Stops when max(|dn/dt|/n0, |dj/dt|/(n0 c), |dT/dt|/T0) < tol,
    c = sqrt(T0/m). Returns an xarray Dataset (n, ux, uy, T, p, heat flux, vorticity;
    residual history; u_kin, density contrast, steps, wall time in attrs).
    Raises SolverError (with `.result`, the last good state) on n <= 0, T <= 0, NaN,
    no convergence within t_max (march) or newton_maxiter (Newton), or when the whole
    solve (continuation stages included) exceeds `time_budget` wall seconds (None: no
    limit), so that a potential beyond the solver's reach fails instead of running on.
    """
    from .grids import sample_potential

    lengths = tuple(positive(f"lengths[{i}]", v) for i, v in enumerate(lengths))
    if len(lengths) != 2:
        raise GrainflowInputError("the hydrodynamic solver is 2D: lengths must be (Lx, Ly)")
    shape = tuple(int(s) for s in shape)
    if len(shape) != 2 or min(shape) < 8 or any(s % 2 for s in shape):
        raise GrainflowInputError(f"shape must be two even sizes >= 8, got {shape}")
    n0, tol, tau0 = positive("n0", n0), positive("tol", tol), positive("tau0", tau0)
    if time_budget is not None:
        time_budget = positive("time_budget", time_budget)
    if method not in ("newton", "march"):
        raise GrainflowInputError(f"method must be 'newton' (pseudo-transient Newton-Krylov) or 'march', got {method!r}")
    W_arr = np.asarray(sample_potential(W, lengths, shape), dtype=float)
    solver = _Solver(W_arr, lengths, model, shape)
    if T0 is None:
        T0 = float(getattr(model, "steady_temperature", getattr(model, "T0", 1.0)))
    T0 = positive("T0", T0)
    m = solver.m
    scale = (n0, n0 * math.sqrt(T0 / m), n0 * math.sqrt(T0 / m), T0)
    sp = solver.sp
    dx = min(sp.Lx / sp.nx, sp.Ly / sp.ny)
    t, step, history = 0.0, 0, []
    state, y_resume, tau = None, None, tau0
    ckpt = Path(checkpoint) if checkpoint is not None else None
    if ckpt is not None and ckpt.exists():
        with np.load(ckpt) as z:
            if tuple(z["n"].shape) != shape:
                raise GrainflowInputError(f"checkpoint {ckpt} is for a {tuple(z['n'].shape)} grid, not {shape}")
            if ("y" in z) != (method == "newton"):
                raise GrainflowInputError(f"checkpoint {ckpt} was written by the other method "
                                          f"({'newton' if 'y' in z else 'march'}); pass that method or remove it")
            state = _State(z["n"].copy(), z["jx"].copy(), z["jy"].copy(), z["T"].copy())
            t, step = float(z["t"]), int(z["step"])
            history = [tuple(h) for h in z["history"].tolist()]
            if "y" in z:
                y_resume, tau = z["y"].copy(), float(z["tau"])
    if state is None:
        if initial is not None:
            state = _State(initial["n"].values.copy(), (m * initial["n"] * initial["ux"]).values.copy(),
                           (m * initial["n"] * initial["uy"]).values.copy(), initial["T"].values.copy())
            if not (all(np.all(np.isfinite(f)) for f in (state.n, state.jx, state.jy, state.T))
                    and state.n.min() > 0 and state.T.min() > 0):
                raise GrainflowInputError("the initial state must be finite with n > 0 and T > 0 everywhere")
            if state.n.shape != shape:
                raise GrainflowInputError(f"the initial state is on a {state.n.shape} grid, not {shape}")
        else:
            state = initial_state(W_arr, solver.tm, n0, T0)
        if method == "march":  # the conservative form lives on all modes but Nyquist
            state = _State(*(sp.project(f) for f in (state.n, state.jx, state.jy, state.T)))
    scheme = ("Fourier pseudo-spectral (3/2 rule), log form (ln n, u, ln T) on the modes |k| < 2/3 of Nyquist; "
              "pseudo-transient Newton-GMRES, finite-difference LU preconditioner" if method == "newton" else
              "Fourier pseudo-spectral (3/2 rule), conservative (n, j, T), IMEX Euler with PCG implicit diffusion")
    attrs = {"tol": tol, "n0": n0, "T0_initial": T0, "cfl": cfl, "method": method, "scheme": scheme}
    t0 = last_ckpt = time.perf_counter()
    system = _LogForm(solver, n0, T0) if method == "newton" else None
    extra_ckpt: dict[str, object] = {}

    def save_checkpoint():
        buf = io.BytesIO()
        np.savez(buf, n=state.n, jx=state.jx, jy=state.jy, T=state.T, t=t, step=step,
                 history=np.asarray(history, dtype=float).reshape(-1, 3), **extra_ckpt)
        atomic_write_bytes(ckpt, buf.getvalue())

    def result(converged, y=None):
        if y is not None:  # p and q of the state returned, in the form that was solved
            extras = system.rows(y, diagnostics=True)[1]
        else:
            extras = solver.rhs(state, diagnostics=True)[2]
        more = ({"newton_iterations": step, "krylov_iterations": system.krylov_iterations,
                 "residual_evaluations": system.evaluations, "pseudo_time_step": tau,
                 "mass_source_rate": float(y[-1])} if y is not None else {})
        return _as_dataset(solver, state, extras, history,
                           {**attrs, "converged": int(converged), "steps": step, "time": t,
                            "wall_seconds": time.perf_counter() - t0, "cg_iterations": solver.cg_iterations,
                            "final_residual": history[-1][2] if history else float("nan"), **more})

    from rich.progress import Progress
    if method == "newton":
        assert system is not None  # built above for the Newton method
        y = y_resume if y_resume is not None else system.pack(state)
        with Progress(transient=True, disable=not progress) as bar:
            task = bar.add_task("hydro Newton", total=None)

            def on_iteration(it, y_it, tau_it, res):
                nonlocal state, step, t, tau, last_ckpt
                if time_budget is not None and time.perf_counter() - t0 > time_budget:
                    state = system.unpack(y_it)
                    raise SolverError(f"no steady state within the time budget of {time_budget:g} s "
                                      f"({step} Newton steps, residual {res:.3e} > tol {tol:g}): the potential "
                                      "may be beyond the solver's reach on this grid (a finer grid or a "
                                      "weaker W0); the last state is in .result", result(False, y_it))
                if it > 0 or not history:
                    if it > 0:
                        step += 1
                        t += tau
                    history.append((step, t, res))
                state, tau = system.unpack(y_it), tau_it
                bar.update(task, description=f"hydro Newton {step}: residual {res:.2e} (tol {tol:g}), "
                                             f"pseudo-time step {tau_it:.3g}")
                if ckpt is not None and time.perf_counter() - last_ckpt >= checkpoint_every:
                    extra_ckpt.update(y=y_it, tau=tau_it)
                    save_checkpoint()
                    last_ckpt = time.perf_counter()

            y, converged, reason = _newton_ptc(system, y, tol=tol, maxiter=newton_maxiter, tau=tau,
                                               on_iteration=on_iteration)
            if not converged and continuation:
                # homotopy in the potential's amplitude: lam W for lam -> 1, each stage
                # started from the last converged one (a strong potential's sparse cells
                # are far from the barometric start)
                bar.update(task, description=f"hydro: direct Newton failed ({reason}); continuation in W")
                saving, ckpt = ckpt, None  # intermediate amplitudes are not the problem asked: not checkpointed

                def stage_solve(lam, start):
                    stage = _LogForm(_Solver(lam * W_arr, lengths, model, shape), n0, T0)
                    if start is None:
                        start = stage.pack(initial_state(lam * W_arr, solver.tm, n0, T0))
                    out = _newton_ptc(stage, start, tol=tol, maxiter=newton_maxiter, tau=tau0,
                                      on_iteration=on_iteration)
                    system.krylov_iterations += stage.krylov_iterations
                    system.evaluations += stage.evaluations
                    return out

                y_done, lam_done, stages, last = _continue_in_amplitude(stage_solve)
                ckpt = saving
                attrs["continuation"] = stages
                if lam_done < 1.0:
                    reason = (f"{reason}; the continuation in W reached {lam_done:.4g} of W and stopped there "
                              f"({last})")
                if lam_done == 1.0:
                    y, converged = y_done, True
        state = system.unpack(y)
        if not converged:
            raise SolverError(f"Newton did not reach tol {tol:g}: {reason} (residual {history[-1][2]:.3e}); "
                              "the last state is in .result", result(False, y))
        return result(True, y)

    def advance(st, dt):
        explicit, coeffs = solver.rhs(st)
        return solver.step(st, dt, explicit, coeffs, cg_rtol)

    def rate_of(old, new, dt):
        """The scheme's own d/dt, scaled: zero exactly at its fixed point (the steady state)."""
        return max(float(np.max(np.abs(b - a))) / (dt * c) for a, b, c in
                   zip((old.n, old.jx, old.jy, old.T), (new.n, new.jx, new.jy, new.T), scale, strict=False))

    def check(new, where):
        if not (np.all(np.isfinite(new.n)) and np.all(np.isfinite(new.T))
                and np.all(np.isfinite(new.jx)) and np.all(np.isfinite(new.jy))):
            raise SolverError(f"the march blew up (NaN) {where}", result(False))
        if new.n.min() <= 0 or new.T.min() <= 0:
            what = "n" if new.n.min() <= 0 else "T"
            raise SolverError(f"{what} <= 0 {where}: the state left the physical domain; the last good state "
                              "is in .result", result(False))

    def cfl_step(st):
        ux, uy = st.jx / (m * st.n), st.jy / (m * st.n)
        return cfl * dx / float(np.max(np.sqrt(ux**2 + uy**2) + np.sqrt(2 * st.T / m)))

    with Progress(transient=True, disable=not progress) as bar:
        task = bar.add_task("hydro", total=None)
        # the march (IMEX Euler, CFL step)
        while True:
            dt = cfl_step(state)
            if t_max is not None:
                dt = min(dt, max(t_max - t, 1e-12))
            new = advance(state, dt)
            check(new, f"at t = {t:.4g} (step {step})")
            residual = rate_of(state, new, dt)
            state, t, step = new, t + dt, step + 1
            history.append((step, t, residual))
            if residual < tol:
                return result(True)
            if progress and step % 20 == 0:
                bar.update(task, description=f"hydro march: t = {t:.4g}, residual {residual:.2e} (tol {tol:g})")
            if ckpt is not None and time.perf_counter() - last_ckpt >= checkpoint_every:
                save_checkpoint()
                last_ckpt = time.perf_counter()
            if time_budget is not None and time.perf_counter() - t0 > time_budget:
                raise SolverError(f"no steady state within the time budget of {time_budget:g} s ({step} steps, "
                                  f"residual {residual:.3e} > tol {tol:g}); the last state is in .result",
                                  result(False))
            if (t_max is not None and t >= t_max) or step >= max_steps:
                raise SolverError(f"no steady state within t_max = {t_max} ({step} steps): residual "
                                  f"{residual:.3e} > tol {tol:g}; the last state is in .result",
                                  result(False))


def scan_w0(lengths, model, amplitudes, *, shape, tol: float = 1e-10, progress=None) -> xr.Dataset:
    """u_kin of the two-mode potential W0 (cos 2pi x/Lx + cos 4pi y/Ly)-type field (Eq. Wpart)
    versus W0, nonlinear (steady_state) beside the perturbative closed form (Eq. ukinpart).

    A continuation along the scan: each W0 starts from the last converged steady state, so
    give the amplitudes in increasing order. A W0 whose solve fails is kept (its last state's
    u_kin, `converged` = 0) and the next one starts again from the last converged state.
    `progress`: called after each amplitude."""
    from .theory.periodic import two_mode_potential, two_mode_ukin

    lx, ly = (float(v) for v in lengths)
    values = np.asarray(amplitudes, dtype=float)
    nonlinear, perturbative, converged = [], [], []
    previous = None
    for w0 in values:
        try:
            ds = steady_state(two_mode_potential((lx, ly), float(w0)), (lx, ly), model, n0=model.density,
                              shape=shape, tol=tol, initial=previous)
            previous = ds
            converged.append(1)
        except SolverError as exc:
            if exc.result is None:
                raise
            ds = exc.result
            converged.append(0)
        nonlinear.append(ds.attrs["u_kin"])
        perturbative.append(two_mode_ukin(lx, ly, model.xi, model.gamma, model.eta0, float(w0)))
        if progress is not None:
            progress()
    return xr.Dataset({"u_kin_nonlinear": ("W0", np.asarray(nonlinear)),
                       "u_kin_perturbative": ("W0", np.asarray(perturbative)),
                       "converged": ("W0", np.asarray(converged, dtype=int))},
                      coords={"W0": values},
                      attrs={"lengths": [lx, ly], "shape": list(shape), "alpha": model.alpha, "delta": model.delta,
                             "density": model.density, "grainflow_version": __version__})
