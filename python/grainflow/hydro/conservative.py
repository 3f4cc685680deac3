"""The conservative form (n, j = m n u, T) of the hydrodynamic equations and its IMEX
Euler step: exact mass conservation at every step."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .spectral import Spectral
from .transport import D, transport_model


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
class State:
    """Density, momentum density (j = m n u) and temperature on the grid."""

    n: np.ndarray
    jx: np.ndarray
    jy: np.ndarray
    T: np.ndarray


class ConservativeForm:
    """Eqs. (contfull)-(tempfull) in the conservative variables (n, j, T): the explicit
    rates on the 3/2-padded grid and the implicit diffusion step (IMEX Euler)."""

    def __init__(self, W, lengths, model, shape):
        self.sp = Spectral(lengths, shape)
        self.tm = transport_model(model)
        self.m = self.tm.mass
        sp = self.sp
        W_hat = sp.fwd(W)
        self.W_hat = W_hat
        self.dWx_f, self.dWy_f = sp.to_fine(sp.dx(W_hat)), sp.to_fine(sp.dy(W_hat))
        self.cg_iterations = 0

    def rhs(self, s: State, diagnostics: bool = False):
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

    def step(self, s: State, dt: float, explicit, coeffs, rtol: float) -> State:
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
        return State(P(n_new), P(a * new_u[0]), P(a * new_u[1]), P(T_new))


def initial_state(W, model_tm, n0: float, T0: float) -> State:
    """The barometric profile n = n0 exp(-W/T0) / <exp(-W/T0)>, T = T0, u = 0: the
    isothermal hydrostatic state, the zeroth- and first-order perturbative profile."""
    w = np.exp(-(W - W.min()) / T0)
    n = n0 * w / w.mean()
    return State(n, np.zeros_like(n), np.zeros_like(n), np.full_like(n, T0))
