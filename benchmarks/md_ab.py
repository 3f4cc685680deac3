"""Before/after timing of two builds of the engine's `events` example, interleaved.

    cargo build --release -p grainflow-md --example events
    cp target/release/examples/events /tmp/events_after      # and a build of the old tree as /tmp/events_before
    python benchmarks/md_ab.py /tmp/events_before /tmp/events_after [--quick]

For each workload (2D N = 1e2 .. 1e6 at density 0.028 in boxes of aspect 4, W0 = 2;
3D N = 1e3 .. 1e5 at packing fraction 0.02) it runs A, B, A, B, ... and prints the
median ns/event of each and the median of the per-pair speed-ups A_time / B_time with
the pairs: on a shared machine whose speed drifts by +-30 %, only ratios of neighbouring
runs mean anything. `--before-env GRAINFLOW_MD_ISA=baseline` with one binary twice times the
baseline event loop against the x86-64-v3 one. It also checks that both builds made the same events (the event
counts are printed by the example): a build that changes the trajectories says so.
"""

import argparse
import os
import re
import statistics
import subprocess

WORKLOADS = [  # (label, example arguments after the event count, events per run, pairs)
    ("2D N = 1e2", [], 2_000_000, 12),
    ("2D N = 1e3", ["3.16227766"], 2_000_000, 8),
    ("2D N = 1e4", ["10"], 2_000_000, 6),
    ("2D N = 1e5", ["31.6227766"], 3_000_000, 6),
    ("2D N = 1e6", ["100"], 3_000_000, 3),
    ("3D N = 1e3", ["3d", "1000"], 2_000_000, 6),
    ("3D N = 1e4", ["3d", "10000"], 2_000_000, 4),
    ("3D N = 1e5", ["3d", "100000"], 2_000_000, 3),
]


def run(binary: str, events: int, args: list[str], env: dict[str, str] | None = None) -> tuple[float, str]:
    out = subprocess.run([binary, str(events), *args], capture_output=True, text=True, check=True,
                         env=None if env is None else os.environ | env).stdout
    ns = float(re.search(r"([\d.]+) ns/event", out).group(1))
    counts = re.search(r"\(collisions .*\)", out).group(0)
    return ns, counts


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--quick", action="store_true", help="a third of the pairs, no N = 1e6")
    ap.add_argument("--before-env", action="append", default=[], metavar="NAME=VALUE",
                    help="environment of the 'before' runs, e.g. GRAINFLOW_MD_ISA=baseline with the same binary twice")
    a = ap.parse_args()
    before_env = dict(item.split("=", 1) for item in a.before_env) or None
    print("| workload | before ns/event | after ns/event | speed-up (median of pairs) | pairs | same events |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, args, events, pairs in WORKLOADS:
        if a.quick:
            if "1e6" in label:
                continue
            pairs = max(2, pairs // 3)
        before, after, ratios, same = [], [], [], True
        for _ in range(pairs):
            tb, cb = run(a.before, events, args, before_env)
            ta, ca = run(a.after, events, args)
            before.append(tb)
            after.append(ta)
            ratios.append(tb / ta)
            same &= cb == ca
        print(f"| {label} | {statistics.median(before):.0f} | {statistics.median(after):.0f} | "
              f"{statistics.median(ratios):.2f} | {' '.join(f'{r:.2f}' for r in ratios)} | {'yes' if same else 'no'} |",
              flush=True)


if __name__ == "__main__":
    main()
