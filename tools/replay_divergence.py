#!/usr/bin/env python3
"""What commanding a vehicle by setSpeed changes by itself: plain SUMO replayed through TraCI.

    python tools/replay_divergence.py --sumocfg my.sumocfg [--seed 1] [--every 3] [--speed-mode 24]
        [--end S] [-- SUMO_OPTIONS...]

Runs the configuration twice in libsumo. The first run is plain SUMO; it records every vehicle's
speed and distance driven at every step. The second run commands one vehicle in --every (by its
place in the order of departure) its own speed from the first run by `vehicle.setSpeed`, one step
ahead, under --speed-mode (24, the plug-in's: safe speed and SUMO's acceleration bounds off, so
a stop harder than the vType's decel replays too). That is the trajectory SUMO drove, so what
differs is TraCI's doing. Read in SUMO's source (`MSVehicle::planMoveInternal`): SUMO plans a
commanded vehicle's approach to the links ahead (the arrival time and speed that it and its foes
judge the junction by) from the commanded speed, which is the step's final speed, after the
junction decisions and dawdling, where plain SUMO plans from its speed before them. Measured at
priority junctions: the replay parts there with dawdling (Krauss sigma 0.5) and without it.

Prints the first step at which any vehicle's speed or distance driven parts from the first run by
more than 1e-6 (which vehicle, whether it was commanded, both states), and how many of the
commanded vehicles' samples differ by the end. No attack, no sumo-attacks code: the floor under
any setSpeed control on this network (docs/porting.md, "Priority junctions").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from truth_control import parse_sumocfg_options, sumocfg_parser  # noqa: E402  (the same options)

TOLERANCE = 1e-6


def get_options(args=None) -> argparse.Namespace:
    p = sumocfg_parser(__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=1, help="SUMO's --seed (default 1)")
    p.add_argument("--every", type=int, default=3, help="command one vehicle in N to depart (default 3)")
    p.add_argument("--speed-mode", type=int, default=24,
                   help="the commanded vehicles' speed mode (default 24, the plug-in's with safe speed off; SUMO's own is 31)")
    p.add_argument("--end", type=float, help="stop at this time in s (default: the configuration's end, else when all arrived)")
    return parse_sumocfg_options(p, args, "every")


def simulate(o: argparse.Namespace, plain: dict | None) -> tuple[dict, tuple | None, set]:
    """One run: states[(time, id)] = (speed, lane, position, distance driven); the first divergence from `plain`
    (None when plain is None or nothing parted) and the commanded vehicles."""
    import libsumo

    options = ["sumo", "-c", str(o.sumocfg), "--seed", str(o.seed), "--no-step-log", "true", "--no-warnings", "true",
               *o.sumo_options]
    if o.end is not None:
        options += ["--end", f"{o.end:g}"]
    libsumo.start(options)
    v = libsumo.vehicle
    dt = libsumo.simulation.getDeltaT()
    states: dict = {}
    first = None
    departed = 0
    commanded: set = set()
    end_s = libsumo.simulation.getEndTime()  # the configuration's end (or --end); -1: none, run until all arrived
    try:
        while libsumo.simulation.getMinExpectedNumber() > 0 and (end_s < 0 or libsumo.simulation.getTime() < end_s - 1e-9):
            libsumo.simulation.step()
            t = round(libsumo.simulation.getTime(), 6)
            for vid in libsumo.simulation.getDepartedIDList():
                if plain is not None and departed % o.every == 0:
                    commanded.add(vid)
                    v.setSpeedMode(vid, o.speed_mode)
                departed += 1
            ids = v.getIDList()
            for vid in ids:
                states[(t, vid)] = (v.getSpeed(vid), v.getLaneID(vid), v.getLanePosition(vid), v.getDistance(vid))
            if plain is None:
                continue
            if first is None:
                for vid in ids:
                    was, now = plain.get((t, vid)), states[(t, vid)]
                    if was is None or abs(was[0] - now[0]) > TOLERANCE or abs(was[3] - now[3]) > TOLERANCE:
                        first = (t, vid, vid in commanded, was, now)
                        break
            ahead = round(t + dt, 6)
            for vid in commanded.intersection(ids):
                got = plain.get((ahead, vid))
                # none: plain SUMO's vehicle arrives in this step (its last move is SUMO's own again)
                v.setSpeed(vid, got[0] if got is not None else -1.0)
    finally:
        libsumo.close()
    return states, first, commanded


def main(o: argparse.Namespace) -> int:
    plain, _, _ = simulate(o, None)
    replayed, first, commanded = simulate(o, plain)
    print(f"{o.sumocfg}: seed {o.seed}, one vehicle in {o.every} commanded its plain-SUMO speed "
          f"({len(commanded)} vehicles), speed mode {o.speed_mode}")
    if first is None:
        print("the replay is plain SUMO: no speed or distance driven parted by more than 1e-6")
        return 0
    t, vid, was_commanded, was, now = first
    print(f"first divergence at {t:g} s: vehicle {vid} ({'commanded' if was_commanded else 'not commanded'})")
    print(f"  plain SUMO: {'not in the simulation' if was is None else f'speed {was[0]:.4f} m/s on {was[1]} at {was[2]:.3f} m'}")
    print(f"  replayed:   speed {now[0]:.4f} m/s on {now[1]} at {now[2]:.3f} m")
    mine = [key for key in plain if key[1] in commanded]
    parted = sum(1 for key in mine if key not in replayed or abs(replayed[key][0] - plain[key][0]) > TOLERANCE)
    print(f"the commanded vehicles' samples that differ from plain SUMO: {parted} of {len(mine)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(get_options()))
