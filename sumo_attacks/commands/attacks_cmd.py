"""`sumo-attacks attacks`: the registered attacks with their parameters, defaults and units."""

from __future__ import annotations

import argparse


def register(sub) -> None:
    p = sub.add_parser("attacks", help="list the registered attacks and their parameters")
    p.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from sumo_attacks.attacks import parameters, registered

    for name, cls in registered().items():
        print(f"{name}: {cls.summary}")
        print(f"    {cls.equation}")
        for p in parameters(cls):
            unit = f" [{p['unit']}]" if p["unit"] else ""
            choices = f" (one of {', '.join(p['choices'])})" if p["choices"] else ""
            print(f"    {p['name']} = {p['default']!r}{unit}: {p['doc']}{choices}")
    return 0
