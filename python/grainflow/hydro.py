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
from .errors import GrainflowInputError
from .io import atomic_write_bytes
from .kinetics import SQ2PI, SQPI2, DeltaModel, nu_eta_star, nu_kappa_star, zeta_star
from .validation import positive

D = 2  # the Delta-model coefficients are for hard disks


class SolverError(RuntimeError):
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
        if self.model.pressure == "ideal":
            return n * T
        phi = math.pi * n * self.sigma**2 / 4
        chi = (1 - 7 * phi / 16) / (1 - phi) ** 2
        return n * T * (1 + (1 + self.alpha) * phi * chi) + 2 * n * phi * chi * self.delta * np.sqrt(self.mass * T / math.pi)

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
        self.ikx, self.iky = 1j * kx[:, None], 1j * ky[None, :]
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
        RN = -(sp.dx(JX) + sp.dy(JY))  # Eq. (contfull): linear in j, mass conserved exactly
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
                 max_steps: int = 1_000_000, method: str = "newton", newton_from: float = 1e-3,
                 newton_maxiter: int = 60, newton_inner: int = 50) -> xr.Dataset:
    """March Eqs. (contfull)-(Gfull) to the steady state on a 2D periodic box.

    W: callable W(x, y) or an array of shape `shape` on x_i = i Lx/nx (conventions.md);
    model: DeltaModel or an object with callables p, G, eta, kappa, mu of (n, T);
    n0: mean density; T0: initial temperature (default: the model's steady temperature
    if it has one, else 1). Returns an xarray Dataset (n, ux, uy, T, p, heat flux,
    vorticity; residual history; u_kin, density contrast, steps, wall time in attrs).
    Raises SolverError (with `.result`, the last good state) on n <= 0, T <= 0, NaN,
    or no convergence within t_max.
    """
    from .grids import sample_potential

    lengths = tuple(positive(f"lengths[{i}]", v) for i, v in enumerate(lengths))
    if len(lengths) != 2:
        raise GrainflowInputError("the hydrodynamic solver is 2D: lengths must be (Lx, Ly)")
    shape = tuple(int(s) for s in shape)
    if len(shape) != 2 or min(shape) < 8 or any(s % 2 for s in shape):
        raise GrainflowInputError(f"shape must be two even sizes >= 8, got {shape}")
    n0, tol = positive("n0", n0), positive("tol", tol)
    if method not in ("newton", "march"):
        raise GrainflowInputError(f"method must be 'newton' (march, then Newton-Krylov) or 'march', got {method!r}")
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
    state = None
    ckpt = Path(checkpoint) if checkpoint is not None else None
    if ckpt is not None and ckpt.exists():
        with np.load(ckpt) as z:
            if tuple(z["n"].shape) != shape:
                raise GrainflowInputError(f"checkpoint {ckpt} is for a {tuple(z['n'].shape)} grid, not {shape}")
            state = _State(z["n"].copy(), z["jx"].copy(), z["jy"].copy(), z["T"].copy())
            t, step = float(z["t"]), int(z["step"])
            history = [tuple(h) for h in z["history"].tolist()]
    if state is None:
        if initial is not None:
            state = _State(initial["n"].values.copy(), (m * initial["n"] * initial["ux"]).values.copy(),
                           (m * initial["n"] * initial["uy"]).values.copy(), initial["T"].values.copy())
        else:
            state = initial_state(W_arr, solver.tm, n0, T0)
        state = _State(*(sp.project(f) for f in (state.n, state.jx, state.jy, state.T)))
    attrs = {"tol": tol, "n0": n0, "T0_initial": T0, "cfl": cfl, "method": method,
             "scheme": "Fourier pseudo-spectral (3/2 rule), IMEX Euler with PCG implicit diffusion"}
    t0 = last_ckpt = time.perf_counter()

    def save_checkpoint():
        buf = io.BytesIO()
        np.savez(buf, n=state.n, jx=state.jx, jy=state.jy, T=state.T, t=t, step=step,
                 history=np.asarray(history, dtype=float).reshape(-1, 3))
        atomic_write_bytes(ckpt, buf.getvalue())

    def result(converged):
        extras = solver.rhs(state, diagnostics=True)[2]  # p and q of the state returned
        return _as_dataset(solver, state, extras, history,
                           {**attrs, "converged": int(converged), "steps": step, "time": t,
                            "wall_seconds": time.perf_counter() - t0, "cg_iterations": solver.cg_iterations,
                            "final_residual": history[-1][2] if history else float("nan")})

    def advance(st, dt):
        explicit, coeffs = solver.rhs(st)
        return solver.step(st, dt, explicit, coeffs, cg_rtol)

    def rate_of(old, new, dt):
        """The scheme's own d/dt, scaled: zero exactly at its fixed point (the steady state)."""
        return max(float(np.max(np.abs(b - a))) / (dt * c) for a, b, c in
                   zip((old.n, old.jx, old.jy, old.T), (new.n, new.jx, new.jy, new.T), scale))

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

    from rich.progress import Progress
    with Progress(transient=True, disable=not progress) as bar:
        task = bar.add_task("hydro", total=None)
        # 1. march (IMEX Euler, CFL step) until the slow modes dominate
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
            if method == "newton" and residual < newton_from:
                break
            if (t_max is not None and t >= t_max) or step >= max_steps:
                raise SolverError(f"no steady state within t_max = {t_max} ({step} steps): residual "
                                  f"{residual:.3e} > tol {tol:g}; the last state is in .result",
                                  result(False))
        # 2. Newton-Krylov on the fixed point of the step map x -> Phi(x) (same steady state):
        #    the slow modes (temperature relaxation at rate G_T, long-wave viscous decay)
        #    that make marching slow are what Newton removes in a few iterations.
        from scipy.optimize import NoConvergence, newton_krylov
        dt = cfl_step(state)
        k = state.n.size

        # Newton works on ln(n/n0), j/scale, ln(T/T0): positivity is built in (a Newton
        # step in n itself can make the sparse cells of a deep well negative, and the
        # line search then stalls)
        def pack(st):
            return np.concatenate([np.log(st.n / n0).ravel(), (st.jx / scale[1]).ravel(),
                                   (st.jy / scale[2]).ravel(), np.log(st.T / T0).ravel()])

        mass = float(np.mean(state.n))

        def unpack(x):
            # the total mass is a conserved quantity, so every mass has its own steady
            # state: pin it (ln n is not mass-preserving at second order)
            f = [x[i * k:(i + 1) * k].reshape(shape) for i in range(4)]
            w = np.exp(f[0])
            return _State(mass * w / w.mean(), f[1] * scale[1], f[2] * scale[2], T0 * np.exp(f[3]))

        def F(x):
            st = unpack(x)
            new = advance(st, dt)
            if new.n.min() <= 0 or new.T.min() <= 0:
                return np.full_like(x, 1e3)
            return (pack(new) - x) / dt

        def callback(x, f):
            nonlocal step
            step += 1
            history.append((step, t, float(np.max(np.abs(f)))))
            if progress:
                bar.update(task, description=f"hydro Newton: residual {history[-1][2]:.2e} (tol {tol:g})")

        try:
            x = newton_krylov(F, pack(state), f_tol=tol, method="lgmres", maxiter=newton_maxiter,
                              inner_maxiter=newton_inner, callback=callback)
        except NoConvergence as exc:
            x = np.asarray(exc.args[0])
            cand = unpack(x)
            if cand.n.min() > 0 and cand.T.min() > 0:
                state = cand
            raise SolverError(f"Newton-Krylov did not reach tol {tol:g} in {newton_maxiter} iterations "
                              f"(residual {history[-1][2]:.3e}); the last state is in .result",
                              result(False)) from None
        new_state = unpack(x)
        check(new_state, "after Newton")
        state = new_state
        new = advance(state, dt)
        residual = rate_of(state, new, dt)
        history.append((step + 1, t, residual))
        if residual >= tol * 10:
            raise SolverError(f"Newton-Krylov stopped at residual {residual:.3e} > tol {tol:g}",
                              result(False))
        return result(True)
