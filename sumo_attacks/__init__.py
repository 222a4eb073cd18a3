"""sumo-attacks: communication-based cyberattacks on ACC vehicles, injected into Eclipse SUMO.

SUMO drives every vehicle; the plug-in changes only what an attacked vehicle perceives and
commands it through TraCI/libsumo. Importing this package starts nothing and reads nothing;
`sumo_attacks.attach` (sumo_attacks/run/attach.py) plugs an attack into your own TraCI loop.
"""

__version__ = "0.1.0"


def __getattr__(name: str):
    # loaded on first use, so `import sumo_attacks` stays free of traci and the run layer
    if name in ("attach", "Attachment"):
        from sumo_attacks.run import attach as module

        return getattr(module, name)
    raise AttributeError(f"module 'sumo_attacks' has no attribute {name!r}")
