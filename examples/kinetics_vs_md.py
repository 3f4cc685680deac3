"""Report: the homogeneous driven gas simulated (MD) against the Delta-model kinetic theory.

    .venv/bin/python examples/kinetics_vs_md.py          # 4 seeds x 5e4 time units, ~10 s
"""

from grainflow.experiments.homogeneous import homogeneous_comparison

r = homogeneous_comparison()
print(f"area fraction {r['area_fraction']:.4f}, {r['seeds']} seeds")
print(f"T   MD {r['T_md']:.5f} +- {r['T_md_err']:.5f}   theory (Sonine) {r['T_theory']:.5f}   "
      f"theory with the MD a2 {r['T_theory_with_md_a2']:.5f}")
print(f"a2  MD {r['a2_md']:.4f} +- {r['a2_md_err']:.4f}   first Sonine {r['a2_theory']:.4f}   "
      f"(Sonine / MD = {r['a2_theory'] / r['a2_md']:.3f})")
print(f"collision frequency MD {r['collision_frequency_md']:.5f} +- {r['collision_frequency_md_err']:.5f}   "
      f"Boltzmann {r['collision_frequency_boltzmann']:.5f}   Enskog {r['collision_frequency_enskog']:.5f} "
      f"(chi = {r['enskog_chi']:.4f})")
