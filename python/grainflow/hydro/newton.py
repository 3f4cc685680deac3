"""The log form (ln n, u, ln T) of the steady equations and pseudo-transient
Newton-GMRES on it, preconditioned by the sparse LU of a finite-difference Jacobian."""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.fft as sfft
import xarray as xr

from .conservative import ConservativeForm, State
from .errors import SolverError
from .record import SolveRecord
from .transport import D


def _colour_period(n: int) -> int:
    """The smallest period >= 3 that divides n: grid points of one colour are then at
    least 3 apart, so their 3 x 3 stencils never overlap (periodic wrap included)."""
    return next(p for p in range(3, n + 1) if n % p == 0)


class LogForm:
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

    def __init__(self, solver: ConservativeForm, n0: float, T0: float, keep: float = 2.0 / 3.0):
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

    def pack(self, st: State) -> np.ndarray:
        f = (np.log(st.n / self.n0), st.jx / (self.m * st.n * self.c), st.jy / (self.m * st.n * self.c),
             np.log(st.T / self.T0))
        return np.concatenate([self.filter(g).ravel() for g in f] + [np.zeros(1)])

    def unpack(self, y) -> State:
        s, ux, uy, th = (self.filter(f) for f in self.fields(y))
        n = self.n0 * np.exp(s)
        return State(n, self.m * n * ux * self.c, self.m * n * uy * self.c, self.T0 * np.exp(th))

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
        parts = np.array([np.abs(dn).max(), np.abs(self.m * r_ux + ux * dn).max(),
                          np.abs(self.m * r_uy + uy * dn).max(), np.abs(r_T / w).max()])
        # a NaN anywhere is infinitely far from converged (Python's max would skip it)
        return float(parts.max()) if np.all(np.isfinite(parts)) else math.inf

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


def newton_ptc(system: LogForm, y, *, tol, maxiter, tau, krylov_rtol=1e-3, on_iteration=None,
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
        if not math.isfinite(res):
            return y, False, "the residual is not finite (NaN or overflow)"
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


class NewtonMonitor:
    """Called after every pseudo-transient iteration (of the direct solve and of every
    continuation stage): extends the record, reports progress, checkpoints (unless
    `checkpointing` is off: the continuation's intermediate amplitudes are not the problem
    asked), and stops the solve when the time budget is spent."""

    def __init__(self, record: SolveRecord, system: LogForm, bar, task, tol: float):
        self.record, self.system, self.bar, self.task, self.tol = record, system, bar, task, tol
        self.checkpointing = True

    def __call__(self, it: int, y: np.ndarray, tau: float, residual: float) -> None:
        record = self.record
        if record.over_budget():
            raise SolverError(f"no steady state within the time budget of {record.time_budget:g} s "
                              f"({record.step} Newton steps, residual {residual:.3e} > tol {self.tol:g}): the "
                              "potential may be beyond the solver's reach on this grid (a finer grid or a "
                              "weaker W0); the last state is in .result",
                              record.dataset(self.system.unpack(y), False, y))
        if it > 0 or not record.history:
            if it > 0:
                record.step += 1
                record.t += record.tau if record.tau is not None else tau
            record.history.append((record.step, record.t, residual))
        record.tau = tau
        self.bar.update(self.task, description=f"hydro Newton {record.step}: residual {residual:.2e} "
                                               f"(tol {self.tol:g}), pseudo-time step {tau:.3g}")
        if self.checkpointing:
            record.save_if_due(self.system.unpack(y), y=y, tau=tau)


def solve(record: SolveRecord, system: LogForm, y: np.ndarray, *, tol: float, maxiter: int, tau: float,
          tau0: float, continuation: bool, stage_form, progress: bool) -> xr.Dataset:
    """Pseudo-transient Newton from `y`; if that fails and `continuation`, the potential's
    amplitude is ramped in (`continuation.AmplitudeStages`, each stage a `stage_form(lam)`
    LogForm). Returns the output Dataset or raises SolverError with the last state."""
    from rich.progress import Progress

    from .continuation import AmplitudeStages, continue_in_amplitude

    record.log_form, record.tau = system, tau
    with Progress(transient=True, disable=not progress) as bar:
        task = bar.add_task("hydro Newton", total=None)
        monitor = NewtonMonitor(record, system, bar, task, tol)
        y, converged, reason = newton_ptc(system, y, tol=tol, maxiter=maxiter, tau=tau, on_iteration=monitor)
        if not converged and continuation:
            # homotopy in the potential's amplitude: lam W for lam -> 1, each stage started from
            # the last converged one (a strong potential's sparse cells are far from the barometric start)
            bar.update(task, description=f"hydro: direct Newton failed ({reason}); continuation in W")
            monitor.checkpointing = False
            stages = AmplitudeStages(stage_form, monitor, totals=system, tol=tol, maxiter=maxiter, tau0=tau0,
                                     newton_ptc=newton_ptc)
            left = None if record.time_budget is None else record.time_budget - (time.perf_counter() - record.started)
            y_done, lam_done, lams, last = continue_in_amplitude(stages, time_left=left)
            monitor.checkpointing = True
            record.attrs["continuation"] = lams
            if lam_done < 1.0:
                reason = f"{reason}; the continuation in W reached {lam_done:.4g} of W and stopped there ({last})"
            else:
                y, converged = y_done, True
    state = system.unpack(y)
    if not converged:
        raise SolverError(f"Newton did not reach tol {tol:g}: {reason} (residual {record.history[-1][2]:.3e}); "
                          "the last state is in .result", record.dataset(state, False, y))
    return record.dataset(state, True, y)
