"""The package's layers by role (issue 34), checked on the import graph of `import_graph`.

    utilities    errors, validation, io, grids, potentials, boundaries, asymptotics (and the package root)
    theory       grainflow.theory.*, grainflow.hydro.* (and the face grainflow.kinetics)
    md           grainflow.md.*
    estimators   grainflow.estimators.*: the flow estimators (MD data or theory fields alike)
    experiments  grainflow.experiments.* (and the faces grainflow.compare, grainflow.phoresis_md)
    reproduce    grainflow.reproduce.*: figures, plots, the report
    cli          grainflow.cli.*

Each layer may import only the layers listed for it in ALLOWED: theory and md never import
each other; only experiments, reproduce and cli import both.
`python tests/layers.py` prints every import that breaks the rule.
"""

from __future__ import annotations

import sys

from import_graph import graph

UTILITIES = {"grainflow", "grainflow.errors", "grainflow.validation", "grainflow.io", "grainflow.grids",
             "grainflow.potentials", "grainflow.asymptotics", "grainflow.boundaries"}
FACES = {"grainflow.__main__": "cli", "grainflow.kinetics": "theory", "grainflow.compare": "experiments",
         "grainflow.phoresis_md": "experiments"}
PREFIXES = (("grainflow.theory", "theory"), ("grainflow.hydro", "theory"), ("grainflow.md", "md"),
            ("grainflow.estimators", "estimators"), ("grainflow.experiments", "experiments"),
            ("grainflow.reproduce", "reproduce"), ("grainflow.cli", "cli"))
ALLOWED = {
    "utilities": {"utilities"},
    "theory": {"utilities", "theory"},
    "md": {"utilities", "md"},
    "estimators": {"utilities", "md", "estimators"},
    "experiments": {"utilities", "theory", "md", "estimators", "experiments"},
    "reproduce": {"utilities", "theory", "md", "estimators", "experiments", "reproduce"},
    "cli": {"utilities", "theory", "md", "estimators", "experiments", "reproduce", "cli"},
}


def layer(module: str) -> str:
    """The role of a module of python/grainflow (KeyError for a module of no role)."""
    if module in UTILITIES:
        return "utilities"
    if module in FACES:
        return FACES[module]
    for prefix, role in PREFIXES:
        if module == prefix or module.startswith(prefix + "."):
            return role
    raise KeyError(f"{module} has no layer: add it to tests/layers.py")


def violations(edges: dict[str, set[str]] | None = None) -> list[tuple[str, str]]:
    """(importer, imported) pairs whose layers the rule does not allow."""
    edges = graph() if edges is None else edges
    return sorted((a, b) for a, targets in edges.items() for b in targets if layer(b) not in ALLOWED[layer(a)])


if __name__ == "__main__":
    edges = graph()
    found = violations(edges)
    for a, b in found:
        print(f"{a} ({layer(a)}) imports {b} ({layer(b)})")
    by_layer: dict[str, int] = {}
    for m in edges:
        by_layer[layer(m)] = by_layer.get(layer(m), 0) + 1
    print(", ".join(f"{k} {v}" for k, v in sorted(by_layer.items())), f"modules; {len(found)} imports break the rule")
    sys.exit(1 if found else 0)
