"""Benchmark: the plug-in attacking 5 % of the vehicles vs the same .sumocfg run by plain `sumo`.

Generates a grid network (netgenerate) with random trips (SUMO's randomTrips.py) of at least
2000 vehicles, then times, each as a fresh process, best of --repeat:
  bare       sumo -c scenario.sumocfg                      (plus the same FCD options when --fcd)
  plug-in    sumo-attacks run --sumocfg scenario.sumocfg --attack ba --targets fraction:0.05 ...
and prints the wall times and their ratio (target: at most 1.2x).

    python tools/bench_scale.py [--grid 10] [--vehicles 3000] [--end 900] [--fcd none|all|attacked] [--fcd-radius M] [--repeat 3]

With --fcd all, bare sumo writes the same FCD; with --fcd attacked bare sumo writes none (the
figure is then the price of the plug-in and of its partial FCD together).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

VTYPES = """<additional>
  <vType id="acc" carFollowModel="IDM" accel="1.5" decel="2.0" delta="4" minGap="2" tau="1.2" maxSpeed="30" speedDev="0"/>
  <vType id="car" accel="2.6" decel="4.5" sigma="0.5"/>
</additional>
"""


def get_options(args=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", type=int, default=10, help="grid junctions per side")
    p.add_argument("--vehicles", type=int, default=3000, help="vehicles inserted (randomTrips)")
    p.add_argument("--end", type=float, default=900.0, help="simulated seconds")
    p.add_argument("--step-length", type=float, default=0.1)
    p.add_argument("--fcd", choices=("none", "all", "attacked"), default="none", help="FCD written by both runs")
    p.add_argument("--fcd-radius", type=float, default=0.0, help="with --fcd attacked: neighbours within this radius too")
    p.add_argument("--fraction", type=float, default=0.05)
    p.add_argument("--attack", default="ba")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--folder", type=Path, help="where to build the network (default: a temporary folder)")
    return p.parse_args(args)


def build(folder: Path, o: argparse.Namespace) -> Path:
    from sumolib import checkBinary

    import sumolib

    folder.mkdir(parents=True, exist_ok=True)
    subprocess.run([checkBinary("netgenerate"), "--grid", "--grid.number", str(o.grid), "--grid.length", "200",
                    "--default.lanenumber", "2", "--default.speed", "16.67", "-o", "grid.net.xml"],
                   cwd=folder, check=True, capture_output=True)
    (folder / "vtypes.add.xml").write_text(VTYPES)
    trips_end = o.end * 0.6
    tools = Path(sumolib.__file__).resolve().parent.parent / "sumo" / "tools"
    random_trips = tools / "randomTrips.py"
    if not random_trips.is_file():
        import os

        random_trips = Path(os.environ.get("SUMO_HOME", "")) / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "grid.net.xml", "-o", "trips.xml", "-b", "0", "-e", f"{trips_end:g}",
                    "-p", f"{trips_end / o.vehicles:.6f}", "--seed", "7", "--min-distance", "600",
                    "--trip-attributes", 'type="acc" departLane="best" departSpeed="max"'],
                   cwd=folder, check=True, capture_output=True)
    cfg = folder / "scenario.sumocfg"
    cfg.write_text(f"""<configuration>
  <input><net-file value="grid.net.xml"/><additional-files value="vtypes.add.xml"/><route-files value="trips.xml"/></input>
  <time><begin value="0"/><end value="{o.end:g}"/><step-length value="{o.step_length:g}"/></time>
  <report><no-step-log value="true"/><duration-log.statistics value="true"/></report>
</configuration>
""")
    return cfg


def timed(cmd: list[str], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            raise SystemExit(f"failed ({done.returncode}): {' '.join(cmd)}\n{done.stderr[-2000:]}")
        best = min(best, wall)
    return best


def main(o: argparse.Namespace) -> int:
    from sumolib import checkBinary

    from sumo_attacks.sumo.fcd import FCD_ATTRIBUTES
    from sumo_attacks.sumo.sumocfg import read_sumocfg

    folder = o.folder or Path(tempfile.mkdtemp(prefix="bench-scale-"))
    cfg = build(folder, o)
    n = len(read_sumocfg(cfg).known_ids.vehicles)
    out = folder / "out"
    bare = [checkBinary("sumo"), "-c", str(cfg), "--collision-output", str(folder / "bare-collisions.xml")]
    if o.fcd == "all":
        bare += ["--fcd-output", str(folder / "bare-fcd.xml"), "--fcd-output.attributes", ",".join(FCD_ATTRIBUTES),
                 "--fcd-output.max-leader-distance", "1000"]
    plugin = [str(Path(sys.executable).with_name("sumo-attacks")), "run", "--sumocfg", str(cfg), "--attack", o.attack,
              "--targets", f"fraction:{o.fraction:g}", "--window", f"60:{o.end - 60:g}", "--seed", "1", "--out", str(out)]
    plugin += ["--no-fcd"] if o.fcd == "none" else ["--fcd-scope", o.fcd]
    if o.fcd == "attacked" and o.fcd_radius:
        plugin += ["--fcd-radius", f"{o.fcd_radius:g}"]
    t_bare = timed(bare, o.repeat)
    t_plugin = timed(plugin, o.repeat)
    import json

    summary = json.loads((out / "run.json").read_text())
    print(f"network: {o.grid}x{o.grid} grid, {n} vehicles in the route file, {o.end:g} s at {o.step_length:g} s steps ({folder})")
    radius = f", radius {o.fcd_radius:g} m" if o.fcd == "attacked" else ""
    print(f"attacked: {len(summary['attacked'])} vehicles ({o.fraction:.0%} draw), attack {o.attack}, FCD {o.fcd}{radius}")
    print(f"bare sumo:  {t_bare:8.2f} s   ({' '.join(bare[1:3])} ...)")
    print(f"plug-in:    {t_plugin:8.2f} s   (sumo-attacks run --sumocfg ... --targets fraction:{o.fraction:g})")
    print(f"ratio:      {t_plugin / t_bare:8.3f} x   (best of {o.repeat}; target <= 1.2)")
    return 0


if __name__ == "__main__":
    sys.exit(main(get_options()))
