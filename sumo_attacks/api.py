"""The library's front door: run one experiment from flat settings, or attach an attack to a
simulation you started yourself.

`run(settings, out_dir)` and `load(settings)` take the `run` command's options as keys
(`sumo_attacks.run.config.RUN_KEYS`: scenario or sumocfg, attack, targets, window, seed, ...),
dotted scenario fields (`simulation.duration_s`) and attack parameters by bare name (`delay_s`);
sweeps expand into such mappings, one per run. `attach(conn, ...)` plugs the engine into your own
TraCI loop (docs/porting.md).
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.attach import Attachment, attach
from sumo_attacks.run.config import RUN_KEYS, RunConfig, from_settings
from sumo_attacks.run.runner import RunResult, run_settings

if TYPE_CHECKING:
    from sumo_attacks.run.isolation import IsolatedRun

#: kept for callers of the first version: the run options a settings mapping may hold
RUN_OPTION_KEYS = RUN_KEYS


def load(settings: Mapping[str, Any]) -> RunConfig:
    """The validated RunConfig of a settings mapping (nothing is run)."""
    return from_settings(settings)


def run(settings: Mapping[str, Any], out_dir: Path, *, isolated: bool = False) -> RunResult | IsolatedRun:
    """Run one experiment into out_dir; `devices`, `detection`, `mitigation` (true/false) switch
    on SUMO's SSM and energy devices, the detectors and the mitigation of docs/beyond.md.

    `isolated=True` runs it in a child process, as the CLI does (sumo_attacks/run/isolation.py): a
    SUMO crash (a segmentation fault, an abort) is then a SimulationError here instead of the end
    of the calling process, and the run folder is left as it was. The result has the same fields
    (an `IsolatedRun`). The child's log messages are logged in this process, by the logger that made
    them, so they reach the caller's handlers. Where the caller has loaded libsumo, the child comes
    from multiprocessing's forkserver, which imports the calling script again: start such runs
    under `if __name__ == "__main__":`."""
    if not isinstance(isolated, bool):
        raise ConfigError("api.run", "isolated", f"expected True or False, got {isolated!r}")
    if not isinstance(out_dir, (str, PathLike)) or not str(out_dir).strip():
        # Path("") is the current folder: the run would be published into it
        raise ConfigError("api.run", "out_dir", f"expected the path of the output folder, got {out_dir!r}")
    if isolated:
        from sumo_attacks.run.isolation import run_isolated

        return run_isolated(from_settings(settings), Path(out_dir))
    return run_settings(settings, Path(out_dir))


__all__ = ["load", "run", "attach", "Attachment", "RunConfig", "RunResult", "RUN_OPTION_KEYS"]
