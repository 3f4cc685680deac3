"""How the cost per event grows with N, for grainflow and for the C peer, interleaved.

    .venv/bin/python benchmarks/peer_scaling.py [--pairs 3] [--max-n 1e5] [--events 2e6]

Issue 14 asks for ns/event at N = 1e5 within 1.5x of N = 1e2. This measures the same growth
for the plain C EDMD of the same model and algorithm family in `../shared/bench/edmd-peer/`
(built as its `compare` builds it, `gcc -O3 -march=native`), on the same workloads: density
0.028, Lx = 4 Ly, unit cells, W0 = 2, alpha 0.85, Delta 0.1643 (the boxes of
`md_events.py`). Each pair runs the peer, then `grainflow md run` (the CLI path that
`compare` times), with the same seed, after the same short equilibration, for a run window of
about `--events` events and for an empty one (1e-6 time units). The cost per event is the
difference of the two windows' wall times over the difference of their event counts, for both
codes alike: the peer's window also writes its per-cell fields and final state to disk (1.4 GB
at N = 1e6, a fixed cost per run that would otherwise count as event cost); ours has no such
cost, and the empty window measures ~0 for it. Printed per N: the
median ns/event of each, the median of the per-pair ratios grainflow/peer (events per
second), each code's cost relative to its own N = 1e2, and the collision share of both
event mixes (the two should be alike: same model, same workload).
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PEER = REPO.parent / "shared" / "bench" / "edmd-peer" / "edmd.c"
EMPTY_WINDOW = 1e-6  # time units: a run window of a few events, for the fixed costs of a window
EVENTS_PER_DISK_TIME = 1.7  # events per disk per unit time in these gases (measured: 1.65 - 1.8)


def boxes(min_n: float, max_n: float) -> list[tuple[int, int, int]]:
    out = []
    for scale in (1.0, 10**0.5, 10.0, 10**1.5, 100.0):
        lx, ly = round(120 * scale), round(30 * scale)
        n = round(100 / 3600 * lx * ly)
        if 0.99 * min_n <= n <= 1.01 * max_n:
            out.append((n, lx, ly))
    return out


def peer_run(binary: Path, tmp: Path, n: int, lx: int, ly: int, t_eq: float, t_run: float, seed: int):
    """(wall seconds of the run window, events in it, collision share)."""
    out = subprocess.run([str(binary), str(n), str(lx), str(ly), "0.85", "0.1643", "2", f"{t_eq:g}", f"{t_run:g}",
                          str(seed), str(tmp / "peer"), "1"], capture_output=True, text=True, check=True).stdout
    lines = dict(line.split(maxsplit=1) for line in out.splitlines() if len(line.split(maxsplit=1)) == 2)
    events = float(lines["run_events"])
    return float(lines["run_wall_s"]), events, float(lines["run_collisions"]) / max(events, 1.0)


def our_run(cli: Path, tmp: Path, n: int, lx: int, ly: int, t_eq: float, t_run: float, seed: int):
    """(wall seconds of the run window, events in it, collision share, event loop)."""
    toml = tmp / "run.toml"
    toml.write_text(f'n_particles = {n}\nlengths = [{lx}.0, {ly}.0]\nalpha = 0.85\ndelta = 0.1643\n'
                    f'potential = "two-mode"\nw0 = 2.0\n')
    out = subprocess.run([str(cli), "md", "run", str(toml), "--duration", f"{t_run:g}", "--equilibrate", f"{t_eq:g}",
                          "--seed", str(seed), "--json"], capture_output=True, text=True, check=True).stdout
    result = json.loads(out)
    # the counts cover the equilibration too: the mix is a check of likeness, not a measurement
    counts = result["events"]
    wall = float(result["wall_seconds"])
    return (wall, float(result["events_per_second"] or 0.0) * wall, counts["collisions"] / sum(counts.values()),
            result["engine_isa"])


def ns_per_event(short: tuple, long: tuple) -> float:
    """Wall time per event from two windows of one start: fixed costs of a run cancel."""
    return 1e9 * (long[0] - short[0]) / (long[1] - short[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--min-n", type=float, default=1e2)
    ap.add_argument("--max-n", type=float, default=1e5, help="1e6 needs ~8 GB (both codes' state, our fields)")
    ap.add_argument("--events", type=float, default=2e6, help="events per run window (about)")
    ap.add_argument("--peer-source", type=Path, default=PEER)
    ap.add_argument("--grainflow", type=Path, default=REPO / ".venv" / "bin" / "grainflow")
    a = ap.parse_args()
    for path, what in ((a.peer_source, "--peer-source"), (a.grainflow, "--grainflow")):
        if not path.exists():
            sys.exit(f"{what} {str(path)!r} does not exist")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        binary = tmp / "edmd"
        subprocess.run(["gcc", "-O3", "-march=native", "-o", str(binary), str(a.peer_source), "-lm"], check=True)
        print("| N | box | peer ns/event | grainflow ns/event | grainflow/peer (median of pairs) | pairs | "
              "peer cost / its smallest N | grainflow cost / its smallest N | collisions peer, grainflow |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        first = None
        isa = None
        for n, lx, ly in boxes(a.min_n, a.max_n):
            t_run = a.events / (EVENTS_PER_DISK_TIME * n)
            t_eq = max(0.5 * t_run, 2.0)
            peer, ours, ratios, mix_p, mix_o = [], [], [], [], []
            for seed in range(1, a.pairs + 1):
                ps = peer_run(binary, tmp, n, lx, ly, t_eq, EMPTY_WINDOW, seed)
                os_ = our_run(a.grainflow, tmp, n, lx, ly, t_eq, EMPTY_WINDOW, seed)
                pl = peer_run(binary, tmp, n, lx, ly, t_eq, t_run, seed)
                ol = our_run(a.grainflow, tmp, n, lx, ly, t_eq, t_run, seed)
                isa = ol[3]
                peer.append(ns_per_event(ps, pl))
                ours.append(ns_per_event(os_, ol))
                ratios.append(peer[-1] / ours[-1])
                mix_p.append(pl[2])
                mix_o.append(ol[2])
            p, o = statistics.median(peer), statistics.median(ours)
            first = first or (p, o)
            print(f"| {n} | {lx} x {ly} | {p:.0f} | {o:.0f} | {statistics.median(ratios):.2f} | "
                  f"{' '.join(f'{r:.2f}' for r in ratios)} | {p / first[0]:.1f} | {o / first[1]:.1f} | "
                  f"{100 * statistics.median(mix_p):.1f} %, {100 * statistics.median(mix_o):.1f} % |", flush=True)
        print(f"(grainflow's event loop: {isa}; peer's fixed window cost subtracted: see the docstring)")


if __name__ == "__main__":
    main()
