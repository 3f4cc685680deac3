"""The reproduction's parameters, every preset in one place: the paper's gas and boxes, and
how much MD each figure runs (`PRESETS` for the aspect-ratio ensembles of Figs. 1, B, C;
`KNUDSEN_PRESETS` for the box-size scan of Fig. K; `PHORESIS_PRESETS` for the held intruder;
`RESPONSE_PRESETS` for the gas's own response to one mode of W, Fig. R)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..experiments.knudsen import Box, ScanPreset
from ..md import MDConfig

ALPHA, DELTA, W0, LY = 0.85, 0.1643, 2.0, 30.0
ASPECT_RATIOS = (1.0, 1.6, 2.0, 3.0, 4.0)


@dataclass(frozen=True)
class Preset:
    realisations: int
    equilibrate: float
    duration: float
    block: float
    description: str
    hydro: bool = True  # fig1's nonlinear-hydrodynamics column (about 20 s for the five boxes)


PRESETS = {
    # ~2 min of MD on 2 cores (1.3e9 events); see docs/physics.md for the transient. The
    # duration was 1e6 until 2026-12-18: cut so that `make demo` fits in 20 minutes
    # (errors 1.8 times larger)
    "quick": Preset(8, 1e4, 3e5, 1e4, "8 realisations x (1e4 transient + 3e5 measured) per aspect ratio"),
    "paper": Preset(100, 1e7, 1e7, 1e5, "the paper's protocol: 100 realisations x (1e7 transient + 1e7 measured)"),
    # a seconds-long run of the whole pipeline, for tests (numbers are noise)
    "smoke": Preset(3, 200.0, 2000.0, 200.0, "pipeline check only: 3 realisations x 2e3", hydro=False),
}


def md_config(aspect_ratio: float, preset: Preset) -> MDConfig:
    """The paper's gas in an Lx/Ly box: Ly = 30, N = 25 Lx/Ly (density 0.0278)."""
    lx = aspect_ratio * LY
    return MDConfig(n_particles=int(round(25 * aspect_ratio)), lengths=(lx, LY), alpha=ALPHA, delta=DELTA,
                    potential="two-mode", w0=W0, block=preset.block)


def nominal_coefficients() -> tuple[float, float, float]:
    """xi, gamma, eta0 of the paper's gas at its nominal density 25/Ly^2 (N = 25 Lx/Ly in
    an Lx x 30 box): one set for the smooth theory curve over all aspect ratios."""
    from ..theory.kinetics import DeltaModel

    model = DeltaModel(ALPHA, DELTA, 25 / LY**2)
    return model.xi, model.gamma, model.eta0


@dataclass(frozen=True)
class PhoresisPreset:
    """fig2md: the Janus intruder W = w0 e^{-r/R}(1 + p cos theta) held at the centre of a
    cubic box of side `box`, measured at each (density, boundary) of `points` (the density
    sets xi, hence xi/R) with `realisations` x `duration` of MD."""

    w0: float
    p: float
    radius: float
    box: float
    realisations: int
    duration: float
    points: tuple[tuple[float, str], ...]
    description: str
    blocks: int = 10  # per realisation; each must last several gas-momentum relaxation times


PHORESIS_PRESETS = {
    # seconds: the pipeline only (the numbers are noise)
    "smoke": PhoresisPreset(2.0, 1.0, 3.0, 14.0, 1, 400.0, ((0.1, "no-slip"),), "pipeline check: 1 x 400", blocks=2),
    # one point near the theory's maximum (xi/R = 0.91 at n = 0.2, R = 6): ~13 min on 2 cores
    # (2.5e9 events), V to ~30 % of the theory's (measured: 4.8e-4 at 4 x 5e4).
    # W0 = 4 T: resolving V at W0 = T within minutes here is impossible (the error falls as
    # (duration)^-1/2 and V as W0^2: W0 = 1 needs ~250 times the MD), so this point is in the
    # nonlinear range of W; the paper preset measures at W0 = 1.
    "quick": PhoresisPreset(4.0, 1.0, 6.0, 24.0, 4, 7e4, ((0.2, "no-slip"),),
                            "one point: n = 0.2 (xi/R = 0.91), W0 = 4, no-slip, 4 x 7e4"),
    # for a Dask cluster (~2e12 events): xi/R from 0.5 to 3 for both surfaces at W0 = 1
    "paper": PhoresisPreset(1.0, 1.0, 6.0, 24.0, 64, 4e5,
                            tuple((n, b) for b in ("no-slip", "slip") for n in (0.36, 0.2, 0.113, 0.06)),
                            "xi/R = 0.5 .. 3 (n = 0.36 .. 0.06), both surfaces, W0 = 1, 64 x 4e5 per point"),
}


# --- Fig. R: the gas's own response to one mode of W (experiments.response) ----------------

#: the measured duration per mode, in units of the mode's slowest hydrodynamic time
#: tau = 1/(nu k^2) (nu = eta0/(m n0)): 690 tau aims at a few parts in 1e3 of n1_k/W_k
#: (examples/response_scan.py; the per-realisation error ~ sqrt(2 n0/V) sqrt(2 tau/D))
DURATION_PER_TAU = 690.0


@dataclass(frozen=True)
class ResponsePreset:
    """Fig. R: W = +-w0 cos(2 pi M x/Lx) for each mode M of `modes` in one box of the paper's
    gas (alpha, Delta of ALPHA, DELTA) at `density`, `realisations` per sign; the duration of
    mode M is min(max_duration, 690 tau rounded to 1000) (`duration`), its seed seed_base + M
    (`seed`), its equilibration `equilibrate` (None: measure_response's rule, max(1000, 3 tau))."""

    lengths: tuple[float, ...]
    density: float
    w0: float
    modes: tuple[int, ...]
    realisations: int
    max_duration: float
    seed_base: int
    description: str
    equilibrate: float | None = None
    #: the homogeneous gas's velocity distribution (the kinetic line's Sonine coefficients): a
    #: square (cubic) periodic box of the same N and density, 4 seeds x this sampled time
    distribution_duration: float = 2e4

    def tau(self, mode: int) -> float:
        """The mode's slowest hydrodynamic time 1/(nu k^2) of the driven gas at N/V."""
        from ..theory.kinetics import DeltaModel

        volume = math.prod(self.lengths)
        gas = DeltaModel(ALPHA, DELTA, round(self.density * volume) / volume, dim=len(self.lengths))
        k = 2 * math.pi * mode / self.lengths[0]
        return 1.0 / (gas.eta0 / (gas.mass * gas.density) * k * k)

    def duration(self, mode: int) -> float:
        """min(max_duration, 690 tau rounded to 1000), at least 1000 (examples/response_scan.py's rule)."""
        return float(min(self.max_duration, max(1000.0, round(DURATION_PER_TAU * self.tau(mode), -3))))

    def seed(self, mode: int) -> int:
        return self.seed_base + int(mode)


#: examples/response_scan.py's box: k lambda = 0.03 M (lambda = 12.67, the mean free path)
RESPONSE_BOX = (2654.0, 30.0)
RESPONSE_PRESETS = {
    # seconds: the pipeline only (67 grains; the numbers are noise)
    "smoke": ResponsePreset((240.0, 10.0), 0.028, 0.2, (2, 5), 3, 400.0, 35,
                            "pipeline check: a 240 x 10 box, modes 2 and 5, 3 x 400 per sign", equilibrate=100.0,
                            distribution_duration=200.0),
    # exactly examples/response_scan.py's ensembles (same seeds 35 + M, durations, equilibrations):
    # k lambda 0.09 - 0.99, 1.6e10 events (the example took 32 min of wall time here)
    "quick": ResponsePreset(RESPONSE_BOX, 0.028, 0.2, (33, 25, 19, 14, 10, 7, 5, 3), 4, 1e5, 35,
                            "2654 x 30 box, W0 = 0.2, modes 33 .. 3 (k lambda 0.99 .. 0.09), 4 x min(1e5, 690 tau) "
                            "per sign"),
    # the example's full mode list, down to k lambda = 0.03; 690 tau but for modes 3, 2, 1 (capped at 1e6):
    # ~1.2e11 events, for a Dask cluster
    "paper": ResponsePreset(RESPONSE_BOX, 0.028, 0.2, (33, 25, 19, 14, 10, 7, 5, 3, 2, 1), 4, 1e6, 35,
                            "2654 x 30 box, W0 = 0.2, modes 33 .. 1 (k lambda 0.99 .. 0.03), 4 x min(1e6, 690 tau) "
                            "per sign"),
}


# --- Fig. K: the box-size scan (experiments.knudsen) -------------------------------------

# The first durations come from pilot ensembles of this gas (docs/physics.md, "Knudsen
# scan"): the spread of the mode amplitude between realisations falls about as 1/Ly^2
# at fixed duration while the signal stays near 1e-5 (W0 = 2), so the small boxes need
# ~1e6 time units and the large ones ~1e4; target_error then decides the count.
# The first counts follow the errors measured with 8 realisations each (2026-12-15/18:
# 9.4, 5.6, 4.3, 3.3 % at W0 = 2; 10.5 and, with 12, 17 % at W0 = 0.5): the boxes that
# had several times the precision asked start with 4 (the rule adds more if the spread
# of those says so), and the W0 = 0.5, Ly = 240 box, whose measured equilibration (6600)
# was 40 % of its cost at 1e4 per realisation, runs half as many realisations twice as
# long, to 25 % (21 % with 6, 16.5 % with 8 measured): the demo's 20 minutes, not the
# physics, set these; the paper preset asks 3 - 5 %.
KNUDSEN_QUICK = ScanPreset(
    boxes=(
        Box(30, 2.0, realisations=8, duration=1.5e5, max_realisations=24),
        Box(60, 2.0, realisations=4, duration=4e4, max_realisations=24),
        Box(120, 2.0, realisations=4, duration=2e4, max_realisations=24),
        Box(240, 2.0, realisations=4, duration=4e3, max_realisations=24),
        Box(120, 0.5, realisations=4, duration=6e4, target_error=0.2, max_realisations=12),
        Box(240, 0.5, realisations=6, duration=2e4, target_error=0.25, max_realisations=8),
    ),
    description="Lx/Ly = 4, Ly = 30..240 at W0 = 2, Ly = 120, 240 at W0 = 0.5; mode amplitude to 10 % (20, 25 %)",
)
KNUDSEN_PAPER = ScanPreset(
    boxes=tuple(
        [Box(ly, 2.0, realisations=16, duration=d, target_error=0.03, max_realisations=256)
         for ly, d in ((30, 1e6), (60, 2e5), (120, 5e4), (240, 1e4), (480, 4e3))]
        + [Box(ly, 0.5, realisations=16, duration=d, target_error=0.05, max_realisations=256)
           for ly, d in ((60, 1e6), (120, 2e5), (240, 2e4), (480, 4e3))]
        + [Box(ly, 2.0, aspect=2.0, realisations=16, duration=d, target_error=0.05, max_realisations=256)
           for ly, d in ((30, 1e6), (60, 2e5), (120, 5e4), (240, 1e4))]),
    description="the quick boxes plus Ly = 60, 480 at W0 = 0.5, Ly = 480 at W0 = 2 and Lx/Ly = 2; "
                "3 - 5 % errors (meant for a Dask cluster)",
)
KNUDSEN_SMOKE = ScanPreset(
    boxes=(Box(30, 2.0, realisations=3, duration=400.0, target_error=10.0, max_realisations=3),
           Box(60, 2.0, realisations=3, duration=200.0, target_error=10.0, max_realisations=3)),
    description="pipeline check only (numbers are noise)",
)
KNUDSEN_PRESETS = {"quick": KNUDSEN_QUICK, "paper": KNUDSEN_PAPER, "smoke": KNUDSEN_SMOKE}
