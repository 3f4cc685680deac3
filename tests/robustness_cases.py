"""Bad and edge inputs across the CLI, as a new user would try them (issue: robustness).

Each case is (name, argv, expected) with expected "error" (exit status 2 and a one-line
message, no traceback) or "ok" (exit status 0, valid output). `{d}` in an argument is
the folder of fixture files made by `make_fixtures`. `classify` runs one case in-process
with a time limit and says which of clear error / ok / traceback / silent / hang it was.
"""

from __future__ import annotations

import json
import math
import signal
from pathlib import Path

import numpy as np

P = ["periodic", "--lx", "40", "--ly", "20", "--nx", "16", "--ny", "8", "--xi", "3"]
K = ["kinetics", "--alpha", "0.85", "--delta", "0.1643", "--density", "0.028"]
MD = ["md", "run", "{d}/run.toml", "--duration", "5", "--equilibrate", "1"]

CASES: list[tuple[str, list[str], str]] = [
    # output paths: a file in the way, a missing folder is created, bad extensions
    ("periodic --out under a file", [*P, "--out", "{d}/afile/o.nc"], "error"),
    ("periodic --out is a folder", [*P, "--out", "{d}/adir"], "error"),
    ("periodic --out wrong extension", [*P, "--out", "{d}/o.txt"], "error"),
    ("periodic --out in a new folder", [*P, "--out", "{d}/new/o.nc"], "ok"),
    ("periodic --plot p.txt", [*P, "--plot", "{d}/p.txt"], "error"),
    ("periodic --plot under a file", [*P, "--plot", "{d}/afile/p.png"], "error"),
    ("periodic --plot is a folder", [*P, "--plot", "{d}/adir"], "error"),
    ("md run --checkpoint under a file", [*MD, "--checkpoint", "{d}/afile/c.ckpt"], "error"),
    ("md run --checkpoint is a folder", [*MD, "--checkpoint", "{d}/adir"], "error"),
    ("md run --out under a file", [*MD, "--out", "{d}/afile/o.nc"], "error"),
    ("md ensemble --store under a file", ["md", "ensemble", "{d}/run.toml", "--store", "{d}/afile/s",
                                          "--realisations", "2", "--duration", "2", "--equilibrate", "0"], "error"),
    ("md ensemble --store is a file", ["md", "ensemble", "{d}/run.toml", "--store", "{d}/afile",
                                       "--realisations", "2", "--duration", "2", "--equilibrate", "0"], "error"),
    ("demo --out under a file", ["demo", "--out", "{d}/afile/res"], "error"),
    ("demo --out is a file", ["demo", "--out", "{d}/afile"], "error"),
    ("kinetics --plot under a file", [*K, "--alpha-scan", "0.5:0.9:3", "--plot", "{d}/afile/k.png"], "error"),
    ("hydro --out under a file", ["hydro", "--nx", "16", "--ny", "8", "--w0", "0.2", "--out", "{d}/afile/h.nc"],
     "error"),
    ("compare --out is a file", ["compare", "--lx", "20", "--ly", "10", "--n-particles", "20", "--w0", "1",
                                 "--realisations", "3", "--duration", "5", "--equilibrate", "1", "--out",
                                 "{d}/afile"], "error"),
    # potential files
    ("potential file of strings", ["periodic", "--potential-file", "{d}/str.npy", "--lx", "4", "--ly", "4",
                                   "--xi", "1"], "error"),
    ("quiescent --bounded on a 1x1 array", ["quiescent", "--potential-file", "{d}/one.npy", "--lx", "1",
                                            "--ly", "1", "--bounded"], "error"),
    ("potential file missing", ["periodic", "--potential-file", "{d}/missing.npy", "--lx", "4", "--ly", "4"],
     "error"),
    ("periodic scan with a missing potential file", ["periodic", "scan", "--param", "xi", "--min", "1", "--max",
                                                     "10", "--points", "3", "--potential-file",
                                                     "{d}/missing.npy", "--lx", "40", "--ly", "20"], "error"),
    ("NetCDF potential with contradicting --lx --ly", ["periodic", "--potential-file", "{d}/W.nc", "--lx", "50",
                                                       "--ly", "20", "--xi", "1"], "error"),
    ("NetCDF potential with its own lengths", ["periodic", "--potential-file", "{d}/W.nc", "--xi", "1"], "ok"),
    ("npy potential without lengths", ["periodic", "--potential-file", "{d}/W.npy", "--xi", "1"], "error"),
    ("potential file is a folder", ["periodic", "--potential-file", "{d}/adir", "--lx", "4", "--ly", "4"],
     "error"),
    # md run: TOML problems and values
    ("md run: lengths is a number", ["md", "run", "{d}/bad_len.toml", "--duration", "1"], "error"),
    ("md run: a directory as TOML", ["md", "run", "{d}/adir", "--duration", "1"], "error"),
    ("md run: a box larger than the machine", ["md", "run", "{d}/huge.toml", "--duration", "1"], "error"),
    ("md run: a missing TOML", ["md", "run", "{d}/missing.toml", "--duration", "1"], "error"),
    ("md run: unknown TOML key", ["md", "run", "{d}/bad_key.toml", "--duration", "1"], "error"),
    ("md run: broken TOML", ["md", "run", "{d}/bad_syntax.toml", "--duration", "1"], "error"),
    ("md run --equilibrate -5", ["md", "run", "{d}/run.toml", "--duration", "1", "--equilibrate", "-5"], "error"),
    ("md run --equilibrate nan", ["md", "run", "{d}/run.toml", "--duration", "1", "--equilibrate", "nan"],
     "error"),
    ("md run --duration 0", ["md", "run", "{d}/run.toml", "--duration", "0"], "error"),
    ("md run --duration -1", ["md", "run", "{d}/run.toml", "--duration", "-1"], "error"),
    ("md run --duration inf", ["md", "run", "{d}/run.toml", "--duration", "inf"], "error"),
    ("md run --checkpoint-every -1", [*MD, "--checkpoint", "{d}/c1.ckpt", "--checkpoint-every", "-1"], "error"),
    ("md run --checkpoint-every nan", [*MD, "--checkpoint", "{d}/c2.ckpt", "--checkpoint-every", "nan"], "error"),
    ("md run --seed -1", [*MD, "--seed", "-1"], "error"),
    ("md run --resume without checkpoint", [*MD, "--resume"], "error"),
    ("md run --resume of a garbage file", [*MD, "--resume", "--checkpoint", "{d}/afile"], "error"),
    ("md run ok", [*MD, "--json"], "ok"),
    ("md ensemble --workers 0", ["md", "ensemble", "{d}/run.toml", "--store", "{d}/s0", "--realisations", "2",
                                 "--duration", "2", "--equilibrate", "0", "--workers", "0"], "error"),
    ("md ensemble --realisations 0", ["md", "ensemble", "{d}/run.toml", "--store", "{d}/s1", "--realisations",
                                      "0", "--duration", "2"], "error"),
    ("md ensemble --equilibrate -1", ["md", "ensemble", "{d}/run.toml", "--store", "{d}/s2", "--realisations",
                                      "2", "--duration", "2", "--equilibrate", "-1"], "error"),
    # kinetics
    ("kinetics --out without --alpha-scan", [*K, "--out", "{d}/k.nc"], "error"),
    ("kinetics --plot without --alpha-scan", [*K, "--plot", "{d}/k.png"], "error"),
    ("kinetics --alpha 0", ["kinetics", "--alpha", "0", "--delta", "0.1", "--density", "0.028"], "error"),
    ("kinetics --alpha 1.5", ["kinetics", "--alpha", "1.5", "--delta", "0.1", "--density", "0.028"], "error"),
    ("kinetics --density -1", ["kinetics", "--alpha", "0.8", "--delta", "0.1", "--density", "-1"], "error"),
    ("kinetics --alpha nan", ["kinetics", "--alpha", "nan", "--delta", "0.1", "--density", "0.028"], "error"),
    ("kinetics --alpha-scan 0.9:0.5:3 (decreasing)", [*K, "--alpha-scan", "0.9:0.5:3"], "ok"),
    ("kinetics --alpha-scan 0.5:0.9:0", [*K, "--alpha-scan", "0.5:0.9:0"], "error"),
    ("kinetics --alpha-scan 0.5:0.9:2.5", [*K, "--alpha-scan", "0.5:0.9:2.5"], "error"),
    ("kinetics --alpha-scan a:b:c", [*K, "--alpha-scan", "a:b:c"], "error"),
    ("kinetics --alpha-scan 0.5:0.9", [*K, "--alpha-scan", "0.5:0.9"], "error"),
    ("kinetics --alpha-scan 0:0.9:3 (alpha 0 inside)", [*K, "--alpha-scan", "0:0.9:3"], "error"),
    # periodic values
    ("periodic --nx 0", ["periodic", "--lx", "40", "--ly", "20", "--nx", "0", "--ny", "8"], "error"),
    ("periodic --nx -4", ["periodic", "--lx", "40", "--ly", "20", "--nx", "-4", "--ny", "8"], "error"),
    ("periodic --lx 0", ["periodic", "--lx", "0", "--ly", "20"], "error"),
    ("periodic --lx nan", ["periodic", "--lx", "nan", "--ly", "20"], "error"),
    ("periodic --xi -1", [*P[:-2], "--xi", "-1"], "error"),
    ("periodic --xi inf", [*P[:-2], "--xi", "inf"], "error"),
    ("periodic --w0 nan", [*P, "--w0", "nan"], "error"),
    ("periodic only --lx", ["periodic", "--lx", "40"], "error"),
    ("periodic scan --points 1", ["periodic", "scan", "--param", "xi", "--min", "1", "--max", "10", "--points",
                                  "1"], "error"),
    ("periodic scan --min > --max", ["periodic", "scan", "--param", "xi", "--min", "10", "--max", "1",
                                     "--points", "3"], "error"),
    ("periodic scan --min 0 (log scan)", ["periodic", "scan", "--param", "xi", "--min", "0", "--max", "1",
                                          "--points", "3"], "error"),
    ("periodic ok", [*P, "--json"], "ok"),
    # phoresis
    ("phoresis janus --xi 1e-8", ["phoresis", "janus", "--xi", "1e-8", "--json"], "error"),
    ("phoresis janus --xi 1e-6", ["phoresis", "janus", "--xi", "1e-6", "--json"], "error"),
    ("phoresis janus --xi 0", ["phoresis", "janus", "--xi", "0"], "error"),
    ("phoresis janus --xi 1e9 (the 1/xi^2 tail, resolved)", ["phoresis", "janus", "--xi", "1e9", "--json"], "ok"),
    ("phoresis janus ok", ["phoresis", "janus", "--xi", "0.85", "--json"], "ok"),
    ("phoresis velocities: user W raises", ["phoresis", "velocities", "--potential-file", "{d}/pot_raise.py:W",
                                            "--xi", "1"], "error"),
    ("phoresis velocities: user W NaN", ["phoresis", "velocities", "--potential-file", "{d}/pot_nan.py:W",
                                         "--xi", "1"], "error"),
    ("phoresis velocities: missing function", ["phoresis", "velocities", "--potential-file",
                                               "{d}/pot_raise.py:nothere", "--xi", "1"], "error"),
    ("phoresis velocities: no :FUNC", ["phoresis", "velocities", "--potential-file", "{d}/pot_raise.py",
                                       "--xi", "1"], "error"),
    ("phoresis velocities: missing file", ["phoresis", "velocities", "--potential-file", "{d}/nope.py:W",
                                           "--xi", "1"], "error"),
    ("phoresis scan --points 0", ["phoresis", "scan", "--example", "janus", "--points", "0"], "error"),
    # hydro
    ("hydro --nx 3", ["hydro", "--nx", "3", "--ny", "8"], "error"),
    ("hydro --density 0", ["hydro", "--nx", "16", "--ny", "8", "--density", "0"], "error"),
    ("hydro --w0 5 on 16 x 8 (beyond reach)", ["hydro", "--nx", "16", "--ny", "8", "--w0", "5", "--time-budget",
                                               "15"], "error"),
    ("hydro --time-budget 0", ["hydro", "--nx", "16", "--ny", "8", "--time-budget", "0"], "error"),
    ("md run: inelastic collapse (alpha 0.5, Delta 0, W0 2)", ["md", "run", "{d}/collapse.toml", "--duration",
                                                                "1e5", "--equilibrate", "0"], "error"),
    ("hydro scan --w0 bad range", ["hydro", "scan", "--w0", "2:0.05"], "error"),
    # compare
    ("compare --workers 0", ["compare", "--lx", "20", "--ly", "10", "--n-particles", "20", "--workers", "0"],
     "error"),
    ("compare --realisations 2", ["compare", "--lx", "20", "--ly", "10", "--n-particles", "20",
                                  "--realisations", "2"], "error"),
    ("compare --lx 20.5", ["compare", "--lx", "20.5", "--ly", "10", "--n-particles", "20"], "error"),
    ("compare --duration -1", ["compare", "--lx", "20", "--ly", "10", "--n-particles", "20", "--duration", "-1"],
     "error"),
    ("compare --equilibrate -1", ["compare", "--lx", "20", "--ly", "10", "--n-particles", "20", "--equilibrate",
                                  "-1"], "error"),
    # issue 28's CLI cases
    ("md run: TOML w0 = true", ["md", "run", "{d}/w0_bool.toml", "--duration", "5", "--equilibrate", "1"], "error"),
    ("md run: TOML n_particles = 20.5", ["md", "run", "{d}/n_float.toml", "--duration", "5", "--equilibrate",
                                         "1"], "error"),
    ("md run --seed 2^64", [*MD, "--seed", str(2**64)], "error"),
    ("md run --seed 2^64 - 1", [*MD, "--seed", str(2**64 - 1)], "ok"),
    ("md run --out /proc/r.nc", [*MD, "--out", "/proc/r.nc"], "error"),
    ("phoresis velocities: a potential that calls sys.exit(0)", ["phoresis", "velocities", "--potential-file",
                                                                 "{d}/pot_exit.py:W", "--xi", "1"], "error"),
    ("phoresis velocities --lmax 100000", ["phoresis", "velocities", "--potential-file", "{d}/pot_ok.py:W",
                                                                "--lmax", "100000", "--xi", "1"], "error"),
    ("phoresis velocities --lmax 300", ["phoresis", "velocities", "--potential-file", "{d}/pot_ok.py:W",
                                                             "--lmax", "300", "--xi", "1"], "error"),
    ("hydro --checkpoint of a damaged file", ["hydro", "--nx", "16", "--ny", "8", "--w0", "0.2", "--checkpoint",
                                              "{d}/damaged.npz"], "error"),
    ("hydro --w0 50 on 8 x 8", ["hydro", "--nx", "8", "--ny", "8", "--w0", "50"], "error"),
    # reproduce
    ("reproduce --out is a file", ["reproduce", "fig1", "--preset", "quick", "--out", "{d}/afile"], "error"),
]


def make_fixtures(d: Path) -> Path:
    """The files the cases refer to, in folder d."""
    import xarray as xr

    d.mkdir(parents=True, exist_ok=True)
    (d / "afile").write_text("not a folder, not a checkpoint\n")
    (d / "adir").mkdir(exist_ok=True)
    np.save(d / "str.npy", np.array([["a", "b"], ["c", "d"]]))
    np.save(d / "one.npy", np.zeros((1, 1)))
    np.save(d / "W.npy", np.random.default_rng(0).standard_normal((16, 8)))
    x, y = np.arange(16) * 2.5, np.arange(8) * 2.5
    W = np.cos(2 * np.pi * x / 40)[:, None] + np.cos(2 * np.pi * y / 20)[None, :]
    xr.Dataset({"W": (("x", "y"), W)}, coords={"x": x, "y": y}).to_netcdf(d / "W.nc")
    (d / "run.toml").write_text("n_particles = 20\nlengths = [20.0, 10.0]\nw0 = 1.0\n")
    (d / "collapse.toml").write_text("n_particles = 100\nlengths = [120.0, 30.0]\nalpha = 0.5\ndelta = 0.0\n"
                                     "w0 = 2.0\n")
    (d / "bad_len.toml").write_text("n_particles = 20\nlengths = 120.0\n")
    (d / "huge.toml").write_text('n_particles = 100\nlengths = [100000.0, 20000.0]\npotential = "none"\nw0 = 0.0\n')
    (d / "bad_key.toml").write_text("n_particles = 20\nlengths = [20.0, 10.0]\nfoo = 1\n")
    (d / "bad_syntax.toml").write_text("n_particles = \n")
    (d / "pot_raise.py").write_text("def W(r, t, p):\n    raise RuntimeError('boom')\n")
    (d / "w0_bool.toml").write_text("n_particles = 20\nlengths = [20.0, 10.0]\nw0 = true\n")
    (d / "n_float.toml").write_text("n_particles = 20.5\nlengths = [20.0, 10.0]\nw0 = 1.0\n")
    (d / "pot_ok.py").write_text("import numpy as np\n\ndef W(r, t, p):\n    return np.exp(-r) * (1 + np.cos(t))\n")
    (d / "pot_exit.py").write_text("import sys\n\ndef W(r, t, p):\n    sys.exit(0)\n")
    (d / "damaged.npz").write_bytes(b"PK\x03\x04 not really a zip")
    (d / "pot_nan.py").write_text("import numpy as np\n\ndef W(r, t, p):\n    return np.nan * r\n")
    return d


class _Timeout(Exception):
    pass


def classify(argv: list[str], d: Path, timeout: float = 60.0) -> tuple[str, str]:
    """('error' | 'ok' | 'traceback' | 'silent' | 'hang', output) of one CLI call."""
    from typer.testing import CliRunner

    from grainflow.cli import app

    args = [a.replace("{d}", str(d)) for a in argv]

    def alarm(signum, frame):
        raise _Timeout

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        result = CliRunner().invoke(app, args)
    except _Timeout:
        return "hang", ""
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    out = result.output
    if isinstance(result.exception, _Timeout):
        return "hang", out
    if result.exit_code == 2 and (result.exception is None or isinstance(result.exception, SystemExit)):
        return "error", out
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        return "traceback", f"{type(result.exception).__name__}: {result.exception}"
    if result.exit_code == 0:
        if "--json" in args:
            try:
                json.loads(result.stdout, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
            except ValueError:
                return "silent", "non-standard JSON: " + result.stdout[:200]
            if any(isinstance(v, float) and not math.isfinite(v) for v in _numbers(json.loads(result.stdout))):
                return "silent", "a non-finite number with exit status 0"
        return "ok", out
    return "traceback", out


def _numbers(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _numbers(v)
    elif isinstance(obj, float):
        yield obj


if __name__ == "__main__":  # the count table: clear error / ok / traceback / silent / hang
    import collections
    import sys
    import tempfile

    folder = make_fixtures(Path(tempfile.mkdtemp()))
    table, wrong = collections.Counter(), []
    for name, argv, expected in CASES:
        got, out = classify(argv, folder)
        table[got] += 1
        if got != expected:
            wrong.append(f"  {name}: expected {expected}, got {got}: {out.strip()[-200:]}")
    print(f"{len(CASES)} cases: " + ", ".join(f"{k} {v}" for k, v in sorted(table.items())))
    print("\n".join(wrong))
    sys.exit(1 if wrong else 0)
