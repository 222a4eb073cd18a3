#!/usr/bin/env python3
"""Issue 12, item 1 in instructions: the plug-in against bare SUMO, counted, not timed.

bench_perf.py's wall-time ratios move with the machine: on a shared 2-core machine bare `sumo`
took 2.8 to 6.1 s for the same run within one benchmark. Instructions do not move (callgrind
counts the same total for the same binary, inputs and environment, whatever else runs). This runs
bench_perf.py's variants once each under `valgrind --tool=callgrind` (every process: the CLI, the
run's own child process, SUMO's binary) on the same generated grid, and prints each total and the
ratios of issue 12's item 1:

    plug-in default (fcd.csv + metrics) / bare sumo writing the same FCD    (target 1.15x in time)
    plug-in --no-fcd / bare sumo                                            (target 1.10x in time)

and the floors (a plain libsumo loop, the plug-in with `--attack none`), and how the plug-in's
share splits: SUMO's own simulation (MSNet::simulationStep), the subscriptions SUMO fills for the
plug-in each step (Helper::handleSubscriptions), the Python of the plug-in. Instructions are not
time (a libsumo call's instructions run faster than the interpreter's), so read these beside
bench_perf.py's ratios, not instead of them.

    python tools/bench_instructions.py [--end 600] [--jobs 2] [--folder DIR]

Needs valgrind. About 10 minutes on two cores. No test depends on these numbers.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_perf import build, compile_package, get_options, variant_commands  # noqa: E402  (the same grid, the same variants)

#: functions whose inclusive count the table splits out (callgrind_annotate's names, matched as substrings)
SIMULATION = "SUMO's simulation (MSNet::simulationStep)"
SUBSCRIPTIONS = "the subscriptions SUMO fills each step (Helper::handleSubscriptions)"
PARTS = {
    SIMULATION: "MSNet::simulationStep(",
    SUBSCRIPTIONS: "libsumo::Helper::handleSubscriptions(",
    "their results turned into Python (getAllSubscriptionResults)": "_wrap_vehicle_getAllSubscriptionResults ",
}


def options(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--end", type=float, default=600.0, help="simulated seconds (bench_perf.py's default)")
    p.add_argument("--jobs", type=int, default=2, help="variants counted at once")
    p.add_argument("--folder", type=Path, help="work folder (default: a temporary one, removed at the end)")
    return p.parse_args(argv)


def counted(name: str, cmd: list[str], folder: Path) -> dict[str, int]:
    """Instructions of every process of cmd, in all and in PARTS (inclusive, summed over the processes)."""
    out = folder / f"cg-{re.sub(r'[^a-z0-9]+', '-', name.lower()).strip('-')}"
    out.mkdir()
    # a forked child starts with its parent's counts: dumping (and zeroing) them before each fork
    # counts every instruction once, in the part files of the parent (checked on a forking script)
    proc = subprocess.run(["valgrind", "--tool=callgrind", "--trace-children=yes", "--dump-before=_Fork",
                           f"--callgrind-out-file={out}/%p.out", *cmd],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONHASHSEED": "0"})
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}\n{proc.stderr[-2000:]}")
    figures = {"total": 0, **{part: 0 for part in PARTS}}
    for f in sorted(out.glob("*.out*")):
        report = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(f)],
                                capture_output=True, text=True, check=True).stdout
        total = re.search(r"^\s*([\d,]+) \(100\.0%\)\s+PROGRAM TOTALS", report, re.M)
        figures["total"] += int(total.group(1).replace(",", "")) if total else 0
        for part, symbol in PARTS.items():
            for line in report.splitlines():
                if symbol in line:
                    figures[part] += int(line.split()[0].replace(",", ""))
                    break
    return figures


def main(argv=None) -> int:
    o = options(argv)
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind not found (Debian: apt-get install valgrind)")
    compile_package()
    grid = get_options(["--end", f"{o.end:g}"])
    folder = o.folder or Path(tempfile.mkdtemp(prefix="bench-instructions-"))
    try:
        cfg = build(folder, grid)
        # bench_perf.py's variants but the commanded truth (its cost per command needs repeats, not counts)
        variants = {name: cmd for name, cmd in variant_commands(folder, cfg, grid).items() if "--command-truth" not in cmd}
        with ThreadPoolExecutor(max_workers=max(1, o.jobs)) as pool:
            futures = {name: pool.submit(counted, name, cmd, folder) for name, cmd in variants.items()}
            got = {name: f.result() for name, f in futures.items()}
    finally:
        if o.folder is None:
            shutil.rmtree(folder, ignore_errors=True)

    here = " ".join(["python tools/bench_instructions.py", *(argv if argv is not None else sys.argv[1:])])
    names = list(variants)
    print(f"network: bench_perf.py's grid, {o.end:g} s, {grid.attack} on {grid.fraction:.0%}; instructions of every process "
          "(callgrind, inclusive)")
    print()
    print("| what | command | instructions |")
    print("| --- | --- | --- |")
    for name in names:
        g = got[name]
        parts = "; ".join(f"{part} {g[part] / 1e9:.2f} G" for part in PARTS if g[part])
        print(f"| {name}, {o.end:g} s | `{here}` | {g['total'] / 1e9:.2f} G{f' ({parts})' if parts else ''} |")

    def ratio(a: str, b: str) -> float:
        return got[a]["total"] / got[b]["total"]

    print(f"| plug-in default / bare sumo with FCD | `{here}` | {ratio(names[2], names[1]):.3f}x |")
    print(f"| plug-in --no-fcd / bare sumo without FCD | `{here}` | {ratio(names[3], names[0]):.3f}x |")
    for name in names[4:]:
        print(f"| {name} / bare sumo without FCD | `{here}` | {ratio(name, names[0]):.3f}x |")
    sim, subs = SIMULATION, SUBSCRIPTIONS
    a, n = got[names[3]], got[names[5]]
    d_sim, d_subs = a[sim] - n[sim], a[subs] - n[subs]
    print(f"| --no-fcd less --attack none: SUMO's simulation; the subscriptions SUMO fills; the rest (the plug-in's Python, "
          f"its libsumo calls) | `{here}` | {d_sim / 1e9:+.2f} G; {d_subs / 1e9:+.2f} G; "
          f"{(a['total'] - n['total'] - d_sim - d_subs) / 1e9:+.2f} G |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
