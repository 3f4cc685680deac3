"""Issue 29: no import cycles in python/grainflow (in-function imports included), the CLI
holds no physics of its own, and measure_relaxation lives in md/relaxation.py."""

from __future__ import annotations

import ast

from import_graph import PACKAGE, cycles, graph


def test_no_import_cycles():
    found = cycles(graph())
    assert found == [], "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_the_check_finds_a_cycle():
    # the detector itself: a two-module cycle and a three-module one are both reported
    edges = {"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"e"}, "e": {"c"}, "f": set()}
    assert cycles(edges) == [["a", "b"], ["c", "d", "e"]]


def test_a_package_importing_its_submodule_is_not_a_cycle():
    assert cycles({"p": {"p.x"}, "p.x": {"p"}}) == []


def test_graph_sees_in_function_imports():
    edges = graph()
    # md.ensemble's BackgroundTask is imported inside _HydroJob only
    assert "grainflow.md.ensemble" in edges["grainflow.experiments.convection"]
    assert "grainflow.compare" not in edges["grainflow.experiments.convection"]  # a home never imports its face


def test_measure_relaxation_lives_in_md_relaxation():
    from grainflow.experiments import convection as compare
    from grainflow.md import relaxation

    assert relaxation.measure_relaxation.__module__ == "grainflow.md.relaxation"
    assert compare.measure_relaxation is relaxation.measure_relaxation


def test_cli_periodic_scan_calls_the_library():
    # the CLI parses and prints: the scan's slopes and maximum come from theory.periodic
    tree = ast.parse((PACKAGE / "cli" / "periodic.py").read_text())
    scan = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == "periodic_scan")
    names = {n.id for n in ast.walk(scan) if isinstance(n, ast.Name)}
    assert "analysed_xi_scan" in names
    assert not names & {"end_slopes", "refined_maximum", "two_mode_ukin"}


def test_layers_by_role():
    # theory and md never import each other; only experiments, reproduce and cli import both
    from layers import violations

    found = violations()
    assert found == [], "imports across layers: " + "; ".join(f"{a} -> {b}" for a, b in found)


def test_the_layer_check_finds_a_violation():
    from layers import violations

    assert violations({"grainflow.theory.periodic": {"grainflow.md.simulation"},
                       "grainflow.md.ensemble": {"grainflow.kinetics"},
                       "grainflow.experiments.convection": {"grainflow.md", "grainflow.theory.periodic"}}) == [
        ("grainflow.md.ensemble", "grainflow.kinetics"), ("grainflow.theory.periodic", "grainflow.md.simulation")]


def test_every_module_has_a_layer():
    from layers import layer

    for module in graph():
        layer(module)


def test_the_tests_mirror_the_package():
    # tests/<package>/test_<module...>.py: each folder of tests is a package of grainflow
    root = PACKAGE.parents[1] / "tests"
    folders = {p.name for p in root.iterdir() if p.is_dir() and p.name not in ("data", "__pycache__")}
    assert folders and all((PACKAGE / f).is_dir() for f in folders), folders
