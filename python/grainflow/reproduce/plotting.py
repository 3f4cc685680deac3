"""Figures in the style of the paper (matplotlib, Agg backend, PNG or PDF)."""

from __future__ import annotations

import math
import os
import textwrap
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from ..asymptotics import asymptotes  # noqa: E402


def _wrapped(text: str, width: int = 90) -> str:
    """A long title broken into lines (no title runs past its figure)."""
    return "\n".join(textwrap.wrap(text, width)) if text else text


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=150, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)
    return path


def _centred(x, y, ux, uy, center_well: bool):
    """Roll periodic cell fields by half a box (the well of the two-mode potential, at
    the corner, is drawn in the middle as in the paper); coordinates shift with them."""
    if not center_well:
        return x, y, ux, uy
    sx, sy = len(x) // 2, len(y) // 2
    ux, uy = (np.roll(c, (sx, sy), axis=(0, 1)) for c in (ux, uy))
    return x - x[sx], y - y[sy], ux, uy


def flow_panel(ax, x, y, ux, uy, u_kin: float | None = None, *, title: str = "", center_well: bool = True,
               colorbar: bool = True, colorbar_label: str = r"$|u|/u_\mathrm{kin}$"):
    """Streamlines over a colour map of |u|/u_kin on `ax` (one panel of a flow figure)."""
    ux, uy = np.nan_to_num(np.asarray(ux, dtype=float)), np.nan_to_num(np.asarray(uy, dtype=float))
    if u_kin is None:
        u_kin = float(np.sqrt(np.mean(ux**2 + uy**2)))
    x, y, ux, uy = _centred(np.asarray(x), np.asarray(y), ux, uy, center_well)
    speed = np.hypot(ux, uy) / (u_kin if u_kin > 0 else 1.0)
    # rasterized: in a PDF a large box's mesh is otherwise one vector path per cell
    # (230 400 at 960 x 240: a 9 MB file that took 75 s to write and long to open)
    mesh = ax.pcolormesh(x, y, speed.T, shading="nearest", cmap="viridis", rasterized=True)
    if np.any(speed > 0):
        ax.streamplot(x, y, ux.T, uy.T, color="white", density=1.2, linewidth=0.8, arrowsize=0.8)
    ax.set_aspect("equal")
    ax.set_xlim(x.min(), x.max())
    ax.set_ylim(y.min(), y.max())
    ax.set_xlabel("x / sigma" + (" (well centred)" if center_well else ""))
    ax.set_ylabel("y / sigma")
    if title:
        ax.set_title(_wrapped(title, 55), fontsize=9)
    if colorbar:
        ax.figure.colorbar(mesh, ax=ax, label=colorbar_label, shrink=0.8)
    return mesh


def plot_flow(ds: xr.Dataset, path, *, center_well: bool = True, title: str | None = None) -> Path:
    """Streamlines over a colour map of |u|/u_kin, like the paper's flow figures.

    `center_well` rolls the periodic fields by half a box so that the minimum
    of the two-mode potential (at the corner) is drawn in the middle, as in the
    paper; the axes keep the corner-origin coordinates of the data (shifted).
    """
    ux, uy = ds["ux"].values, ds["uy"].values
    u_kin = float(ds.attrs["u_kin"]) if "u_kin" in ds.attrs else float(np.sqrt(np.nanmean(ux**2 + uy**2)))
    Lx, Ly = ds.attrs["lengths"][:2]
    fig, ax = plt.subplots(figsize=(min(12.0, 2.0 + 8.0 * Lx / max(Lx, Ly)), min(12.0, 1.5 + 8.0 * Ly / max(Lx, Ly))))
    flow_panel(ax, ds["x"].values, ds["y"].values, ux, uy, u_kin, center_well=center_well,
               title=title or f"perturbative flow, Lx/Ly = {Lx / Ly:.2f}, u_kin = {u_kin:.3g}")
    return _save(fig, path)


def plot_flow_pairs(pairs, path, *, suptitle: str = "") -> Path:
    """Rows of (left, right) flow panels, e.g. MD against theory (the paper's Fig. B).
    `pairs`: list of ((x, y, ux, uy, u_kin, title), (x, y, ux, uy, u_kin, title))."""
    rows = len(pairs)
    fig, axes = plt.subplots(rows, 2, figsize=(12, 2.6 * rows + 0.6), squeeze=False)
    for (left, right), row in zip(pairs, axes, strict=False):
        for panel, ax in zip((left, right), row, strict=False):
            x, y, ux, uy, u_kin, title = panel
            flow_panel(ax, x, y, ux, uy, u_kin, title=title)
    if suptitle:
        fig.suptitle(_wrapped(suptitle, 130))
    fig.tight_layout()
    return _save(fig, path)


def plot_flow_and_density(flow, density, path, *, suptitle: str = "") -> Path:
    """A flow panel (x, y, ux, uy, u_kin, title) beside the density (x, y, n, title), log colour."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    flow_panel(axes[0], *flow[:5], title=flow[5])
    x, y, n, title = density
    xs, ys, n_c, _ = _centred(np.asarray(x), np.asarray(y), np.asarray(n), np.asarray(n), True)
    mesh = axes[1].pcolormesh(xs, ys, np.log10(np.clip(n_c, 1e-6, None)).T, shading="nearest", cmap="magma",
                               rasterized=True)
    axes[1].set_aspect("equal")
    axes[1].set_title(_wrapped(title, 55), fontsize=9)
    axes[1].set_xlabel("x / sigma (well centred)")
    fig.colorbar(mesh, ax=axes[1], label=r"$\log_{10} n\sigma^2$", shrink=0.8)
    if suptitle:
        fig.suptitle(_wrapped(suptitle, 100), fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.9 if suptitle else 1))  # room for the wrapped suptitle
    return _save(fig, path)


def plot_fig1(aspect, md, md_err, theory_curve, md_panel, theory_panel, path, *, md_mode=None,
              md_mode_err=None, noise_floor=None, note: str = "", hydro=None) -> Path:
    """The paper's Fig. 1: u_kin versus Lx/Ly (MD with error bars, theory in the same
    absolute units), and the MD flow beside the perturbative one for one aspect ratio."""
    fig = plt.figure(figsize=(13, 8))
    grid = fig.add_gridspec(2, 2, height_ratios=(1.3, 1.0))
    ax = fig.add_subplot(grid[0, :])
    ax.errorbar(aspect, md, yerr=md_err, fmt="o", capsize=3, label="MD: u_kin of the flow (noise bias removed)")
    if md_mode is not None:
        ax.errorbar(np.asarray(aspect) * 1.01, md_mode, yerr=md_mode_err, fmt="s", ms=4, capsize=3,
                    label="MD: component along the theory's mode shape")
    r, u = theory_curve
    ax.plot(r, u, "-", label="perturbative theory, Eq. (ukinpart), kinetic-theory coefficients")
    if hydro is not None:  # None entries: boxes where the solver did not converge
        h = np.array([np.nan if v is None else v for v in hydro], dtype=float)
        ax.plot(aspect, h, "D--", ms=5, label="nonlinear hydrodynamics, steady state (grainflow.hydro)")
    if noise_floor is not None:
        ax.axhspan(0, noise_floor, color="0.85", label="MD square box (no O(W^2) flow by symmetry)")
    ax.set_xlabel(r"$L_x/L_y$")
    ax.set_ylabel(r"$u_\mathrm{kin}\ /\ \sqrt{T_\mathrm{init}/m}$")
    ax.set_title("Fig. 1: u_kin versus the aspect ratio, MD against the theory in absolute units", fontsize=10)
    # beside the axes and under them: nothing is drawn over the data
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    if note:
        ax.text(1.01, 0.0, _wrapped(note, 45), transform=ax.transAxes, fontsize=7, va="bottom", ha="left")
    for k, panel in enumerate((md_panel, theory_panel)):
        x, y, ux, uy, u_kin, title = panel
        flow_panel(fig.add_subplot(grid[1, k]), x, y, ux, uy, u_kin, title=title)
    fig.tight_layout()
    return _save(fig, path)


def plot_scan(x, y, path, *, xlabel: str, ylabel: str = r"$u_\mathrm{kin}$", closed_form=None,
              fit_asymptotes: bool = True, title: str | None = None, surface=None,
              data_label: str = "spectral solver", note: str | None = None,
              laws: tuple[float | None, float | None] | None = None) -> Path:
    """Log-log plot of a scan with the fitted asymptotic power laws (dashed).

    Nothing is drawn over the data: the legend (and, with `surface`, the heat map of
    W(theta, phi) on the sphere, orthographic side view, z up, as in the paper's Figs. 2
    and E, with its colour bar) sit in a column beside the axes, the note under them.
    `laws`: the known exponents at the small and large ends; the legend then gives the
    local slope at each end against them."""
    from ..asymptotics import end_slopes

    x, y = np.asarray(x), np.asarray(y)
    side = surface is not None or fit_asymptotes
    fig = plt.figure(figsize=(8.6 if side else 6.0, 4.6))
    grid = fig.add_gridspec(2, 2, width_ratios=(3.0, 1.25), height_ratios=(1.0, 1.0), wspace=0.05) if side else None
    ax = fig.add_subplot(grid[:, 0]) if grid is not None else fig.add_subplot(1, 1, 1)
    ax.loglog(x, np.abs(y), "o", ms=4, label=data_label)
    y = np.abs(y)
    if closed_form is not None:
        ax.loglog(x, closed_form, "-", lw=1, label="closed form")
    if fit_asymptotes:
        lo, hi = asymptotes(x, y)
        ends = end_slopes(x, y, known=laws or (None, None))
        for fit, end, name in ((lo, "small", "first"), (hi, "large", "last")):
            xs = np.geomspace(x.min(), x.max(), 50)
            label = f"fit over the {name} decade: {fit.exponent:+.3f}\nlocal slope at the end: {ends[f'slope_{end}_xi']:+.3f}"
            law = ends[f"law_{end}_xi"]
            if law is not None:
                reached = "reached" if ends[f"slope_{end}_xi_converged"] else "not reached"
                label += f"\n(law {law:+g}: {reached})"
            ax.loglog(xs, fit(xs), "--", lw=1, label=label)
        ax.set_ylim(y[y > 0].min() / 3, y.max() * 3)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(_wrapped(title, 60), fontsize=10)
    if note:
        ax.text(0.0, -0.14, note, transform=ax.transAxes, fontsize=7, va="top", ha="left")
    handles, labels = ax.get_legend_handles_labels()
    if grid is not None:
        legend_ax = fig.add_subplot(grid[1, 1])
        legend_ax.set_axis_off()
        legend_ax.legend(handles, labels, fontsize=7, loc="upper left", frameon=False)
    else:
        ax.legend(fontsize=8, loc="best")
    if surface is not None and grid is not None:
        sphere_panel(fig.add_subplot(grid[0, 1]), surface)
    return _save(fig, path)


def sphere_panel(ax, surface, *, title: str = "W on the surface (z up)", cmap: str = "coolwarm"):
    """W(theta, phi) on the sphere, orthographic side view from -y, z up (Figs. 2, E, O)."""
    u = np.linspace(-1, 1, 201)
    X, Z = np.meshgrid(u, u)
    inside = X**2 + Z**2 <= 1
    Yv = -np.sqrt(np.clip(1 - X**2 - Z**2, 0, None))  # front hemisphere, seen from -y
    theta = np.arccos(np.clip(Z, -1, 1))
    phi = np.arctan2(Yv, X)
    values = np.where(inside, surface(theta, phi), np.nan)
    im = ax.imshow(values, origin="lower", extent=(-1, 1, -1, 1), cmap=cmap)
    ax.set_axis_off()
    ax.set_title(title, fontsize=7)
    bar = ax.figure.colorbar(im, ax=ax, orientation="horizontal", fraction=0.06, pad=0.04)
    bar.ax.tick_params(labelsize=6)
    return im


def plot_aspect_scan(ds: xr.Dataset, path) -> Path:
    """u_kin versus Lx/Ly (Fig. 1 top, theory)."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    r = ds["aspect_ratio"].values
    ax.plot(r, ds["u_kin"].values, "o", label="spectral solver")
    ax.plot(r, ds["u_kin_closed_form"].values, "-", label="Eq. (ukinpart)")
    ax.set_xlabel(r"$L_x/L_y$")
    ax.set_ylabel(r"$u_\mathrm{kin}$")
    ax.set_title(f"two-mode potential, Ly = {ds.attrs['ly']:g}, xi = {ds.attrs['xi']:g}")
    ax.legend()
    return _save(fig, path)


def plot_kinetics_scan(alphas, table: dict, path, *, title: str = "") -> Path:
    """T_st, a2, xi and gamma of the Delta model versus alpha."""
    fig, axes = plt.subplots(2, 2, figsize=(8, 6), sharex=True)
    for ax, (key, label) in zip(axes.flat, (("T_st", r"$T_\mathrm{st}$"), ("a2", r"$a_2$"),
                                            ("xi", r"$\xi/\sigma$"), ("gamma", r"$\gamma$")), strict=False):
        ax.plot(alphas, table[key], "o-", ms=3)
        ax.set_ylabel(label)
        if key in ("xi", "T_st"):
            ax.set_yscale("log")
        ax.axhline(0.0, color="0.7", lw=0.5) if key in ("a2", "gamma") else None
    for ax in axes[1]:
        ax.set_xlabel(r"$\alpha$")
    fig.suptitle(_wrapped(title, 100))
    fig.tight_layout()
    return _save(fig, path)


def _lowpass(f: np.ndarray, mx: int, my: int) -> np.ndarray:
    """Keep the Fourier modes |m_x| <= mx, |m_y| <= my of a periodic cell field."""
    F = np.fft.fft2(f)
    ax = np.abs(np.fft.fftfreq(f.shape[0], 1.0 / f.shape[0]))[:, None]
    ay = np.abs(np.fft.fftfreq(f.shape[1], 1.0 / f.shape[1]))[None, :]
    return np.real(np.fft.ifft2(np.where((ax <= mx) & (ay <= my), F, 0)))


def plot_figK(records: list[dict], extrapolations: dict, fields: xr.Dataset | None, path, *,
              title: str = "") -> Path:
    """Fig. K, the hydrodynamic limit: u_kin of MD and both theories against Kn; the MD/theory
    ratios of the mode amplitudes with their Kn -> 0 extrapolation; MD and hydro flows in the
    largest box; density and temperature along the cut y = 0 through the well."""
    import textwrap

    fig = plt.figure(figsize=(13, 13))
    # row 1 is a spacer for the legends and the fit text under the first row
    outer = fig.add_gridspec(4, 2, height_ratios=(1.0, 0.42, 0.5, 0.7), hspace=0.35, wspace=0.25)
    grid = {(0, 0): outer[0, 0], (0, 1): outer[0, 1], (1, 0): outer[2, 0], (1, 1): outer[2, 1],
            (2, 0): outer[3, 0], (2, 1): outer[3, 1]}
    markers = {2.0: "o", 0.5: "s"}
    colours = {"md": "C0", "perturbative": "C1", "hydro": "C2"}
    w0s = sorted({r["w0"] for r in records}, reverse=True)
    ax = fig.add_subplot(grid[0, 0])
    for w0 in w0s:
        sel = sorted((r for r in records if r["w0"] == w0), key=lambda r: r["knudsen"])
        kn = np.array([r["knudsen"] for r in sel])
        mk = markers.get(w0, "^")
        md = np.array([r["md"]["u_kin"] for r in sel], dtype=float)
        md_err = np.array([r["md"]["u_kin_err"] or 0.0 for r in sel], dtype=float)
        ax.errorbar(kn, md, yerr=md_err, fmt=mk, color=colours["md"], capsize=3, label=f"MD, W0 = {w0:g}")
        ax.plot(kn, [r["perturbative"]["u_kin"] for r in sel], mk + "--", color=colours["perturbative"], mfc="none",
                label=f"O(W0^2) theory, W0 = {w0:g}")
        hy = [np.nan if r["hydro"] is None else r["hydro"]["u_kin"] for r in sel]
        ax.plot(kn, hy, mk + ":", color=colours["hydro"], mfc="none", label=f"nonlinear hydro, W0 = {w0:g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("Knudsen number  l / Ly")
    ax.set_ylabel(r"$u_\mathrm{kin}\ /\ \sqrt{T_\mathrm{init}/m}$")
    ax.set_title("flow speed (same estimator for all three)", fontsize=9)
    # legends below the axes: never over the data
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)

    axr = fig.add_subplot(grid[0, 1])
    texts = []
    for w0 in w0s:
        sel = sorted((r for r in records if r["w0"] == w0 and abs(r["lengths"][0] / r["lengths"][1] - 4) < 1e-9),
                     key=lambda r: r["knudsen"])
        kn = np.array([r["knudsen"] for r in sel])
        mk = markers.get(w0, "^")
        for key, colour, label in (("ratio_md_hydro", colours["hydro"], "MD / hydro"),
                                   ("ratio_md_perturbative", colours["perturbative"], "MD / O(W0^2)")):
            val = np.array([np.nan if r[key] is None else r[key] for r in sel], dtype=float)
            err = np.array([np.nan if r[key + "_err"] is None else r[key + "_err"] for r in sel], dtype=float)
            axr.errorbar(kn, val, yerr=err, fmt=mk, color=colour, capsize=3, label=f"{label}, W0 = {w0:g}")
            ex = extrapolations.get(key, {}).get(f"{w0:g}")
            if ex and ex.get("value") is not None:
                kk = np.linspace(0, kn.max() * 1.05, 40)
                curve = sum(c * kk**i for i, c in enumerate(ex.get("coefficients") or (ex["value"], ex["slope"])))
                axr.plot(kk, curve, "-", color=colour, lw=0.8, alpha=0.7)
                axr.errorbar([0], [ex["value"]], yerr=[ex["err"]], fmt=mk, mfc="none", color=colour, capsize=4)
                texts.append(f"{label}, W0 = {w0:g}: Kn -> 0: {ex['value']:.2f} +- {ex['err']:.2f}")
    axr.axhline(1.0, color="0.5", lw=0.8)
    axr.set_xlim(left=-0.01)
    axr.set_yscale("log")
    axr.set_xlabel("Knudsen number  l / Ly")
    axr.set_ylabel("MD / theory (mode amplitudes)")
    axr.set_title("ratio and its polynomial extrapolation (open symbols: Kn -> 0)", fontsize=9)
    axr.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    if texts:
        fits = sorted({ex["fit"].split(",")[0] for key in extrapolations.values() for ex in key.values()
                       if ex and ex.get("value") is not None})
        axr.text(0.5, -0.36, "\n".join(texts + ["fit: " + "; ".join(fits) + " (weighted least squares)"]),
                 transform=axr.transAxes, fontsize=7, va="top", ha="center")
    if fields is not None:
        x, y = fields["x"].values, fields["y"].values
        lx, ly = float(x[-1] + x[0]), float(y[-1] + y[0])
        # single cells are noise: keep the wavelengths >= Ly/3 of n and j (the flows live there)
        mx, my = 3 * max(1, round(lx / ly)), 3
        lowpass = lambda f: _lowpass(np.nan_to_num(f), mx, my)  # noqa: E731
        # the momentum density j = n u (what the amplitudes weigh), in units of its rms
        mjx, mjy = lowpass(fields["md_jx"].values), lowpass(fields["md_jy"].values)
        flow_panel(fig.add_subplot(grid[1, 0]), x, y, mjx, mjy, None, colorbar_label="|n u| / rms",
                   title=f"MD n u, {lx:g} x {ly:g} (modes |m_x| <= {mx}, |m_y| <= {my})")
        if "hydro_ux" in fields:
            hn = fields["hydro_n"].values
            hx, hy = hn * fields["hydro_ux"].values, hn * fields["hydro_uy"].values
            flow_panel(fig.add_subplot(grid[1, 1]), x, y, hx, hy, None, colorbar_label="|n u| / rms",
                       title=f"nonlinear hydrodynamics n u, {lx:g} x {ly:g}")
        # the cut y = 0 through the well (cell rows either side of y = 0, averaged), well centred
        rows = [0, len(y) - 1]
        xs = x - x[len(x) // 2]
        cut = lambda f: np.roll(np.nanmean(f[:, rows], axis=1), len(x) // 2)  # noqa: E731
        axn = fig.add_subplot(grid[2, 0])
        axn.semilogy(xs, cut(fields["md_n"].values), ".", ms=2, color=colours["md"], label="MD")
        if "hydro_n" in fields:
            axn.semilogy(xs, cut(fields["hydro_n"].values), "-", color=colours["hydro"], label="nonlinear hydro")
        axn.set_xlabel("x / sigma (well at 0), cut along y = 0")
        axn.set_ylabel("number density")
        axn.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
        axt = fig.add_subplot(grid[2, 1])
        # temperature from blocks of 4 cells along x: single cells on the hill are rarely visited
        nT = cut(fields["md_n"].values * fields["md_T"].values)
        nn = cut(fields["md_n"].values)
        k = 4
        m = len(xs) // k
        with np.errstate(invalid="ignore", divide="ignore"):
            Tb = nT[: m * k].reshape(m, k).sum(1) / nn[: m * k].reshape(m, k).sum(1)
        axt.plot(xs[: m * k].reshape(m, k).mean(1), Tb, ".", ms=3, color=colours["md"], label="MD (4-cell bins)")
        if "hydro_T" in fields:
            axt.plot(xs, cut(fields["hydro_T"].values), "-", color=colours["hydro"], label="nonlinear hydro")
        axt.plot(xs, cut(fields["perturbative_T"].values), "--", color=colours["perturbative"],
                 label="linear response T0 + T1")
        axt.set_xlabel("x / sigma (well at 0), cut along y = 0")
        axt.set_ylabel("granular temperature")
        axt.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, frameon=False)
    if title:
        fig.suptitle("\n".join(textwrap.wrap(title, 110)), fontsize=10)
    return _save(fig, path)


def plot_fig2md(records: list[dict], curves: dict, path, *, title: str) -> Path:
    """Fig. 2 with MD: the measured velocity of the Janus intruder along its axis (points
    with error bars, one marker per surface rule) on the theory's curves V_z(xi/R) in
    absolute units (sigma sqrt(T_init/m)), and beside it the same numbers scaled by the
    theory (V_md / V_theory, 1 = agreement). `curves`: boundary -> (xi/R array, V_z array).
    Where the records carry the first-order theory (heat-flux creep), it is drawn at each point
    beside them: the O(W^2) theory plus it (crosses), and MD over that sum (right, filled)."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.4))
    styles = {"no-slip": ("o", "C0"), "slip": ("s", "C3"), "diffuse": ("D", "C2")}
    for boundary, (x, v) in curves.items():
        marker, colour = styles[boundary]
        ax.semilogx(x, v, "-", color=colour, lw=1.2, label=f"theory, {boundary} sphere")
    for boundary in styles:
        rows = [r for r in records if r["boundary"] == boundary]
        if not rows:
            continue
        marker, colour = styles[boundary]
        xr_ = [r["xi"] / r["radius"] for r in rows]
        ax.errorbar(xr_, [r["velocity"][2] for r in rows], yerr=[r["velocity_err"][2] for r in rows], fmt=marker,
                    color=colour, ms=6, capsize=3, mfc="white", label=f"MD, {boundary} (bounce-back)"
                    if boundary == "no-slip" else "MD, slip (specular)")
        ratio = [r["ratio"] if r["ratio"] is not None else np.nan for r in rows]
        ratio_err = [r["ratio_err"] if r["ratio_err"] is not None else np.nan for r in rows]
        bx.errorbar(xr_, ratio, yerr=ratio_err, fmt=marker, color=colour, ms=6, capsize=3, mfc="white",
                    label=f"{boundary}: MD / O(W^2)")
        if any(r.get("first_order") for r in rows):
            ax.plot(xr_, [r["velocity_theory_total"][2] for r in rows], "x", color=colour, ms=8, mew=1.5,
                    label=f"O(W^2) + first order (heat-flux creep), {boundary}")
            total = [r["ratio_total"] if r.get("ratio_total") is not None else np.nan for r in rows]
            total_err = [r["ratio_total_err"] if r.get("ratio_total_err") is not None else np.nan for r in rows]
            bx.errorbar(xr_, total, yerr=total_err, fmt=marker, color=colour, ms=6, capsize=3,
                        label=f"{boundary}: MD / (O(W^2) + first order)")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel(r"$\xi/R$")
    ax.set_ylabel(r"$V_z$  ($\sigma\,\sqrt{T_\mathrm{init}/m}$)")
    ax.set_title("velocity along the Janus axis", fontsize=10)
    ax.legend(fontsize=8, loc="best")
    bx.axhline(1.0, color="0.4", lw=1, ls="--", label="theory")
    bx.axhline(0.0, color="0.6", lw=0.8)
    bx.set_xscale("log")
    bx.set_xlabel(r"$\xi/R$")
    bx.set_ylabel(r"$V_\mathrm{MD}/V_\mathrm{theory}$ along the axis")
    bx.set_title("MD over theory", fontsize=10)
    bx.legend(fontsize=8, loc="best")
    fig.suptitle(textwrap.fill(title, 120), fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_phoresis_profiles(profiles: list[tuple[str, xr.Dataset]], path, *, title: str) -> Path:
    """The fields around the held intruder, MD (points with errors) beside the theory (lines):
    the Legendre l = 0 (minus its outermost shell) and l = 1 projections of the density and
    temperature versus r, and the MD flow's l = 1 (u_r) and l = 0 (u_theta) projections."""
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8))
    for k, (label, p) in enumerate(profiles):
        colour = f"C{k}"
        r = p["r"].values
        for ax, (name, theory) in zip(axes[:2], (("n", "n1_theory"), ("T", "T1_theory")), strict=True):
            for l, marker in ((0, "o"), (1, "s")):
                y = p[name].values[l] - (p[name].values[l][-1] if l == 0 else 0.0)
                ax.errorbar(r, y, yerr=p[f"{name}_err"].values[l], fmt=marker, ms=4, color=colour, mfc="white"
                            if l == 0 else colour, capsize=2, label=f"MD l = {l} ({label})")
                if theory in p:
                    t = p[theory].values[l] - (p[theory].values[l][-1] if l == 0 else 0.0)
                    ax.plot(r, t, "-" if l == 1 else "--", color=colour, lw=1.2, label=f"theory l = {l}")
        for ax, (name, l) in zip(axes[2:], (("u_r", 1), ("u_theta", 0)), strict=True):
            ax.errorbar(r, p[name].values[l], yerr=p[f"{name}_err"].values[l], fmt="o", ms=4, color=colour,
                        capsize=2, label=f"MD ({label})")
    labels = [r"$n_l(r)$ ($l = 0$ minus its outermost shell)", r"$T_l(r)$ (same)",
              r"$u_{r}$, $l = 1$ (intruder frame)", r"$u_\theta$, $l = 0$"]
    for ax, lab in zip(axes, labels, strict=True):
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_xlabel(r"$r$ ($\sigma$)")
        ax.set_title(lab, fontsize=9)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(textwrap.fill(title, 140), fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_response(table: dict, curves: dict, free_streaming: dict, path, *, title: str = "") -> Path:
    """Fig. R, the gas's own response to one mode of W: n1_k/W_k and T1_k/W_k against k lambda
    (log x), MD (points, standard errors from the realisations) on the Navier-Stokes, first-Sonine
    response of the ideal and the Enskog gas, the kinetic (BGK) response of the Enskog gas with the
    first-Sonine and with MD's measured distribution (lines), and the free-streaming limits (dashed).
    `table`: the figure's summary entry (k_lambda, n_response(_err), T_response(_err), lengths);
    `curves`: name -> (k lambda, n1/W, T1/W) on a fine grid; `free_streaming`: label -> (n1/W, T1/W)."""
    def values(key):
        return np.array([np.nan if v is None else v for v in table[key]], dtype=float)

    dim = len(table.get("lengths", (0, 0)))
    kl = values("k_lambda")
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.0))
    styles = {"ideal": ("C1", "--", "Navier-Stokes, ideal gas"),
              "enskog": ("C2", "-", "Navier-Stokes, Enskog gas (pressure and transport)"),
              "kinetic": ("C4", "-.", "kinetic (BGK, exact in k), Enskog gas, first-Sonine F"),
              "kinetic-md": ("C3", "-", "kinetic (BGK, exact in k), Enskog gas, MD's F (a2, a3, a4)")}
    levels: dict[str, tuple[str, Any]] = {"first Sonine": ("0.35", (0, (5, 3))), "MD's F": ("C3", (0, (2, 2)))}
    labels = {"n": (rf"$n_1(k)/W(k)$  ($\sigma^{{-{dim}}}\,T_\mathrm{{init}}^{{-1}}$)", "density"),
              "T": (r"$T_1(k)/W(k)$", "temperature")}
    for ax, q in zip(axes, ("n", "T"), strict=True):
        for gas, (x, n1, T1) in curves.items():
            colour, ls, label = styles.get(gas, ("C5", ":", gas))
            ax.plot(x, n1 if q == "n" else T1, ls=ls, color=colour, lw=1.3, label=label)
        for name, (n_level, T_level) in free_streaming.items():
            colour, dashes = levels.get(name, ("0.6", ":"))
            ax.axhline(n_level if q == "n" else T_level, color=colour, lw=1.0, ls=dashes,
                       label=f"free streaming (collisionless limit), {name}")
        ax.errorbar(kl, values(f"{q}_response"), yerr=values(f"{q}_response_err"), fmt="o", color="C0", ms=5,
                    capsize=3, mfc="white", label="MD: odd part of the response at +-w0")
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))  # 0.2, not 2 x 10^-1
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(r"$k\lambda$  (wavenumber x mean free path)")
        ax.set_ylabel(labels[q][0])
        ax.set_title(f"the {labels[q][1]} response", fontsize=10)
    handles, names = axes[0].get_legend_handles_labels()
    # one legend under both panels: nothing is drawn over the data
    fig.legend(handles, names, loc="lower center", ncol=2, fontsize=8, frameon=False, bbox_to_anchor=(0.5, 0.0))
    if title:
        fig.suptitle(_wrapped(title, 120), fontsize=9)
    fig.tight_layout(rect=(0, 0.17, 1, 1))
    return _save(fig, path)


def _optimal_panel(ax, lengths, W, *, xi, gamma, eta0, title):
    """W (colour) and its O(W^2) flow (streamlines) on `ax`."""
    from ..theory.periodic import solve

    Lx, Ly = lengths
    flow = solve(W, lengths, xi=xi, gamma=gamma, eta0=eta0)
    x = np.arange(W.shape[0]) * Lx / W.shape[0]
    y = np.arange(W.shape[1]) * Ly / W.shape[1]
    limit = float(np.abs(W).max()) or 1.0
    mesh_ = ax.pcolormesh(x, y, W.T, shading="nearest", cmap="RdBu_r", vmin=-limit, vmax=limit, rasterized=True)
    ux, uy = flow["ux"].values, flow["uy"].values
    if np.any(np.hypot(ux, uy) > 1e-12 * max(float(np.abs(W).max()), 1.0)):
        ax.streamplot(x, y, ux.T, uy.T, color="k", density=1.0, linewidth=0.7, arrowsize=0.7)
    ax.set_aspect("equal")
    ax.set_xlim(0, x.max())
    ax.set_ylim(0, y.max())
    ax.set_title(_wrapped(title, 60), fontsize=8)
    ax.set_xlabel("x / sigma")
    ax.set_ylabel("y / sigma")
    ax.figure.colorbar(mesh_, ax=ax, label="W", shrink=0.8)


def _optimal_fields(result, resolution: int):
    from ..theory.optimal import fourier_basis, reference_potential

    Lx, Ly = result.lengths
    shape = (resolution, max(8, int(round(resolution * Ly / Lx))))
    fine = fourier_basis(result.lengths, result.modes, shape=shape)
    return fine.field(result.coefficients), reference_potential(result.lengths, result.norm, shape)


def plot_optimal(result, path, *, resolution: int = 64) -> Path:
    """The optimal W (colour) with its O(W^2) flow (streamlines), beside the paper's
    two-mode W of the same norm and its flow (2D `theory.optimal.OptimalPotential`)."""
    return plot_optimal_patterns([result], path, resolution=resolution)


def plot_optimal_patterns(results, path, *, resolution: int = 64, suptitle: str = "") -> Path:
    """One row per 2D `OptimalPotential`: the optimal W with its flow, then the two-mode W
    of the same norm with its flow."""
    rows = len(results)
    widest = max(r.lengths[0] / r.lengths[1] for r in results)
    fig, axes = plt.subplots(rows, 2, figsize=(min(14.0, 4.0 + 2.4 * widest * 2), 1.2 + 3.0 * rows / max(1.0, widest / 2)),
                             squeeze=False, layout="constrained")
    for (left, right), r in zip(axes, results, strict=True):
        if len(r.lengths) != 2:
            raise ValueError("plot_optimal draws 2D potentials")
        W, W_ref = _optimal_fields(r, resolution)
        kw = dict(xi=r.xi, gamma=r.gamma, eta0=r.eta0)
        aspect = r.lengths[0] / r.lengths[1]
        _optimal_panel(left, r.lengths, W, title=f"optimal W, Lx/Ly = {aspect:.3g}: u_kin = {r.u_kin:.3g}", **kw)
        _optimal_panel(right, r.lengths, W_ref, title=f"two-mode W (same norm): u_kin = {r.u_kin_two_mode:.3g}", **kw)
    if not suptitle:
        r = results[0]
        gain = "no flow from the two-mode W" if not np.isfinite(r.gain) else f"gain {r.gain:.3g}"
        suptitle = (f"Optimal W ({r.norm} norm, modes <= {r.modes}, objective {r.objective}): {gain}"
                    if rows == 1 else "Optimal W and the two-mode W of the same norm")
    fig.suptitle(_wrapped(suptitle, 90), fontsize=10)
    return _save(fig, path)


def plot_optimal_hydro(result, path) -> Path:
    """The hydrodynamic optimum (`theory.optimal.hydro.optimal_convection_hydro`): W (colour)
    with its nonlinear steady flow (streamlines, the net current in the title), and the
    objective at every solve of the ascent from each start, against the two-mode W's."""
    ds = result.flow
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.0), layout="constrained", width_ratios=(2, 1))
    Lx, Ly = result.lengths
    W = result.W
    x = np.arange(W.shape[0]) * Lx / W.shape[0]
    y = np.arange(W.shape[1]) * Ly / W.shape[1]
    limit = float(np.abs(W).max()) or 1.0
    mesh_ = a.pcolormesh(x, y, W.T, shading="nearest", cmap="RdBu_r", vmin=-limit, vmax=limit, rasterized=True)
    if ds is not None:
        ux, uy = ds["ux"].values, ds["uy"].values
        a.streamplot(x, y, ux.T, uy.T, color="k", density=1.0, linewidth=0.7, arrowsize=0.7)
    a.set_aspect("equal")
    a.set_xlim(0, x.max())
    a.set_ylim(0, y.max())
    U = result.mean_flow or [float("nan"), float("nan")]
    a.set_title(_wrapped(f"hydrodynamic optimum, rms W = {result.rms_W:.3g}: u_kin = {result.u_kin:.3g} "
                         f"({result.gain:.3g} x the two-mode W), net current U = ({U[0]:.3g}, {U[1]:.3g})", 70),
                fontsize=8)
    a.set_xlabel("x / sigma")
    a.set_ylabel("y / sigma")
    fig.colorbar(mesh_, ax=a, label="W", shrink=0.8)
    for run in result.starts:
        h = [v for v in run.get("history", []) if v is not None]
        b.plot(np.arange(1, len(h) + 1), h, "o-", ms=3, label=f"from {run['start']}")
    b.axhline(result.u_kin_two_mode, color="0.5", lw=0.8, ls="--", label="two-mode W")
    b.set_yscale("log")
    b.set_xlabel("solve")
    b.set_ylabel(result.objective.replace("_", " "))
    b.legend(fontsize=7)
    b.set_title("the ascent", fontsize=8)
    return _save(fig, path)


def _coarse_grained(a: np.ndarray, b: int = 8) -> np.ndarray:
    """Means over b x b blocks of a 2D array (the trailing partial blocks dropped)."""
    nx, ny = (a.shape[0] // b) * b, (a.shape[1] // b) * b
    return a[:nx, :ny].reshape(nx // b, b, ny // b, b).mean(axis=(1, 3))


def plot_optimal_md(folder, path) -> Path:
    """An `optimal_md` folder's fresh-seed verification: the winner and the two-mode W (colour)
    with MD's flow (black streamlines, coarse-grained to 8 x 8 cells) and the hydrodynamic flow
    (white), each panel titled with MD's u_kin and net current."""
    folder = Path(folder)
    runs = [(name, folder / name / "fields.nc") for name in ("verify_box_winner", "verify_box_two_mode")]
    missing = [str(p) for _, p in runs if not p.exists()]
    if missing:
        from ..errors import GrainflowInputError
        raise GrainflowInputError(f"no fresh-seed verification in {folder}: missing {', '.join(missing)}")
    fig, axes = plt.subplots(2, 1, figsize=(9.5, 6.2), layout="constrained")
    for ax, (name, nc) in zip(axes, runs, strict=True):
        with xr.open_dataset(nc) as ds:
            ds = ds.load()
        x, y = ds["x"].values, ds["y"].values
        W = ds["W"].values
        limit = float(np.abs(W).max()) or 1.0
        mesh_ = ax.pcolormesh(x, y, W.T, shading="nearest", cmap="RdBu_r", vmin=-limit, vmax=limit, rasterized=True)
        fig.colorbar(mesh_, ax=ax, label="W", shrink=0.8)
        n = ds["md_n"].values
        coarse = _coarse_grained   # the MD flow per 8 x 8 cells (per-cell noise)
        ux, uy = coarse(ds["md_jx"].values) / coarse(n), coarse(ds["md_jy"].values) / coarse(n)
        xc, yc = coarse(np.broadcast_to(x[:, None], W.shape))[:, 0], coarse(np.broadcast_to(y[None, :], W.shape))[0]
        ax.streamplot(xc, yc, ux.T, uy.T, color="k", density=0.9, linewidth=0.7, arrowsize=0.7)
        if "hydro_ux" in ds:
            ax.streamplot(x, y, ds["hydro_ux"].values.T, ds["hydro_uy"].values.T, color="w", density=0.5,
                          linewidth=0.5, arrowsize=0.5)
        U = float(ds["md_jx"].values.sum() / n.sum())
        summary = folder / name / "comparison.json"
        label = name.replace("verify_box_", "").replace("_", "-")
        title = f"{label}: MD net current U_x = {U:.3g}"
        if summary.exists():
            import json as _json
            md = _json.loads(summary.read_text())["md"]
            title += f", MD u_kin = {md['u_kin']:.3g} +- {md['u_kin_err']:.2g}"
        ax.set_title(title + " (black: MD, white: hydrodynamics)", fontsize=8)
        ax.set_xlim(0, float(x.max() + x.min()))
        ax.set_ylim(0, float(y.max() + y.min()))
        ax.set_aspect("equal")
        ax.set_xlabel("x / sigma")
        ax.set_ylabel("y / sigma")
    return _save(fig, path)


def plot_optimal_rms_gains(record: dict, path, *, md_points=(), title: str = "") -> Path:
    """Gain over the two-mode W of the same rms against rms (`examples/optimal_hydro.py`'s
    record): the O(W^2) optimum by its O(W^2) theory (one number), by the nonlinear
    hydrodynamics, and the hydrodynamic optimum; MD points (rms, gain, err, label) on top; and
    the rms up to which the O(W^2) design holds (its flow within 90 % of the nonlinear one)."""
    g, rms = record["gains"], np.asarray(record["rms"], dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    ax.plot(rms, g["gain_perturbative_theory"], "k--", label="O(W^2) optimum, O(W^2) theory")
    ax.plot(rms, g["gain_perturbative_optimum"], "s-", label="O(W^2) optimum, nonlinear hydrodynamics")
    ax.plot(rms, g["gain_hydro_optimum"], "o-", label="hydrodynamic optimum, nonlinear hydrodynamics")
    for r, gain, err, label in md_points:
        ax.errorbar([r], [gain], yerr=[err], fmt="D", capsize=3, label=label)
    valid = record.get("perturbative_validity_rms")
    if valid:
        ax.axvline(valid, color="0.5", lw=0.8, ls=":", label=f"O(W^2) design holds below rms {valid:.3g}")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("rms W / T")
    ax.set_ylabel("u_kin / u_kin(two-mode W of the same rms)")
    ax.legend(fontsize=7)
    ax.set_title(_wrapped(title or f"Optimal W on {record['lengths'][0]:g} x {record['lengths'][1]:g}, the paper's gas",
                          80), fontsize=9)
    return _save(fig, path)


def plot_optimal_gains(scan: xr.Dataset, path, *, paper_gas: xr.Dataset | None = None, title: str = "") -> Path:
    """The optimal W's u_kin gain over the two-mode W of the same l2 norm versus Lx/Ly and
    versus xi (`theory.optimal.convection_gains`)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    for ds, label in ((scan, "xi = 3 (gamma = eta0 = 1)"), (paper_gas, "the paper's gas (kinetic xi = 69.9)")):
        if ds is None:
            continue
        finite = np.isfinite(ds["gain"].values)
        a.plot(ds["aspect_ratio"].values[finite], ds["gain"].values[finite], "o-", label=label)
    a.axhline(1.0, color="0.6", lw=0.8)
    a.set_xlabel("Lx / Ly")
    a.set_ylabel("u_kin(optimal) / u_kin(two-mode)")
    a.set_title("gain versus the aspect ratio (Lx/Ly = 1: the two-mode W drives no flow)", fontsize=8)
    a.legend(fontsize=8)
    b.semilogx(scan["xi"].values, scan["gain_xi"].values, "o-")
    b.axhline(1.0, color="0.6", lw=0.8)
    b.set_xlabel("xi / sigma")
    b.set_ylabel("gain")
    b.set_title(f"gain versus xi at Lx/Ly = {scan.attrs['xi_aspect']:g}, Ly = {scan.attrs['ly']:g}", fontsize=8)
    if title:
        fig.suptitle(_wrapped(title, 100), fontsize=10)
    return _save(fig, path)


def plot_optimal_intruder(results, path, *, title: str = "") -> Path:
    """The optimal intruder (`theory.optimal.optimal_intruder`, one per xi/R): its speed's
    gain over the Janus W of the same l2 norm versus xi/R, and the surface pattern
    W(R, theta) of the optimum at the xi/R nearest 0.85 (Fig. 2's maximum)."""
    fig = plt.figure(figsize=(10, 4.2), layout="constrained")
    grid = fig.add_gridspec(1, 3, width_ratios=(2.2, 1.0, 1.0))
    a = fig.add_subplot(grid[0, 0])
    x = [r.xi / r.radius for r in results]
    a.semilogx(x, [r.gain for r in results], "o-", label="optimal W / Janus W (same norm)")
    a.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # minor labels of a short decade collide
    a.axhline(1.0, color="0.6", lw=0.8)
    a.set_xlabel("xi / R")
    a.set_ylabel("|V| gain")
    a.set_title("speed gain of the optimal W over the Janus W", fontsize=8)
    a.legend(fontsize=7)
    pick = min(results, key=lambda r: abs(math.log(r.xi / r.radius / 0.85)))
    sphere_panel(fig.add_subplot(grid[0, 1]), pick.surface,
                 title=f"optimal W on the surface, xi/R = {pick.xi / pick.radius:.3g} (m = {pick.m})")
    janus = lambda t, p: np.exp(-1.0) * (1 + np.cos(t))  # noqa: E731
    sphere_panel(fig.add_subplot(grid[0, 2]), janus, title="Janus W on the surface")
    if title:
        fig.suptitle(_wrapped(title, 100), fontsize=10)
    return _save(fig, path)


def plot_wall_layer(layer, path, *, title: str, first_order: dict | None = None) -> Path:
    """The gas layer at the held intruder's wall (`experiments.phoresis.wall_layer`), four panels:
    the temperature and the tangential heat flux against theta in the shells next to the wall (test
    (a): Fourier's law would make q_theta run against dT/dtheta), the measured slip u_theta beside
    the heat-flux slip law -q_theta/(5p) applied to MD's own q (and, with `first_order`, the
    Navier-Stokes theory's dipolar q_theta = Q sin theta at the wall, Q = -(3/2) <q_t>_z), and the
    force balance over the control spheres (-Phi kinetic, -Phi collisional, the reaction beyond,
    their sum and the measured force)."""
    f = layer.fields
    theta = np.degrees(f["theta"].values)
    R = layer.radius
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.0))
    shells = [i for i, r in enumerate(f["r"].values) if r - R <= 2.0][::2]
    for k, i in enumerate(shells):
        colour = f"C{k}"
        label = f"r - R = {f['r'].values[i] - R:.2f}"
        axes[0].errorbar(theta, f["T"].values[i], yerr=f["T_err"].values[i], fmt="o-", ms=3, color=colour,
                         lw=0.8, label=label)
        q = f["q_theta_kinetic"].values[i]
        axes[1].errorbar(theta, q, yerr=f["q_theta_kinetic_err"].values[i], fmt="o-", ms=3, color=colour, lw=0.8,
                         label=label)
        p = (f["P_rr_kinetic"].values[i] + f["P_thth_kinetic"].values[i] + f["P_phph_kinetic"].values[i]) / 3
        axes[2].errorbar(theta, f["u_theta"].values[i], yerr=f["u_theta_err"].values[i], fmt="o", ms=3,
                         color=colour, label=f"u_theta, {label}")
        axes[2].plot(theta, -q / (5 * p), "-", color=colour, lw=1.0, label=f"-q_theta/(5p), {label}")
    if first_order is not None and first_order.get("surface_heat_flux"):
        Q = -1.5 * first_order["surface_heat_flux"][2]
        axes[1].plot(theta, Q * np.sin(np.radians(theta)), "k--", lw=1.2, label="Navier-Stokes theory at the wall")
        axes[2].plot(theta, -Q * np.sin(np.radians(theta)) / (5 * first_order["pressure"]), "k--", lw=1.2,
                     label="slip law, theory's q")
    for ax, ylabel, name in ((axes[0], "T", "temperature at the wall"),
                             (axes[1], r"$q_\theta$ (kinetic)", "heat flux along the wall (test (a))"),
                             (axes[2], r"$u_\theta$", "slip: measured and -q/(5p)")):
        ax.set_xlabel(r"$\theta$ (degrees from the axis)")
        ax.set_ylabel(ylabel)
        ax.set_title(name, fontsize=10)
        if ax is not axes[0]:
            ax.axhline(0.0, color="0.6", lw=0.6)
        ax.legend(fontsize=6, loc="best")
    rows = layer.balance
    r = [b["r"] for b in rows]
    ax = axes[3]
    for key, label in (("flux_kinetic", "-Phi kinetic"), ("flux_collisional", "-Phi collisional"),
                       ("reaction_beyond", "F_W(r > r_c)")):
        ax.errorbar(r, [b[key] for b in rows], yerr=[b[f"{key}_err"] for b in rows], fmt="o-", ms=3, label=label)
    ax.errorbar(r, [b["total"] for b in rows], yerr=[b["total_err"] for b in rows], fmt="ks-", ms=3,
                label="sum (= F at every r_c)")
    ax.axhline(layer.force_axis, color="C3", lw=1, ls="--", label="F measured (contacts + reaction)")
    ax.set_xlabel(r"control sphere $r_c$")
    ax.set_ylabel("force along the axis")
    ax.set_title("force balance over the control spheres", fontsize=10)
    ax.legend(fontsize=6, loc="best")
    fig.suptitle(textwrap.fill(title, 150), fontsize=9)
    fig.tight_layout()
    return _save(fig, path)
