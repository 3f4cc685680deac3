"""Transport models: the local p, G, eta, kappa, mu of (n, T), vectorised."""

from __future__ import annotations

import numpy as np

from ..errors import GrainflowInputError
from ..theory.kinetics import SQ2PI, SQPI2, DeltaModel, nu_eta_star, nu_kappa_star, zeta_star

D = 2  # the Delta-model coefficients are for hard disks


class DeltaTransport:
    """The Delta model's hydrodynamic functions at a local state (n, T), vectorised.

    First-Sonine expressions (kinetics.py) evaluated with Delta* = Delta / sqrt(2T/m) and
    a2(T) = a2 + X ln(T/T_st) (the homogeneous normal solution to first order in
    ln(T/T_st), exact slope X at T_st) at each point. Approximations away from T_st,
    all exact at the reference state (tests/hydro/test_steady.py linearises them):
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
            setattr(self, name, self._vectorised(f, name))

    @staticmethod
    def _vectorised(f, name: str):
        def g(n, T):
            out = None
            try:
                out = np.asarray(f(n, T), dtype=float)
                if out.shape != np.broadcast(n, T).shape:
                    out = None
            except (TypeError, ValueError):
                out = None
            if out is None:
                out = np.vectorize(lambda a, b: float(f(a, b)))(n, T)
            if not np.all(np.isfinite(out)):  # NaN anywhere is a failure, never a converged state
                k = np.unravel_index(int(np.argmax(~np.isfinite(out))), out.shape) if out.ndim else ()
                nk, Tk = np.broadcast_to(n, out.shape)[k], np.broadcast_to(T, out.shape)[k]
                raise GrainflowInputError(f"the transport model's {name}(n, T) is not finite ({out[k]}) at "
                                          f"n = {float(nk):.6g}, T = {float(Tk):.6g}")
            return out
        return g


def transport_model(model):
    """DeltaTransport for a DeltaModel, else the model's own callables."""
    return DeltaTransport(model) if isinstance(model, DeltaModel) else CallableTransport(model)
