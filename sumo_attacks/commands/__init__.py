"""One module per subcommand; each has `register(subparsers)` that sets `handler`."""

from sumo_attacks.commands import attacks_cmd, net_cmd, run_cmd
from sumo_attacks.commands import rerun_cmd
from sumo_attacks.commands import reproduce_cmd

COMMANDS = [run_cmd, net_cmd, attacks_cmd]
COMMANDS.append(rerun_cmd)
COMMANDS.append(reproduce_cmd)
from sumo_attacks.commands import plot_cmd, sweep_cmd  # noqa: E402  (issue 5: sweeps)

COMMANDS.extend([sweep_cmd, plot_cmd])
from sumo_attacks.commands import beyond_cmd  # noqa: E402  (issue 7: docs/beyond.md)

COMMANDS.append(beyond_cmd)
from sumo_attacks.commands import detect_cmd  # noqa: E402  (issue 16: docs/messages.md)

COMMANDS.append(detect_cmd)
