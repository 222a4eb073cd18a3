"""One module per subcommand; each has `register(subparsers)` that sets `handler`."""

from sumo_attacks.commands import attacks_cmd, net_cmd, run_cmd

COMMANDS = [run_cmd, net_cmd, attacks_cmd]
