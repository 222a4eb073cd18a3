#!/usr/bin/env python3
"""Step one of porting over several seeds: the commanded truth against plain SUMO on your network.

    python tools/truth_control.py --sumocfg my.sumocfg [--seeds 1-20] [--window 0:900]
        [--targets fraction:0.3] [--noise] [--workers 2] [--folder DIR] [-- SUMO_OPTIONS...]

For every seed it runs `sumo-attacks run --sumocfg` twice: plain SUMO (`--attack none`) and the
commanded truth (`--attack truth --command-truth`: the same vehicles taken over in every step of
the window, fed their true perception), and prints the targeted vehicles' V_avg during the window
(metrics.csv, `targeted,during`), the truth's deviation from plain SUMO and both runs' collisions;
then the deviations' mean, median, how many are below zero (with the two-sided sign-test p-value
of that count) and their mean absolute value. One seed says little where SUMO's randomness
(dawdling, speedFactor draws, insertion) moves the traffic by more than the command path does: a
deviation that is a bias keeps its sign over the seeds.

--noise adds plain SUMO's own spread beside it: plain SUMO again, the same targeted vehicles
(`--targets ids:...` from the plain run's run.json), at the SUMO seed + 1000. That draws every
random number anew (speedFactors too), so it bounds from above what randomness alone moves.

The runs go to --folder (default: a temporary folder, removed at the end). No test depends on
these numbers (docs/porting.md quotes them, with the networks).
"""

from __future__ import annotations

import argparse
import math
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from sumo_attacks.reports.run_folder import RunFolder, number


def seed_list(text: str) -> list[int]:
    """'1-20' or '1,2,7' or '3-5,9' -> the seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        first, _, last = part.strip().partition("-")
        try:
            lo = int(first)
            hi = int(last) if last else lo
        except ValueError:
            raise argparse.ArgumentTypeError(f"--seeds: expected N, N-M or a comma list of them, got {text!r}") from None
        if hi < lo:
            raise argparse.ArgumentTypeError(f"--seeds: {part!r} runs backwards")
        seeds.extend(range(lo, hi + 1))
    return seeds


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")  # one line, no usage
        raise SystemExit(2)


def sumocfg_parser(description: str) -> argparse.ArgumentParser:
    """A parser with --sumocfg; `parse_sumocfg_options` adds the SUMO options after -- and checks."""
    p = _Parser(description=description)
    p.add_argument("--sumocfg", type=Path, required=True)
    return p


def parse_sumocfg_options(p: argparse.ArgumentParser, args, at_least_one: str) -> argparse.Namespace:
    """p's options, the SUMO options after -- as o.sumo_options; a missing --sumocfg or an option
    `at_least_one` below 1 is one line and exit 2."""
    p.add_argument("sumo_options", nargs=argparse.REMAINDER, help="after --: options passed on to SUMO")
    o = p.parse_args(args)
    if not o.sumocfg.is_file():
        p.error(f"--sumocfg: no such file: {o.sumocfg}")
    if getattr(o, at_least_one.replace("-", "_")) < 1:
        p.error(f"--{at_least_one}: needs at least 1")
    o.sumo_options = o.sumo_options[1:] if o.sumo_options[:1] == ["--"] else o.sumo_options
    return o


def get_options(args=None) -> argparse.Namespace:
    p = sumocfg_parser(__doc__.splitlines()[0])
    p.add_argument("--seeds", type=seed_list, default=seed_list("1-10"), help="seeds, e.g. 1-20 or 1,2,7 (default 1-10)")
    p.add_argument("--window", default="0:900", help="the attack window START:END in s (default 0:900)")
    p.add_argument("--targets", default="fraction:0.3", help="the targets spec (default fraction:0.3)")
    p.add_argument("--noise", action="store_true", help="also plain SUMO at another SUMO seed on the same targets")
    p.add_argument("--workers", type=int, default=2, help="runs at once (default 2)")
    p.add_argument("--folder", type=Path, help="keep the runs here (default: a temporary folder, removed)")
    return parse_sumocfg_options(p, args, "workers")


def run_command(o: argparse.Namespace, out: Path, attack: str, seed: int, targets: str, *extra: str) -> list[str]:
    command = [sys.executable, "-m", "sumo_attacks", "run", "--sumocfg", str(o.sumocfg), "--attack", attack,
               "--targets", targets, "--seed", str(seed), "--window", o.window, "--out", str(out),
               "--sumo-outputs", "run", *extra]  # runs at once: each its own copies of the configuration's outputs
    return command + (["--", *o.sumo_options] if o.sumo_options else [])


_FAILED = threading.Lock()  # held once a run failed: the first failure is the one reported


def run(command: list[str]) -> None:
    if _FAILED.locked():
        raise SystemExit(2)
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        if _FAILED.acquire(blocking=False):
            last = (done.stderr.strip().splitlines() or ["(no message)"])[-1]
            sys.stderr.write(f"truth_control: a run failed ({done.returncode}): {last} (command: {' '.join(command)})\n")
        raise SystemExit(2)


def targeted_v_avg(out: Path) -> tuple[float, bool]:
    """metrics.csv's targeted vehicles' V_avg during the window (NaN without a sample) and whether the row is
    valid (false: the window goes on past the run's first collision; the V_avg is still the one of the run)."""
    for row in RunFolder(out).metrics:
        if row["group"] == "targeted" and row["phase"] == "during":
            return number(row["v_avg_mps"]), row["valid"] == "true"
    return math.nan, False


def collisions(out: Path) -> int:
    return int(RunFolder(out).summary["collisions"])


def targeted_ids(out: Path) -> list[str]:
    return list(RunFolder(out).summary["targeted"])


def sign_test_p(below: int, n: int) -> float:
    """Two-sided sign test: the chance of a count at least this far from n/2 with no bias."""
    k = min(below, n - below)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n
    return min(1.0, 2.0 * tail)


def summary(name: str, deviations: list[float]) -> str:
    devs = [d for d in deviations if math.isfinite(d)]
    if not devs:
        return f"{name}: no valid seed"
    below = sum(d < 0 for d in devs)
    return (f"{name}: mean {statistics.mean(devs):+.2f} %, median {statistics.median(devs):+.2f} %, "
            f"{below} of {len(devs)} below 0 (sign test p = {sign_test_p(below, len(devs)):.2g}), "
            f"mean |dev| {statistics.mean(abs(d) for d in devs):.2f} %")


def main(o: argparse.Namespace) -> int:
    folder = o.folder or Path(tempfile.mkdtemp(prefix="truth-control-"))
    folder.mkdir(parents=True, exist_ok=True)
    try:
        with ThreadPoolExecutor(o.workers) as pool:
            list(pool.map(run, [run_command(o, folder / f"{kind}-{s}", attack, s, o.targets, *extra)
                                for s in o.seeds
                                for kind, attack, extra in (("plain", "none", ()), ("truth", "truth", ("--command-truth",)))]))
            if o.noise:
                commands = []
                for s in o.seeds:
                    ids = targeted_ids(folder / f"plain-{s}")
                    if ids:
                        # with ids: the seed draws no target: it is SUMO's alone
                        commands.append(run_command(o, folder / f"noise-{s}", "none", s + 1000, "ids:" + ",".join(ids)))
                list(pool.map(run, commands))
        print(f"{o.sumocfg}: targets {o.targets}, window {o.window}, seeds {o.seeds[0]}..{o.seeds[-1]} ({len(o.seeds)})"
              + (f", SUMO options {' '.join(o.sumo_options)}" if o.sumo_options else ""))
        print("| seed | plain V_avg (m/s) | truth V_avg (m/s) | truth vs plain | collisions plain, truth |"
              + (" plain at seed + 1000 vs plain |" if o.noise else ""))
        print("| --- | --- | --- | --- | --- |" + (" --- |" if o.noise else ""))
        truth_devs, noise_devs = [], []
        after_collision = 0
        for s in o.seeds:
            (plain, plain_valid), (truth, truth_valid) = targeted_v_avg(folder / f"plain-{s}"), targeted_v_avg(folder / f"truth-{s}")
            after_collision += not (plain_valid and truth_valid)
            truth_devs.append(100.0 * (truth / plain - 1.0))
            row = (f"| {s} | {plain:.4f}{'' if plain_valid else '*'} | {truth:.4f}{'' if truth_valid else '*'} | "
                   f"{truth_devs[-1]:+.2f} % | {collisions(folder / f'plain-{s}')}, {collisions(folder / f'truth-{s}')} |")
            if o.noise:
                noise_out = folder / f"noise-{s}"
                noise_devs.append(100.0 * (targeted_v_avg(noise_out)[0] / plain - 1.0) if noise_out.is_dir() else math.nan)
                row += f" {noise_devs[-1]:+.2f} % |"
            print(row)
        if after_collision:
            print(f"* the window goes on past the run's first collision (metrics.csv's row not valid): {after_collision} "
                  f"of {len(o.seeds)} seeds; their V_avg is still the run's, and counted below")
        print(summary("truth vs plain", truth_devs))
        if o.noise:
            print(summary("plain at seed + 1000 vs plain", noise_devs))
    finally:
        if o.folder is None:
            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(get_options()))
