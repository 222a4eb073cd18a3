#!/usr/bin/env python3
"""What running each `sumo-attacks run` in a child process costs (sumo_attacks/run/isolation.py).

    python tools/bench_isolation.py [--pairs 10] [--scenario paper-IV] [--attack none]

Paired timing of the whole command, Python start-up included: each pair runs `sumo-attacks run`
as it is (the run in a child process) and the same command with the run in the CLI's own
process, in alternating order, into fresh folders. Prints the median wall time of each, the
median of the per-pair ratios and the overhead in per cent.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

IN_PROCESS = (
    "import sys; import sumo_attacks.run.isolation as i, sumo_attacks.run.runner as r; i.run_isolated = r.run; "
    "from sumo_attacks.cli import main; sys.exit(main(sys.argv[1:]))"
)


def _timed(argv: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    return time.perf_counter() - started


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=10)
    parser.add_argument("--scenario", default="paper-IV")
    parser.add_argument("--attack", default="none")
    args = parser.parse_args(argv)
    run = ["run", args.scenario, "--attack", args.attack]
    isolated, inline, ratios = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.pairs):
            a = [sys.executable, "-m", "sumo_attacks", *run, "--out", str(Path(tmp) / f"iso{i}")]
            b = [sys.executable, "-c", IN_PROCESS, *run, "--out", str(Path(tmp) / f"in{i}")]
            if i % 2:
                t_in, t_iso = _timed(b), _timed(a)
            else:
                t_iso, t_in = _timed(a), _timed(b)
            isolated.append(t_iso)
            inline.append(t_in)
            ratios.append(t_iso / t_in)
    ratio = statistics.median(ratios)
    print(f"{args.pairs} pairs of `sumo-attacks {' '.join(run)}`:")
    print(f"  run in a child process  median {statistics.median(isolated):.3f} s")
    print(f"  run in the CLI process  median {statistics.median(inline):.3f} s")
    print(f"  median ratio {ratio:.4f} (overhead {100 * (ratio - 1):+.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
