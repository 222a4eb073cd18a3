"""Compare every golden file of tests/golden/ring/ with a fresh full reproduction (for developers; not a test).

    python tools/check_golden.py [--workers 2] [--out DIR] [--no-plain]

Runs the whole `reproduce` (every family, scenario and powertrain, mitigated twins where they
collided) into a temporary folder (or --out), and every experiment once more as a plain run
(`run_settings` with no devices, detection or mitigation), then compares byte for byte:
reproduce/<id>/ with DIR/runs/<id>/, mitigated/<id>/ with DIR/mitigated/<id>/ and plain/<id>/
with DIR/plain/<id>/. Prints each difference (the first differing line) and exits 1 if any.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from sumo_attacks.campaigns.executors import make_executor
from sumo_attacks.campaigns.experiments import paper_experiments
from sumo_attacks.campaigns.reproduce import ExperimentTask, default_workers, failed_job, reproduce, run_job

GOLDEN = Path(__file__).resolve().parent.parent / "tests" / "golden" / "ring"
#: golden folder -> the folder of the fresh outputs under DIR
SETS = {"reproduce": "runs", "mitigated": "mitigated", "plain": "plain"}


def first_difference(want: Path, got: Path) -> str:
    a = want.read_text(encoding="utf-8").splitlines()
    b = got.read_text(encoding="utf-8").splitlines()
    for i, (x, y) in enumerate(zip(a, b), 1):
        if x != y:
            return f"line {i}: golden {x!r}, now {y!r}"
    return f"{len(a)} lines in the golden file, {len(b)} now"


def compare(out: Path, sets) -> list[str]:
    problems = []
    for golden_set in sets:
        for want in sorted((GOLDEN / golden_set).rglob("*")):
            if not want.is_file():
                continue
            rel = want.relative_to(GOLDEN / golden_set)
            got = out / SETS[golden_set] / rel
            if not got.is_file():
                problems.append(f"{golden_set}/{rel}: missing ({got})")
            elif got.read_bytes() != want.read_bytes():
                problems.append(f"{golden_set}/{rel}: {first_difference(want, got)}")
    return problems


def run_plain(out: Path, workers: int) -> list[str]:
    experiments = paper_experiments()
    tasks = [ExperimentTask(e.id, str(out / "plain" / e.id), e.settings()) for e in experiments]
    with make_executor("local", workers, run_job, failed_job) as engine:
        return [f"plain/{r.id}: {r.error}" for r in engine.map_unordered(tasks) if r.error]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=default_workers(), metavar="N")
    p.add_argument("--out", type=Path, metavar="DIR", help="keep the outputs here (default: a temporary folder, removed)")
    p.add_argument("--no-plain", action="store_true", help="skip the plain runs (golden plain/)")
    args = p.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="check-golden-"))
    try:
        result = reproduce(out, workers=args.workers, figures=False, progress=True)
        problems = [f"runs/{r.id}: {r.error}" for r in result.failed + [m for m in result.mitigated if m.error]]
        sets = ["reproduce", "mitigated"]
        if not args.no_plain:
            problems += run_plain(out, args.workers)
            sets.append("plain")
        problems += compare(out, sets)
    finally:
        if args.out is None:
            shutil.rmtree(out, ignore_errors=True)
    for line in problems:
        print(line)
    checked = sum(1 for s in sets for f in (GOLDEN / s).rglob("*") if f.is_file())
    print(f"{checked} golden files checked: {'all identical' if not problems else f'{len(problems)} problems'}")
    return 1 if problems else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # Ctrl-C: one line, as the CLI does (the temporary folder is removed above)
        sys.stderr.write("check_golden: interrupted\n")
        sys.exit(130)
