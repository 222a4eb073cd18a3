"""`sumo-attacks study detection --out DIR`: the detectors' F1 per attack type and the severity histogram (issue 16, item 4).

Runs, with `--messages veremi-gz` (`--logs`), every chosen attack family on the paper's ring scenarios (both
powertrains) and on a generated `--sumocfg` network (a netgenerate traffic-light grid with
randomTrips demand, built in DIR/network/ from `--net-seed`), one run per seed; then scores the
three detectors on the pooled logs of each (network, family) exactly as `sumo-attacks detect`
does (sumo_attacks/run/message_log.py) and counts the runs per severity class. On both networks
a control family, `truth-control` (the `truth` attack: the same vehicles taken over in the same
window, fed the truth), measures what the takeover alone does and gives negatives from the same
situations: on the grid only taken-over vehicles log messages, all inside the window, so an
attack's own logs hold no genuine record (rows `<network>+control` pool each attack's logs with
the control's).

Outputs (sumo_attacks/reports/detection_study.py): DIR/f1.csv, DIR/severity.csv, DIR/runs.csv,
DIR/scores/<network>_<family>/scores.csv, DIR/study.md, DIR/detection_study.png; the runs in
DIR/runs/<id>/, their message logs gzip-compressed (`--logs keep`: plain JSON; `--logs drop`: removed
once scored). Top-level imports: the stdlib and sumo_attacks.core only (the CLI starts light).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

from sumo_attacks.core.errors import ConfigError, SimulationError

#: the paper's six attacks (the families of its tables) and the position offset VeReMi scores best on
DEFAULT_FAMILIES = ("dpda-6s", "pa", "fa", "ba", "ava", "ma-9s", "offset-gap")
DEFAULT_SCENARIOS = ("I", "II", "III", "IV")
DEFAULT_POWERTRAINS = ("ev", "ice")
DEFAULT_SEEDS = (1, 2, 3)
#: the control family of the sumocfg network: taken over, fed the truth (its messages are the negatives there)
CONTROL_FAMILY = "truth-control"
QUICK = {"scenarios": ("IV",), "powertrains": ("ev",), "families": ("dpda-6s", "pa"), "seeds": (1,),
         "grid": 3, "grid_end_s": 80.0}

#: the runs' message logs after scoring: gzip-compressed JSON (--messages veremi-gz), plain JSON, none
LOG_MODES = ("gzip", "keep", "drop")

GRID_BLOCK_M = 200.0  # [m] netgenerate --grid.length
GRID_STEP_S = 0.1  # [s] step length of the grid runs
GRID_PERIOD_S = 1.0  # [s] randomTrips insertion period
GRID_TARGET_FRACTION = 0.2  # of the vehicles in the network when the window opens


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenarios", metavar="LIST", help=f"ring scenarios, comma-separated (default: {','.join(DEFAULT_SCENARIOS)})")
    p.add_argument("--powertrains", metavar="LIST", help=f"ring powertrains (default: {','.join(DEFAULT_POWERTRAINS)})")
    p.add_argument("--families", metavar="LIST",
                   help=f"attack families of the catalog (default: {','.join(DEFAULT_FAMILIES)}; any family key of sumo_attacks/campaigns/experiments.py)")
    p.add_argument("--seeds", metavar="LIST", help=f"seeds of the grid runs (targets and SUMO; default: {','.join(map(str, DEFAULT_SEEDS))})")
    p.add_argument("--grid", type=int, metavar="N", help="grid junctions per side (default: 4)")
    p.add_argument("--grid-end", type=float, metavar="S", dest="grid_end_s", help="simulated seconds of a grid run (default: 200)")
    p.add_argument("--net-seed", type=int, default=42, metavar="N", help="seed of netgenerate and randomTrips (default: 42)")
    p.add_argument("--no-grid", action="store_true", help="ring runs only")
    p.add_argument("--logs", choices=LOG_MODES, default="gzip",
                   help="what DIR/runs/*/messages/ keeps after scoring: the logs gzip-compressed (default; "
                        "`sumo-attacks detect` reads them), plain JSON as VeReMi ships it, or nothing")
    p.add_argument("--quick", action="store_true",
                   help="a small version: DPDA 6 s, PA and the control, each once in Scenario IV (EV) and once 80 s on a 3x3 grid")


def _list(text: str | None, default: tuple, option: str, known: tuple | None = None, cast=str) -> tuple:
    if text is None:
        return default
    items = [x.strip() for x in str(text).split(",") if x.strip()]
    if not items:
        raise ConfigError(option, str(text), "expected a comma-separated list")
    try:
        values = tuple(cast(x) for x in items)
    except ValueError:
        raise ConfigError(option, str(text), f"expected a comma-separated list of {cast.__name__} values") from None
    if known is not None:
        for v in values:
            if v not in known:
                raise ConfigError(option, str(v), f"unknown; expected one of {', '.join(map(str, known))}")
    if len(set(values)) != len(values):
        raise ConfigError(option, str(text), "a value is given twice")
    return values


def catalog() -> dict:
    """Family key -> Family: the paper's, the alternative readings and the V2X families."""
    from sumo_attacks.campaigns.experiments import V2X_FAMILIES, families

    return {f.key: f for f in families() + V2X_FAMILIES}


def options(args: argparse.Namespace):
    """The checked choices of one study (bad input: ConfigError naming the option)."""
    from sumo_attacks.campaigns.experiments import POWERTRAINS, SCENARIOS

    quick = QUICK if args.quick else {}
    known = tuple(catalog())
    chosen = {
        "scenarios": _list(args.scenarios, quick.get("scenarios", DEFAULT_SCENARIOS), "--scenarios", SCENARIOS),
        "powertrains": _list(args.powertrains, quick.get("powertrains", DEFAULT_POWERTRAINS), "--powertrains", POWERTRAINS),
        "families": _list(args.families, quick.get("families", DEFAULT_FAMILIES), "--families", known),
        "seeds": _list(args.seeds, quick.get("seeds", DEFAULT_SEEDS), "--seeds", cast=int),
        "grid": args.grid if args.grid is not None else quick.get("grid", 4),
        "grid_end_s": args.grid_end_s if args.grid_end_s is not None else quick.get("grid_end_s", 200.0),
    }
    if "baseline" in chosen["families"]:
        raise ConfigError("--families", "baseline", "the study scores attacks; the baseline has no attacked message")
    if not 2 <= chosen["grid"] <= 10:
        raise ConfigError("--grid", str(chosen["grid"]), "expected 2 to 10 junctions per side")
    if not 40.0 <= chosen["grid_end_s"] <= 3600.0:
        raise ConfigError("--grid-end", f"{chosen['grid_end_s']:g}", "expected 40 to 3600 s")
    if any(not 0 <= s < 2**31 for s in chosen["seeds"]):
        raise ConfigError("--seeds", str(args.seeds), "expected whole numbers from 0 to 2^31 - 1 (SUMO's --seed)")
    if not 0 <= args.net_seed < 2**31:  # before: -1 went to netgenerate and randomTrips
        raise ConfigError("--net-seed", str(args.net_seed), "expected a whole number from 0 to 2^31 - 1")
    return chosen


def build_grid(folder: Path, grid: int, end_s: float, net_seed: int) -> Path:
    """A netgenerate traffic-light grid with randomTrips demand and its .sumocfg, in `folder`."""
    import sumolib
    from sumolib import checkBinary

    folder.mkdir(parents=True, exist_ok=True)
    random_trips = Path(sumolib.__file__).resolve().parent.parent / "sumo" / "tools" / "randomTrips.py"
    for cmd in ([checkBinary("netgenerate"), "--grid", "--grid.number", str(grid), "--grid.length", f"{GRID_BLOCK_M:g}",
                 "--default.lanenumber", "1", "--tls.guess", "true", "--seed", str(net_seed), "-o", "grid.net.xml"],
                [sys.executable, str(random_trips), "-n", "grid.net.xml", "-o", "trips.xml", "-r", "routes.rou.xml",
                 "-b", "0", "-e", f"{end_s:g}", "-p", f"{GRID_PERIOD_S:g}", "--seed", str(net_seed), "--fringe-factor", "5",
                 "--validate"]):
        done = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no message"])[-1]
            raise SimulationError(f"building the study's grid in {folder}: {Path(cmd[1] if cmd[0] == sys.executable else cmd[0]).name} "
                                  f"failed (exit {done.returncode}): {last}")
    cfg = folder / "grid.sumocfg"
    cfg.write_text(f"""<configuration>
  <input><net-file value="grid.net.xml"/><route-files value="routes.rou.xml"/></input>
  <time><begin value="0"/><end value="{end_s:g}"/><step-length value="{GRID_STEP_S:g}"/></time>
  <report><no-step-log value="true"/><no-warnings value="true"/></report>
</configuration>
""", encoding="utf-8")
    return cfg


def grid_window(end_s: float) -> str:
    """The attack window of a grid run: its middle half (traffic has built up, and has time to react)."""
    return f"{end_s * 0.25:g}:{end_s * 0.75:g}"


def tasks(chosen: dict, out_dir: Path, cfg: Path | None, log_mode: str = "gzip"):
    """(ExperimentTask, StudyRun) pairs of every run of the study."""
    from sumo_attacks.campaigns.experiments import Experiment, Family
    from sumo_attacks.campaigns.reproduce import ExperimentTask
    from sumo_attacks.reports.detection_study import StudyRun

    out = []
    logs = {"messages": "veremi" if log_mode == "keep" else "veremi-gz", "fcd": "drop"}
    control = Family(CONTROL_FAMILY, "truth", (), "Control (taken over, fed the truth)", paper=False)
    families = [catalog()[k] for k in chosen["families"]] + [control]
    for fam in families:
        for scenario in chosen["scenarios"]:
            for pt in chosen["powertrains"]:
                e = Experiment(fam, scenario, pt)
                rid = f"ring_{e.id}"
                folder = out_dir / "runs" / rid
                out.append((ExperimentTask(rid, str(folder), {**e.settings(), **logs}),
                            StudyRun(rid, "ring", fam.key, fam.attack, fam.label, str(folder), scenario=scenario, powertrain=pt,
                                     compare=fam is not control)))
    if cfg is not None:
        for fam in families:
            for seed in chosen["seeds"]:
                rid = f"grid_{fam.key}_s{seed}"
                folder = out_dir / "runs" / rid
                settings = {"sumocfg": str(cfg), "attack": fam.attack, **fam.params_dict, "seed": seed,
                            "targets": f"fraction:{GRID_TARGET_FRACTION:g}", "window": grid_window(chosen["grid_end_s"]), **logs}
                out.append((ExperimentTask(rid, str(folder), settings),
                            StudyRun(rid, "grid", fam.key, fam.attack, fam.label, str(folder), seed=seed,
                                     compare=fam is not control)))
    return out


def run(args: argparse.Namespace) -> int:
    """The whole study into args.out; 0 when every run finished, 1 when some failed (tables from the rest)."""
    from tqdm import tqdm

    from concurrent.futures import ProcessPoolExecutor

    from sumo_attacks.campaigns.executors import make_executor, mp_context
    from sumo_attacks.campaigns.progress import show_progress
    from sumo_attacks.campaigns.reproduce import failed_job, run_job
    from sumo_attacks.reports.detection_study import write_study
    from sumo_attacks.run.messages import MESSAGES_DIR

    started = time.perf_counter()
    chosen = options(args)
    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("--out", str(out_dir), "exists and is not a folder")
    cfg = None if args.no_grid else build_grid(out_dir / "network", chosen["grid"], chosen["grid_end_s"], args.net_seed)
    pairs = tasks(chosen, out_dir, cfg, args.logs)
    by_id = {t.id: r for t, r in pairs}
    engine = make_executor("local", min(args.workers, len(pairs)), run_job, failed_job, None, args.run_timeout)
    bar = tqdm(total=len(pairs), desc="study detection", unit="run", file=sys.stderr,
               disable=not show_progress(not args.no_progress), dynamic_ncols=True)
    try:
        with engine:
            for rec in engine.map_unordered([t for t, _ in pairs]):
                by_id[rec.id] = by_id[rec.id].with_error(rec.error)
                bar.update(1)
    finally:
        bar.close()
    runs = [by_id[t.id] for t, _ in pairs]
    command = "sumo-attacks study detection " + " ".join(_argv_of(args))
    grid = None if cfg is None else {
        "grid": chosen["grid"], "end_s": chosen["grid_end_s"], "net_seed": args.net_seed, "window": grid_window(chosen["grid_end_s"]),
        "target_fraction": GRID_TARGET_FRACTION, "step_s": GRID_STEP_S, "period_s": GRID_PERIOD_S, "block_m": GRID_BLOCK_M}
    if args.workers > 1:  # the groups are scored in parallel, as the runs were
        with ProcessPoolExecutor(max_workers=args.workers, mp_context=mp_context()) as pool:
            written = write_study(out_dir, runs, command, time.perf_counter() - started, grid=grid, map_fn=pool.map)
    else:
        written = write_study(out_dir, runs, command, time.perf_counter() - started, grid=grid)
    if args.logs == "drop":  # scored: the logs are not needed any more
        for r in runs:
            shutil.rmtree(Path(r.run_dir) / MESSAGES_DIR, ignore_errors=True)
    failed = [r for r in runs if r.error]
    print(f"{len(runs) - len(failed)} of {len(runs)} runs; {written['study']}")
    for r in failed:
        print(f"failed: {r.id}: {r.error}", file=sys.stderr)
    return 1 if failed else 0


def _argv_of(args: argparse.Namespace) -> list[str]:
    """The study's own options as given (for study.md)."""
    out = ["--out", str(args.out), "--workers", str(args.workers)]
    for name, flag in (("scenarios", "--scenarios"), ("powertrains", "--powertrains"), ("families", "--families"),
                       ("seeds", "--seeds"), ("grid", "--grid"), ("grid_end_s", "--grid-end")):
        value = getattr(args, name)
        if value is not None:
            out += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    if args.net_seed != 42:
        out += ["--net-seed", str(args.net_seed)]
    if args.logs != "gzip":
        out += ["--logs", args.logs]
    out += [flag for flag, on in (("--no-grid", args.no_grid), ("--quick", args.quick)) if on]
    return out
