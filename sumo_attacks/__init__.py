"""sumo-attacks: communication-based cyberattacks on ACC vehicles, injected into Eclipse SUMO.

SUMO drives every vehicle; the plug-in changes only what an attacked vehicle perceives and
commands it through TraCI/libsumo. Importing this package starts nothing and reads nothing.
"""

__version__ = "0.1.0"
