#!/usr/bin/env python3
"""Benchmark of issue 12: the plug-in against bare SUMO, the reproduction's time and size, memory.

Prints, in one run, as a table with the command beside each figure:
  * on a generated grid (netgenerate --grid, randomTrips.py, 2000+ vehicles in --end s), paired
    runs (each repeat runs every variant once, in an order that rotates):
      bare sumo without FCD, bare sumo writing the plug-in's FCD (CSV, same attributes),
      the plug-in's default (`run --sumocfg`, BA on 5 %: FCD as CSV + metrics) and its --no-fcd;
    ratios per pair (plug-in default / bare with FCD, --no-fcd / bare without), their median, in wall
    time and in CPU time (user + system of the process and the children it waited for: other
    processes on the machine move it less, a slower machine does not);
  * the floors under those ratios, paired with bare sumo the same way: a plain libsumo loop in
    Python (no plug-in: SUMO in-process, its import and start), and the plug-in with `--attack
    none --no-fcd` (everything but the commands: start-up, target draw, collisions, outputs);
  * the plug-in with `--attack truth --command-truth --no-fcd`: every command (the truth's steps
    commanded too, not handed to SUMO), but the traffic of plain SUMO (an attack's own collisions
    and jams also make SUMO's part slower), and the plug-in's cost per command, (truth - none) /
    the commands of the truth run (run.json);
  * peak RSS of the plug-in's default run at --end and at --long-end s (os.wait4 of the process);
  * `sumo-attacks reproduce --workers 2`: wall time and the size of its folder (du -sh).

    python tools/bench_perf.py [--end 600] [--long-end 3600] [--repeat 3] [--no-reproduce] [--folder DIR]

No test depends on these numbers; on shared machines single runs vary by 10-15 %: read the medians.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def get_options(args=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", type=int, default=10, help="grid junctions per side (200 m blocks, 2 lanes, traffic lights)")
    p.add_argument("--period", type=float, default=0.25, help="randomTrips insertion period in s (0.25: 2400 vehicles in 600 s)")
    p.add_argument("--step-length", type=float, default=0.5)
    p.add_argument("--end", type=float, default=600.0, help="simulated seconds of the paired runs")
    p.add_argument("--long-end", type=float, default=3600.0, help="the longer run of the peak-RSS comparison (0: skip)")
    p.add_argument("--repeat", type=int, default=3, help="paired repeats")
    p.add_argument("--fraction", type=float, default=0.05)
    p.add_argument("--attack", default="ba")
    p.add_argument("--no-reproduce", action="store_true", help="skip the reproduction")
    p.add_argument("--workers", type=int, default=2, help="workers of the reproduction")
    p.add_argument("--folder", type=Path, help="work folder (default: a temporary one, removed at the end)")
    return p.parse_args(args)


def build(folder: Path, o: argparse.Namespace) -> Path:
    import sumolib
    from sumolib import checkBinary

    folder.mkdir(parents=True, exist_ok=True)
    subprocess.run([checkBinary("netgenerate"), "--grid", "--grid.number", str(o.grid), "--grid.length", "200",
                    "--default.lanenumber", "2", "--tls.guess", "true", "-o", "grid.net.xml"], cwd=folder, check=True, capture_output=True)
    random_trips = Path(sumolib.__file__).resolve().parent.parent / "sumo" / "tools" / "randomTrips.py"
    end = max(o.end, o.long_end)
    subprocess.run([sys.executable, str(random_trips), "-n", "grid.net.xml", "-o", "trips.xml", "-r", "routes.rou.xml",
                    "-b", "0", "-e", f"{end:g}", "-p", f"{o.period:g}", "--seed", "42", "--fringe-factor", "5", "--validate"],
                   cwd=folder, check=True, capture_output=True)
    cfg = folder / "grid.sumocfg"
    (folder / "libsumo_loop.py").write_text(LIBSUMO_LOOP)
    cfg.write_text(f"""<configuration>
  <input><net-file value="grid.net.xml"/><route-files value="routes.rou.xml"/></input>
  <time><begin value="0"/><end value="{o.end:g}"/><step-length value="{o.step_length:g}"/></time>
  <processing><time-to-teleport value="300"/></processing>
  <report><no-step-log value="true"/></report>
</configuration>
""")
    return cfg


#: a plain libsumo loop (the floor of any plug-in in Python): python libsumo_loop.py END SUMO_ARGS...
LIBSUMO_LOOP = """import sys
import libsumo

end = float(sys.argv[1])
libsumo.start(["sumo", *sys.argv[2:]])
while libsumo.simulation.getMinExpectedNumber() > 0 and libsumo.simulation.getTime() < end - 1e-9:
    libsumo.simulationStep()
libsumo.close()
"""


def measure(cmd: list[str]) -> tuple[float, float, float]:
    """(wall s, peak RSS MiB, CPU s: user + system, of the process and of the children it waited for) of one process."""
    with tempfile.TemporaryFile() as err:  # a file, not a pipe: SUMO's warnings would fill a pipe and block it
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            err.seek(0)
            raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}\n{err.read().decode(errors='replace')[-2000:]}")
    return wall, usage.ru_maxrss / 1024.0, usage.ru_utime + usage.ru_stime


def compile_package() -> bool:
    """Compile the package's bytecode before measuring, as `pip install` does: an editable install
    under PYTHONDONTWRITEBYTECODE would otherwise compile every module in every plug-in process
    (about 0.07 s each, measured), which an installed package never does. True if that was the case."""
    import compileall

    import sumo_attacks

    compileall.compile_dir(str(Path(sumo_attacks.__file__).parent), quiet=1)
    return bool(os.environ.get("PYTHONDONTWRITEBYTECODE"))


def du(folder: Path) -> tuple[str, int]:
    human = subprocess.run(["du", "-sh", str(folder)], capture_output=True, text=True).stdout.split()[0]
    total = sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())
    return human, total


def plugin_command(folder: Path, cfg: Path, o: argparse.Namespace, out: str, *extra: str, end: float | None = None,
                   attack: str | None = None) -> list[str]:
    """`run --sumocfg` of the grid: o.attack on o.fraction, window the middle 80 %, out in folder/out."""
    end = o.end if end is None else end
    return [sys.executable, "-m", "sumo_attacks", "run", "--sumocfg", str(cfg), "--attack", attack or o.attack, "--targets",
            f"fraction:{o.fraction:g}", "--window", f"{end / 10:g}:{end * 0.9:g}", "--seed", "1", "--out", str(folder / out),
            *extra, "--", "--end", f"{end:g}"]


def variant_commands(folder: Path, cfg: Path, o: argparse.Namespace) -> dict[str, list[str]]:
    """The paired variants, name -> command (tools/bench_instructions.py counts the same ones)."""
    from sumolib import checkBinary

    from sumo_attacks.run.sources import COLLISION_OPTIONS, fcd_options

    bare = [checkBinary("sumo"), "-c", str(cfg), *COLLISION_OPTIONS, "--collision-output", str(folder / "bare-collisions.xml"),
            "--seed", "1", "--end", f"{o.end:g}"]

    def plugin(out: str, *extra: str, attack: str | None = None) -> list[str]:
        return plugin_command(folder, cfg, o, out, *extra, attack=attack)

    return {
        "bare sumo, no FCD": bare,
        "bare sumo, FCD (CSV)": bare + fcd_options(folder / "bare-fcd.csv", 1000.0),
        "plug-in default (FCD CSV + metrics)": plugin("out-default"),
        "plug-in --no-fcd": plugin("out-nofcd", "--no-fcd"),
        "floor: plain libsumo loop, no FCD": [sys.executable, str(folder / "libsumo_loop.py"), f"{o.end:g}", *bare[1:]],
        "floor: plug-in --attack none --no-fcd": plugin("out-none", "--no-fcd", attack="none"),
        "plug-in --attack truth --command-truth --no-fcd": plugin("out-truth", "--no-fcd", "--command-truth", attack="truth"),
    }


def main(o: argparse.Namespace) -> int:
    from sumo_attacks.sumo.sumocfg import read_sumocfg

    load_before = os.getloadavg()[0]
    compiled = compile_package()
    folder = o.folder or Path(tempfile.mkdtemp(prefix="bench-perf-"))
    cfg = build(folder, o)
    n_vehicles = sum(1 for v in read_sumocfg(cfg).known_ids.vehicles)
    variants = variant_commands(folder, cfg, o)
    python = sys.executable
    names = list(variants)
    walls: dict[str, list[float]] = {k: [] for k in names}
    cpus: dict[str, list[float]] = {k: [] for k in names}
    for r in range(o.repeat):
        order = names[r % len(names):] + names[:r % len(names)]
        for name in order:
            wall, _, cpu = measure(variants[name])
            walls[name].append(wall)
            cpus[name].append(cpu)
    ratio_default = [a / b for a, b in zip(walls[names[2]], walls[names[1]])]
    ratio_nofcd = [a / b for a, b in zip(walls[names[3]], walls[names[0]])]
    cpu_default = [a / b for a, b in zip(cpus[names[2]], cpus[names[1]])]
    cpu_nofcd = [a / b for a, b in zip(cpus[names[3]], cpus[names[0]])]
    ratio_floors = {name: [a / b for a, b in zip(walls[name], walls[names[0]])] for name in names[4:]}

    rss = {}
    if o.long_end:
        for end in (o.end, o.long_end):
            rss[end] = measure(plugin_command(folder, cfg, o, f"out-rss-{end:g}", end=end))[1]

    repro = None
    if not o.no_reproduce:
        out = folder / "repro"
        wall, _, _ = measure([python, "-m", "sumo_attacks", "reproduce", "--out", str(out), "--workers", str(o.workers), "--no-progress"])
        repro = (wall, *du(out))

    here = " ".join(["python tools/bench_perf.py", *sys.argv[1:]])
    print(f"network: {o.grid}x{o.grid} grid, {n_vehicles} vehicles in the routes ({o.period:g} s period: about "
          f"{o.end / o.period:.0f} depart in {o.end:g} s), {o.end:g} s at "
          f"{o.step_length:g} s steps; {o.attack} on {o.fraction:.0%}; {o.repeat} paired repeats; load average before: {load_before:.2f}, after: {os.getloadavg()[0]:.2f}; "
          f"the package's bytecode compiled before measuring{' (PYTHONDONTWRITEBYTECODE is set here)' if compiled else ''}")
    print()
    print("| what | command | measured |")
    print("| --- | --- | --- |")
    for name in names:
        w = walls[name]
        print(f"| {name}, {o.end:g} s | `{here}` | {statistics.median(w):.2f} s median ({', '.join(f'{x:.2f}' for x in w)}) |")
    print(f"| plug-in default / bare sumo with FCD | `{here}` | {statistics.median(ratio_default):.3f}x median of pairs "
          f"({', '.join(f'{x:.3f}' for x in ratio_default)}; target 1.15x) |")
    print(f"| plug-in --no-fcd / bare sumo without FCD | `{here}` | {statistics.median(ratio_nofcd):.3f}x median of pairs "
          f"({', '.join(f'{x:.3f}' for x in ratio_nofcd)}; target 1.10x) |")
    for label, ratios in (("plug-in default / bare sumo with FCD", cpu_default), ("plug-in --no-fcd / bare sumo without FCD", cpu_nofcd)):
        print(f"| the same in CPU time (user + system): {label} | `{here}` | "
              f"{statistics.median(ratios):.3f}x median of pairs ({', '.join(f'{x:.3f}' for x in ratios)}) |")
    records = {k: json.loads((folder / k / "run.json").read_text()) for k in ("out-nofcd", "out-truth")}
    commands = {k: r.get("commands") for k, r in records.items()}
    unaffected = records["out-nofcd"].get("unaffected_steps", 0)
    truth_s, none_s = statistics.median(walls["plug-in --attack truth --command-truth --no-fcd"]), statistics.median(walls["floor: plug-in --attack none --no-fcd"])
    for name, ratios in ratio_floors.items():
        print(f"| {name} / bare sumo without FCD | `{here}` | {statistics.median(ratios):.3f}x median of pairs "
              f"({', '.join(f'{x:.3f}' for x in ratios)}) |")
    if commands["out-truth"]:
        print(f"| commands (run.json): {o.attack} {commands['out-nofcd']} (and {unaffected} unaffected steps, SUMO's own), "
              f"truth {commands['out-truth']}; the plug-in's cost per command, "
              f"(truth - none) / truth's commands | `{here}` | {(truth_s - none_s) / commands['out-truth'] * 1e6:.0f} us (medians) |")
    if rss:
        a, b = rss[o.end], rss[o.long_end]
        print(f"| peak RSS, plug-in default, {o.end:g} s vs {o.long_end:g} s | `{here}` | {a:.0f} MiB vs {b:.0f} MiB ({b / a:.2f}x; target 1.2x) |")
    if repro:
        wall, human, total = repro
        print(f"| `sumo-attacks reproduce --workers {o.workers}`: wall, disk | `{here}` | {wall:.1f} s, {human} (`du -sh`; {total / 1e6:.1f} MB of files) |")
    if o.folder is None:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(get_options()))
