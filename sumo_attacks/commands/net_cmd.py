"""`sumo-attacks net ring --length 300 --output FILE`: generate the ring network."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_attacks.commands.options import path_arg, prepare_parent


def register(sub) -> None:
    p = sub.add_parser("net", help="generate networks")
    kinds = p.add_subparsers(dest="kind", metavar="KIND")
    kinds.required = True
    ring = kinds.add_parser("ring", help="a closed loop of exactly --length metres (netconvert)")
    ring.add_argument("--length", type=float, default=300.0, metavar="M", help="drivable length in m (default 300)")
    ring.add_argument("--lanes", type=int, default=1, metavar="N", help="lanes (default 1)")
    ring.add_argument("--lane-speed", type=float, default=50.0, metavar="MPS", help="lane speed limit in m/s (default 50)")
    ring.add_argument("--output", required=True, type=path_arg, metavar="FILE", help="the .net.xml to write")
    ring.set_defaults(handler=handle_ring)


def handle_ring(args: argparse.Namespace) -> int:
    from sumo_attacks.sumo.network import RingSpec, validate_ring, write_ring_net

    spec = RingSpec(length_m=args.length, lanes=args.lanes, lane_speed_mps=args.lane_speed)
    validate_ring(spec, "--length/--lanes/--lane-speed")
    if args.output.is_dir():
        from sumo_attacks.core.errors import ConfigError

        raise ConfigError("--output", str(args.output), "is a folder: expected the path of the .net.xml to write")
    prepare_parent(args.output, "--output")
    path = write_ring_net(spec, args.output)
    print(f"wrote {path} ({spec.length_m:g} m, {spec.lanes} lane(s))")
    return 0
