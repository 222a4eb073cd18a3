"""A run in its own process (sumo_attacks/run/isolation.py) logs its messages in the caller's process.

The child's warnings reach the caller's own logging handlers once, whether the child was forked
(the caller had not loaded libsumo) or started by the forkserver (it had), and nothing is written
by the handlers a forked child inherited. A script that starts a run at import time under the
forkserver is told to guard it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.sumo

ROOT = Path(__file__).resolve().parents[1]
MESSAGE = "asks SUMO for an FCD output"  # run/sources.py, in the child: the user's FCD is replaced under --fcd-scope attacked

CALLER = textwrap.dedent(
    """
    import io, json, logging, sys
    if sys.argv[3] == "libsumo":
        import libsumo  # a caller holding libsumo: the run's child comes from the forkserver

    def main():
        captured = io.StringIO()
        handler = logging.StreamHandler(captured)
        handler.setFormatter(logging.Formatter("%(name)s|%(levelname)s|%(message)s"))
        logging.getLogger().addHandler(handler)
        from sumo_attacks import api
        from sumo_attacks.run import isolation

        api.run({"sumocfg": sys.argv[1], "attack": "ba", "targets": "fraction:0.3", "seed": 1, "window": "5:25",
                 "fcd_scope": "attacked", "sumo_args": ["--end", "30"]}, sys.argv[2], isolated=True)
        print(json.dumps({"captured": captured.getvalue(), "method": isolation._context().get_start_method()}))

    if sys.argv[4] == "guarded":
        if __name__ == "__main__":
            main()
    else:
        main()
    """
)


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


@pytest.fixture(scope="module")
def with_users_fcd(grid, tmp_path_factory) -> Path:
    """The grid's sumocfg with an FCD output of the user's own."""
    cfg = tmp_path_factory.mktemp("users-fcd") / "with-fcd.sumocfg"
    text = grid.read_text().replace('value="grid.', f'value="{grid.parent}/grid.')
    cfg.write_text(text.replace("</configuration>", '  <output><fcd-output value="mine.xml"/></output>\n</configuration>'))
    return cfg


def _call(tmp_path: Path, cfg: Path, holder: str, guard: str = "guarded") -> subprocess.CompletedProcess:
    script = tmp_path / "caller.py"
    script.write_text(CALLER)
    return subprocess.run([sys.executable, str(script), str(cfg), str(tmp_path / "out"), holder, guard], cwd=tmp_path,
                          env=_env(), capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("holder, method", [("nothing", "fork"), ("libsumo", "forkserver")])
def test_the_childs_warning_reaches_the_callers_handler_once(tmp_path, with_users_fcd, holder, method):
    done = _call(tmp_path, with_users_fcd, holder)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["method"] == method
    lines = [line for line in report["captured"].splitlines() if MESSAGE in line]
    assert len(lines) == 1, report["captured"]
    assert lines[0].startswith("sumo_attacks.run.sources|WARNING|") and str(with_users_fcd) in lines[0]
    assert MESSAGE not in done.stderr  # no handler of the child's wrote it there (nor Python's last resort)
    assert (tmp_path / "out" / "run.json").is_file()


def test_an_unguarded_script_under_the_forkserver_is_told_to_guard_its_runs(tmp_path, with_users_fcd):
    done = _call(tmp_path, with_users_fcd, "libsumo", guard="unguarded")
    assert done.returncode == 1
    last = done.stderr.strip().splitlines()[-1]
    assert 'put them under `if __name__ == "__main__":`' in last, done.stderr
    assert not (tmp_path / "out" / "run.json").exists()
