"""The convection of a 3D box of hard spheres in the three-mode potential, MD against the
3D perturbative theory (Eq. upart with DeltaModel(dim=3)'s xi and gamma) and the density
against the local-density law (Carnahan-Starling's Enskog pressure, and the ideal gas).

    .venv/bin/python examples/convection_3d.py                 # 60 x 30 x 15, 8 x 2e4: ~2 min on 2 cores
    .venv/bin/python examples/convection_3d.py 120 60 30 4 2e4 # the issue's box (~30 min on 2 cores)

Arguments: Lx Ly Lz realisations duration. The equilibration is measured by pilot runs.
Nothing is fitted: the ratio MD/theory of the flow amplitude is the result.
"""

import sys

from grainflow.experiments.convection import compare

args = sys.argv[1:]
lengths = tuple(float(a) for a in args[:3]) if len(args) >= 3 else (60.0, 30.0, 15.0)
realisations = int(args[3]) if len(args) > 3 else 8
duration = float(args[4]) if len(args) > 4 else 2e4

c = compare("three-mode", lengths, alpha=0.85, delta=0.1643, density=0.038, w0=1.0, realisations=realisations,
            duration=duration, seed=1, progress=True)
md, prof = c.md, c.density_profile
print(f"box {c.lengths}, N = {c.n_particles}, Kn = {c.knudsen:.3f}, xi = {c.xi:.3g}, "
      f"{c.events:.3g} events in {c.wall_seconds:.0f} s")
print(f"flow: MD/theory amplitude {c.ratio_md_perturbative:.3f} +- {c.ratio_md_perturbative_err:.3f}, "
      f"pattern correlation (noise corrected) {md['correlation_mode']:.2f}")
print(f"u_kin: MD {md['u_kin_mode']:.3g} +- {md['u_kin_mode_err']:.2g}, theory {c.u_kin_perturbative:.3g}")
print(f"T: MD {md['temperature']:.4f} +- {md['temperature_err']:.4f}, T_st {md['temperature_theory']:.4f}")
for law in ("enskog", "ideal_barometric", "perturbative"):
    d = prof[law]
    print(f"density vs {law}: rms deviation {100 * d['rms_deviation_over_mean']:.1f} % of the mean density, "
          f"densest cell MD/law {d['well_ratio_md']:.3f}" + (f", law <= 0 in {d['cells_nonpositive']} cells"
                                                             if d["cells_nonpositive"] else ""))
