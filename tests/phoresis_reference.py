"""Independent reference for the phoretic velocities, sharing no code with
grainflow.theory.phoresis: projections by plain quadrature, radial boundary-value
problems by scipy's collocation solver (solve_bvp), and a direct volume integral
of the Lorentz reciprocal theorem with the classical Stokes flows of a
translating and a rotating sphere, with the force density f = -rho grad W
(curl f = grad W x grad rho), grad W by central differences."""

import math

import numpy as np
from scipy.integrate import solve_bvp
from scipy.interpolate import CubicSpline
from scipy.special import sph_harm_y, spherical_kn


def reciprocal_velocities(Wc, *, R, xi, gamma, eta, lmax, r_max, n_theta=16, n_phi=33, boundary="no-slip"):
    """V and Omega; boundary "slip": the perfect-slip sphere's flow u = (R/2r)(I + e_r e_r) U
    (a Stokeslet) and drag 4 pi eta R, no rotation (Omega NaN)."""
    mu, wmu = np.polynomial.legendre.leggauss(n_theta)
    th, ph = np.arccos(mu), 2 * np.pi * np.arange(n_phi) / n_phi
    T, P = np.meshgrid(th, ph, indexing="ij")
    wang = np.outer(wmu, np.full(n_phi, 2 * np.pi / n_phi))
    ex = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1)  # e_r on the grid
    lm = [(l, m) for l in range(lmax + 1) for m in range(-l, l + 1)]
    Y = {k: sph_harm_y(k[0], k[1], T, P) for k in lm}

    def W_on(r):  # (n_r, n_theta, n_phi)
        X = r[:, None, None, None] * ex[None]
        return Wc(X[..., 0], X[..., 1], X[..., 2])

    # 1. projections w_lm on a fine radial grid, splined
    r_fine = R + (r_max - R) * np.linspace(0, 1, 3001) ** 2
    vals = W_on(r_fine)
    splines = {}
    for key in lm:
        w = np.einsum("rij,ij->r", vals, np.conj(Y[key]) * wang)
        if np.abs(w).max() > 1e-12:
            splines[key] = (CubicSpline(r_fine, w.real), CubicSpline(r_fine, w.imag))

    # 2. xi^2 (rho'' + 2 rho'/r - l(l+1) rho/r^2) - rho = gamma w, rho'(R) = 0, decaying at r_max
    rho = {}
    for (l, m), parts in splines.items():
        sols = []
        for spl in parts:
            def f(r, y, spl=spl, l=l):
                return np.vstack([y[1], -2 / r * y[1] + (l * (l + 1) / r**2 + 1 / xi**2) * y[0]
                                  + gamma / xi**2 * spl(r)])

            x_end = r_max / xi
            log_dk = spherical_kn(l, x_end, derivative=True) / spherical_kn(l, x_end) / xi

            def bc(ya, yb, log_dk=log_dk):
                return np.array([ya[1], yb[1] - log_dk * yb[0]])

            mesh = R + (r_max - R) * np.linspace(0, 1, 600) ** 2
            sol = solve_bvp(f, bc, mesh, np.zeros((2, mesh.size)), tol=1e-10, max_nodes=400000)
            assert sol.success, sol.message
            sols.append(sol.sol)
        rho[(l, m)] = sols

    # 3. reciprocal-theorem volume integrals on a spherical grid
    edges = np.unique(np.concatenate([R + np.geomspace(min(xi, R) / 20, r_max - R, 40), [R],
                                      np.arange(R, r_max, R / 2)]))
    xg, wg = np.polynomial.legendre.leggauss(10)
    a, b = edges[:-1, None], edges[1:, None]
    rn, rw = ((b - a) / 2 * xg + (a + b) / 2).ravel(), ((b - a) / 2 * wg).ravel()
    h = 1e-5 * R
    V, Om = np.zeros(3), np.zeros(3)
    for r, wr in zip(rn, rw, strict=False):
        X = r * ex
        field = np.zeros(T.shape)
        for key, (re, im) in rho.items():
            field += np.real((re(r)[0] + 1j * im(r)[0]) * Y[key])
        grad = np.stack([(Wc(*(X + h * e).transpose(2, 0, 1)) - Wc(*(X - h * e).transpose(2, 0, 1))) / (2 * h)
                         for e in np.eye(3)], -1)
        f = -field[..., None] * grad
        dV = wr * r * r * wang
        for i in range(3):
            e = np.eye(3)[i]
            proj = ex[..., i][..., None]
            if boundary == "slip":
                u = 0.5 * R / r * (e + proj * ex) - e  # the slip sphere's Stokeslet flow - U
                V[i] += np.sum(dV * (u * f).sum(-1)) / (4 * math.pi * eta * R)
            else:
                u = 0.75 * R / r * (e + proj * ex) + R**3 / (4 * r**3) * (e - 3 * proj * ex) - e  # u_Stokes - U
                V[i] += np.sum(dV * (u * f).sum(-1)) / (6 * math.pi * eta * R)
        Om += np.einsum("ij,ijk->k", dV * (R**3 / r**3 - 1), np.cross(X, f)) / (8 * math.pi * eta * R**3)
    if boundary == "slip":
        Om[:] = np.nan
    return V, Om
