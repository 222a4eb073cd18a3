"""Rerun a finished run from its run.json and compare the outputs byte for byte.

run.json holds the run's RunConfig (`run_config`, sumo_attacks/run/config.py), which
`RunConfig.from_record` reads back into the same config: the resolved scenario or the .sumocfg
with its extra SUMO options, the attack plan (attack, parameters, targets, resolved windows,
seed, follow model), the outputs and the instruments. That is all a rerun needs (the user's SUMO
files are read again, from the folder the run ran in, run.json's `cwd`: they must not have
changed). The rerun goes into a fresh folder, never over the
original, and `metrics.csv` and `collisions.csv` must come out byte-identical (a file the
original run did not write, e.g. metrics.csv of a run without FCD, is not compared). A run with
SUMO's devices, the detectors or the mitigation recorded them in run.json (`devices`,
`controllers`); the rerun applies them again, and their CSVs are compared too. The versions of
SUMO's packages and pyarrow the run recorded (`package_versions`) are compared with the rerun's,
and the report names every one that changed (a likely reason for outputs that differ).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run import isolation
from sumo_attacks.run.config import RunConfig

#: the outputs a rerun must reproduce exactly (the last four only from runs with SUMO's devices,
#: detection or mitigation, docs/beyond.md)
COMPARED_FILES = ("metrics.csv", "collisions.csv", "energy.csv", "detection.csv", "detection_summary.csv", "mitigation.csv",
                  "severity.csv", "platoon.csv", "fallback.csv")
BACKENDS = ("libsumo", "traci")


@dataclass(frozen=True)
class RerunReport:
    original: Path
    rerun: Path
    compared: tuple[str, ...]
    differing: tuple[str, ...]
    sumo_version_then: str
    sumo_version_now: str
    #: run.json's `package_versions` (SUMO's four packages and pyarrow), of the run and of the rerun
    package_versions_then: dict = field(default_factory=dict)
    package_versions_now: dict = field(default_factory=dict)

    @property
    def identical(self) -> bool:
        return not self.differing

    @property
    def version_changes(self) -> tuple[str, ...]:
        """'libsumo 1.27.0 then, 1.28.0 now' for every package whose version differs (a run
        recorded before run.json had `package_versions` has nothing to compare)."""
        if not self.package_versions_then:
            return ()
        names = sorted(set(self.package_versions_then) | set(self.package_versions_now))
        return tuple(f"{n} {self.package_versions_then.get(n)} then, {self.package_versions_now.get(n)} now"
                     for n in names if self.package_versions_then.get(n) != self.package_versions_now.get(n))


def read_record(run_dir: Path) -> dict:
    """The run.json of a finished run, checked for what a rerun needs."""
    run_dir = Path(run_dir)
    path = run_dir / "run.json"
    if not run_dir.is_dir():
        raise ConfigError(str(run_dir), "", "not a folder (expected a run's output folder)")
    if not path.is_file():
        raise ConfigError(str(run_dir), "run.json", "missing: not a finished run (run.json is written last)")
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), "", f"cannot be read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(str(path), "", f"not valid JSON ({exc})") from None
    except RecursionError:  # before: a traceback
        raise ConfigError(str(path), "", "not valid JSON (nested too deep)") from None
    if not isinstance(record, dict):
        raise ConfigError(str(path), "", "expected a JSON object")
    status = record.get("status", "ok")
    if status != "ok":
        raise ConfigError(str(path), "status", f"the run did not succeed ({status!r}): there are no outputs to compare")
    if not isinstance(record.get("run_config"), dict):
        raise ConfigError(str(path), "run_config", "missing or not an object (the run's description)")
    if not isinstance(record.get("package_versions", {}), dict):
        raise ConfigError(str(path), "package_versions", "expected an object (package name -> version)")
    backend = record.get("backend", "libsumo")
    if backend not in BACKENDS:
        raise ConfigError(str(path), "backend", f"expected one of {', '.join(BACKENDS)}, got {backend!r}")
    return record


def config_of(record: dict, source: str):
    """The RunConfig a run.json describes (its `run_config` block, validated again)."""
    return RunConfig.from_record(record["run_config"], source)


def run_folder_of(record: dict, config, source: str) -> Path | None:
    """The working folder a --sumocfg run ran in (run.json `cwd`), where its relative paths (the
    .sumocfg, files named after `--`) are read again; None for a ring run or an older run.json."""
    cwd = record.get("cwd")
    if config.is_ring or cwd is None:
        return None
    if not isinstance(cwd, str) or not cwd:
        raise ConfigError(source, "cwd", f"expected the run's working folder as a string, got {cwd!r}")
    if not Path(cwd).is_dir():
        if Path(config.sumocfg).is_absolute():
            return None  # read from here (a relative path after `--` then too)
        raise ConfigError(source, "cwd", f"the run's working folder {cwd} is gone: its relative paths "
                          f"({config.sumocfg}) cannot be found (rerun from a copy of it)")
    return Path(cwd)


def fresh_folder(run_dir: Path) -> Path:
    """DIR.rerun, or DIR.rerun-2, -3, ... when taken."""
    run_dir = Path(run_dir)
    candidate = run_dir.with_name(f"{run_dir.name}.rerun")
    n = 2
    while candidate.exists():
        candidate = run_dir.with_name(f"{run_dir.name}.rerun-{n}")
        n += 1
    return candidate


def differing_files(a: Path, b: Path, names: tuple[str, ...] = COMPARED_FILES) -> tuple[str, ...]:
    """The names whose bytes differ between folders a and b (a file missing on one side differs)."""
    out = []
    for name in names:
        fa, fb = Path(a) / name, Path(b) / name
        if not fa.is_file() and not fb.is_file():
            continue
        if not (fa.is_file() and fb.is_file()) or fa.read_bytes() != fb.read_bytes():
            out.append(name)
    return tuple(out)


def rerun(run_dir: Path, out_dir: Path | None = None, backend: str | None = None) -> RerunReport:
    """Run again what run_dir/run.json describes, into a fresh folder, and compare the outputs."""
    run_dir = Path(run_dir)
    record = read_record(run_dir)
    source = str(run_dir / "run.json")
    config = config_of(record, source)
    backend = backend or config.backend
    if backend not in BACKENDS:
        raise ConfigError("--backend", str(backend), f"expected one of {', '.join(BACKENDS)}")
    if out_dir is None:
        out_dir = fresh_folder(run_dir)
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise ConfigError("--out", str(out_dir), "exists and is not an empty folder (a rerun goes into a fresh one)")
    if out_dir.resolve() == run_dir.resolve():
        raise ConfigError("--out", str(out_dir), "is the original run's folder")
    workdir = run_folder_of(record, config, source)
    try:
        result = isolation.run_isolated(config.replace(backend=backend, gui=False), out_dir, workdir=workdir)
    except ConfigError as exc:  # the run's own checks name the option (--targets, schedule): say it came from run.json
        if exc.source in (source, str(out_dir)) or exc.source.startswith("--out"):
            raise
        named = f"{exc.source}: {exc.field}" if exc.source and exc.field else (exc.source or exc.field)
        raise ConfigError(source, f"run_config ({named})", exc.problem) from None
    return RerunReport(
        original=run_dir,
        rerun=result.out_dir,
        compared=tuple(n for n in COMPARED_FILES if (run_dir / n).is_file() or (result.out_dir / n).is_file()),
        differing=differing_files(run_dir, result.out_dir),
        sumo_version_then=str(record.get("sumo_version", "")),
        sumo_version_now=str(result.summary.get("sumo_version", "")),
        package_versions_then=dict(record.get("package_versions") or {}),
        package_versions_now=dict(result.summary.get("package_versions") or {}),
    )
