#!/usr/bin/env python3
"""Wall time of the paper's baseline runs, in-process (Python start-up and imports excluded).

    python tools/bench_baseline.py [--repeat 3] [--scenario paper-IV] [--powertrain ev]

Prints the median of --repeat runs of one 120 s baseline, split into SUMO (start, stepping,
close; SUMO writes the FCD while stepping), FCD post-processing (collisions + metrics from the
written files) and the rest (net, routes, output files), then all 8 baseline runs in sequence.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
import time
from pathlib import Path

from sumo_attacks.run import runner
from sumo_attacks.run.scenario import load_scenario

ALL_RUNS = [(f"paper-{s}", pt) for s in ("I", "II", "III", "IV") for pt in ("ev", "ice")]


class _Clock:
    def __init__(self) -> None:
        self.sumo_s = 0.0
        self.post_s = 0.0


@contextlib.contextmanager
def _timed(clock: _Clock):
    """Wrap the runner's SUMO session and FCD readers with timers; restore them afterwards."""
    base_session, base_metrics, base_collisions = runner.SumoSession, runner.metrics_from_fcd, runner.read_collisions

    class TimedSession(base_session):  # type: ignore[misc, valid-type]
        def start(self, args):
            self._t0 = time.perf_counter()
            super().start(args)

        def close(self):
            super().close()
            if hasattr(self, "_t0"):
                clock.sumo_s += time.perf_counter() - self._t0
                del self._t0

    def post(fn):
        def wrapped(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                clock.post_s += time.perf_counter() - t0
        return wrapped

    runner.SumoSession = TimedSession
    runner.metrics_from_fcd = post(base_metrics)
    runner.read_collisions = post(base_collisions)
    try:
        yield clock
    finally:
        runner.SumoSession, runner.metrics_from_fcd, runner.read_collisions = base_session, base_metrics, base_collisions


def one_run(name: str, powertrain: str, out: Path) -> tuple[float, float, float]:
    """(total, sumo, post) wall seconds of one run."""
    scenario = load_scenario(name, {"fleet.powertrain": powertrain})
    clock = _Clock()
    with _timed(clock):
        t0 = time.perf_counter()
        runner.run_scenario(scenario, out)
        total = time.perf_counter() - t0
    return total, clock.sumo_s, clock.post_s


def get_options(args: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of the single baseline (median; default 3)")
    parser.add_argument("--scenario", default="paper-IV", help="scenario of the single baseline (default paper-IV)")
    parser.add_argument("--powertrain", default="ev", choices=("ev", "ice"))
    options = parser.parse_args(args)
    if options.repeat < 1:
        parser.error("--repeat: expected at least 1")
    return options


def main(options: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory(prefix="bench-") as tmp:
        root = Path(tmp)
        one_run(options.scenario, options.powertrain, root / "warm-up")  # first libsumo start loads libraries
        samples = [one_run(options.scenario, options.powertrain, root / f"single-{i}") for i in range(options.repeat)]
        total, sumo, post = sorted(samples)[len(samples) // 2]  # the median run, with its own split
        print(f"one 120 s baseline run ({options.scenario}, {options.powertrain}), median of {options.repeat}: "
              f"{total:.3f} s")
        print(f"  SUMO start+stepping+close: {sumo:.3f} s ({100 * sumo / total:.0f} %)")
        print(f"  FCD post-processing:       {post:.3f} s ({100 * post / total:.0f} %)")
        print(f"  other (net, routes, files): {total - sumo - post:.3f} s")
        t0 = time.perf_counter()
        for name, powertrain in ALL_RUNS:
            one_run(name, powertrain, root / f"{name}-{powertrain}")
        print(f"all 8 baseline runs, sequential: {time.perf_counter() - t0:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(get_options()))
