"""The experiments: MD against theory, each joining `grainflow.theory` (and `hydro`) with
`grainflow.md` through `grainflow.estimators`. The only layer (with `reproduce` and the CLI)
that imports both sides.

    homogeneous     the W = 0 driven gas against the kinetic theory; Re, Ma, Kn
    convection      `compare`: MD against the O(W^2) theory and the nonlinear hydrodynamics
    knudsen         compare over growing boxes, the Kn -> 0 extrapolation (Fig. K)
    response        the gas's own response to W measured in MD
    phoresis        a held intruder sourcing W: measured, and predicted for MD's box
"""
