#!/usr/bin/env python3
"""Where a command's time goes on a user's network (issue 12, item 1: the plug-in against bare SUMO).

On bench_perf.py's generated grid (netgenerate, randomTrips, 2000+ vehicles), runs `run --sumocfg`
in-process with `--attack none`, `truth` and `ba` on 5 % of the vehicles (`--no-fcd`), one child
process each, and prints per command (one commanded speed of one taken-over vehicle in one step):
the plug-in's whole per-step work, and its parts: reading the leader chain (perceive), SUMO's own
model asked for the follow speed, the junction rules, dawdling, the command itself. Also SUMO's
own steps (without the plug-in) and the commands of each run.

    python tools/bench_commands.py [--end 300] [--folder DIR]
    python tools/bench_commands.py --one truth --plain   # one run, no timers: for callgrind

The runs command every step of a window (`--command-truth`), the truth's too: the command path's
cost. A fourth run, "ba as run", is BA as `run` runs it, where the steps its corruption leaves as
the truth's are SUMO's own (docs/porting.md): its commands, its unaffected steps and the plug-in's
whole steps.

Each part is timed by a wrapper (time.perf_counter), which adds about 0.3 us to every call it
times: read the parts as shares. For a comparison of two versions of the code, count instructions
instead, which other load on the machine does not change:
`PYTHONHASHSEED=0 valgrind --tool=callgrind python tools/bench_commands.py --one truth --plain`.
No test depends on these numbers.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ATTACKS = ("none", "truth", "ba")
#: (label, module, class, method) of the parts timed, in the order printed
PARTS = (
    ("the plug-in's whole step (engine)", "sumo_attacks.run.engine", "AttackEngine", "step"),
    ("reading the leader chain (perceive)", "sumo_attacks.sumo.session", "SumoSession", "perceive"),
    ("SUMO's own model: follow speed (once, or twice when the input is corrupted)", "sumo_attacks.sumo.session", "SumoSession", "follow_speed"),
    ("junction rules", "sumo_attacks.sumo.session", "SumoSession", "junction_limit"),
    ("dawdling", "sumo_attacks.sumo.session", "SumoSession", "dawdle"),
    ("the command (setSpeed)", "sumo_attacks.sumo.session", "SumoSession", "command_speed"),
)


def get_options(args=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--end", type=float, default=300.0, help="simulated seconds")
    p.add_argument("--folder", type=Path, help="work folder (default: a temporary one, removed at the end)")
    p.add_argument("--one", choices=ATTACKS, help="run this attack only, in this process, and print its figures as JSON")
    p.add_argument("--plain", action="store_true", help="with --one: no timers (for an instruction count)")
    p.add_argument("--as-run", action="store_true", help="with --one: without --command-truth (the unaffected steps SUMO's)")
    return p.parse_args(args)


def _timed(totals: dict, key: str, fn):
    def call(*a, **k):
        t = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            totals[key] = totals.get(key, 0.0) + time.perf_counter() - t
    return call


def one(attack: str, cfg: Path, out: Path, end_s: float, plain: bool, as_run: bool = False) -> dict:
    import importlib

    import libsumo

    from sumo_attacks.run.runner import run_settings

    totals: dict[str, float] = {}
    if not plain:
        for _, module, cls, method in PARTS:
            owner = getattr(importlib.import_module(module), cls)
            setattr(owner, method, _timed(totals, method, getattr(owner, method)))
        libsumo._libsumo_step = _timed(totals, "sumo_step", libsumo._libsumo_step)  # SUMO's step, before the listeners
    settings = {"sumocfg": str(cfg), "attack": attack, "targets": "fraction:0.05", "window": f"{end_s / 10:g}:{end_s * 0.9:g}",
                "seed": 1, "no_fcd": True, "sumo_args": ["--end", f"{end_s:g}"],
                "command_truth": not as_run}  # the truth's steps commanded too (not handed to SUMO): the command path's cost
    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    run_settings(settings, out)
    wall = time.perf_counter() - t
    record = json.loads((out / "run.json").read_text())
    return {"attack": attack, "wall_s": wall, "commands": record.get("commands") or 0,
            "unaffected": record.get("unaffected_steps") or 0, "totals_s": totals}


def main(o: argparse.Namespace) -> int:
    folder = o.folder or Path(tempfile.mkdtemp(prefix="bench-commands-"))
    cfg = folder / "grid.sumocfg"
    if not cfg.is_file():
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from bench_perf import build, get_options as perf_options

        build(folder, perf_options(["--end", f"{o.end:g}", "--long-end", "0"]))
    if o.one:
        print(json.dumps(one(o.one, cfg, folder / f"out-{o.one}{'-as-run' if o.as_run else ''}", o.end, o.plain, o.as_run)))
        return 0
    runs = {}
    for attack, extra in [(a, []) for a in ATTACKS] + [("ba", ["--as-run"])]:
        proc = subprocess.run([sys.executable, __file__, "--one", attack, "--end", f"{o.end:g}", "--folder", str(folder), *extra],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"the {attack} run failed:\n{proc.stderr[-2000:]}")
        runs[attack + (" as run" if extra else "")] = json.loads(proc.stdout.strip().splitlines()[-1])
    as_run = runs.pop("ba as run")
    here = " ".join(["python tools/bench_commands.py", *sys.argv[1:]])
    print(f"network: bench_perf.py's grid, {o.end:g} s, `run --sumocfg ... --targets fraction:0.05 --no-fcd`; "
          "commands: " + ", ".join(f"{a} {r['commands']}" for a, r in runs.items()))
    print()
    print("| per command (us) | command | " + " | ".join(a for a in ATTACKS if runs[a]["commands"]) + " |")
    print("| --- | --- |" + " --- |" * sum(1 for a in ATTACKS if runs[a]["commands"]))
    for label, _, _, method in PARTS:
        cells = [f"{runs[a]['totals_s'].get(method, 0.0) / runs[a]['commands'] * 1e6:.1f}" for a in ATTACKS if runs[a]["commands"]]
        print(f"| {label} | `{here}` | " + " | ".join(cells) + " |")
    print()
    print("| whole run (s) | command | " + " | ".join(ATTACKS) + " |")
    print("| --- | --- |" + " --- |" * len(ATTACKS))
    print(f"| wall, in-process (start, steps, outputs) | `{here}` | " + " | ".join(f"{runs[a]['wall_s']:.2f}" for a in ATTACKS) + " |")
    sumo_only = [runs[a]["totals_s"].get("sumo_step", 0.0) for a in ATTACKS]
    print(f"| SUMO's own steps (without the plug-in) | `{here}` | " + " | ".join(f"{s:.2f}" for s in sumo_only) + " |")
    print(f"| the plug-in's steps | `{here}` | " + " | ".join(f"{runs[a]['totals_s'].get('step', 0.0):.2f}" for a in ATTACKS) + " |")
    print()
    print("| BA as `run` runs it (without --command-truth) | command | measured |")
    print("| --- | --- | --- |")
    print(f"| commands, unaffected steps, the plug-in's steps, SUMO's own steps, wall | `{here}` | {as_run['commands']} commands, {as_run['unaffected']} unaffected "
          f"steps (SUMO's own); the plug-in's steps {as_run['totals_s'].get('step', 0.0):.2f} s, SUMO's own steps "
          f"{as_run['totals_s'].get('sumo_step', 0.0):.2f} s, wall {as_run['wall_s']:.2f} s |")
    if o.folder is None:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(get_options()))
