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
    assert "grainflow.md.relaxation" in edges["grainflow.compare3d"]
    assert "grainflow.compare" not in edges["grainflow.compare3d"]


def test_measure_relaxation_lives_in_md_relaxation():
    from grainflow import compare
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
