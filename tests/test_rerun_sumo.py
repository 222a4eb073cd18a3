"""Reproducibility: the same configuration and seed give byte-identical metrics.csv and
collisions.csv, on libsumo and on traci, and `sumo-attacks rerun DIR` checks it from run.json."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from sumo_attacks.cli import main

pytestmark = pytest.mark.sumo

#: a short attacked run that collides (so collisions.csv has rows to compare)
RUN_ARGS = [
    "run", "paper-IV", "--attack", "dpda", "--set", "delay_s=6",
    "--set", "simulation.duration_s=100", "--set", "phases.post=[90.0, 100.0]",
]
COMPARED = ("metrics.csv", "collisions.csv")


def _run(out: Path, *extra: str) -> None:
    assert main([*RUN_ARGS, *extra, "--out", str(out)]) == 0
    assert (out / "run.json").is_file()


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def original(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rerun") / "original"
    _run(out)
    rows = (out / "collisions.csv").read_text().splitlines()
    assert len(rows) >= 2, "the attacked run should collide, so collisions.csv is compared on real rows"
    return out


@pytest.mark.parametrize("backend", ["libsumo", "traci"])
def test_same_config_and_seed_give_identical_outputs(original, tmp_path, backend):
    again = tmp_path / f"again-{backend}"
    _run(again, "--backend", backend)
    for name in COMPARED:
        assert (again / name).read_bytes() == (original / name).read_bytes(), name
    assert json.loads((again / "run.json").read_text())["backend"] == backend


#: what may differ between two run.json files of the same configuration
VOLATILE_RECORD_KEYS = ("wall_time_s",)


def _without_seeds(node, seeds: list):
    """node with every "seed" value collected into seeds and replaced by None (and the volatile keys dropped)."""
    if isinstance(node, dict):
        out = {}
        for key, value in node.items():
            if key == "seed":
                seeds.append(value)
                out[key] = None
            elif key not in VOLATILE_RECORD_KEYS:
                out[key] = _without_seeds(value, seeds)
        return out
    if isinstance(node, list):
        return [_without_seeds(v, seeds) for v in node]
    return node


def test_another_seed_is_recorded_and_changes_nothing_else(original, tmp_path):
    """run.json records the seed the run used everywhere it records one (the rerun takes it from
    there), and differs from the seed-42 record in nothing else; the deterministic ring (speedDev 0,
    sigma 0) drives the same, so metrics.csv and collisions.csv are the same bytes."""
    other = tmp_path / "seed7"
    _run(other, "--seed", "7")
    record = json.loads((other / "run.json").read_text())
    assert record["seed"] == 7 and record["config"]["simulation"]["seed"] == 7
    seeds_7, seeds_42 = [], []
    rest_7 = _without_seeds(record, seeds_7)
    rest_42 = _without_seeds(json.loads((original / "run.json").read_text()), seeds_42)
    assert set(seeds_7) == {7} and set(seeds_42) == {42} and len(seeds_7) == len(seeds_42) >= 3
    assert rest_7 == rest_42
    for name in COMPARED:
        assert (other / name).read_bytes() == (original / name).read_bytes(), name


def test_run_json_holds_everything_a_rerun_needs(original):
    from sumo_attacks.run.scenario import from_dict
    from sumo_attacks.run.scenario import load_scenario

    record = json.loads((original / "run.json").read_text())
    rebuilt = from_dict(record["config"])
    direct = load_scenario("paper-IV", {"attack.name": "dpda", "delay_s": 6, "simulation.duration_s": 100,
                                        "phases.post": [90.0, 100.0]})
    for part in ("ring", "fleet", "attack", "simulation", "phases"):
        assert getattr(rebuilt, part) == getattr(direct, part), part
    assert record["backend"] in ("libsumo", "traci")


@pytest.mark.parametrize("backend", [None, "traci"])
def test_rerun_command_reproduces_into_a_fresh_folder(original, tmp_path, capsys, backend):
    run_dir = tmp_path / "run"
    shutil.copytree(original, run_dir)
    before = _snapshot(run_dir)
    argv = ["rerun", str(run_dir)] + (["--backend", backend] if backend else [])
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "identical" in out
    fresh = run_dir.with_name("run.rerun")
    assert str(fresh) in out
    for name in COMPARED:
        assert (fresh / name).read_bytes() == before[name]
    assert _snapshot(run_dir) == before  # the original is never touched
    # a second rerun does not overwrite the first one's folder
    first_rerun = _snapshot(fresh)
    assert main(["rerun", str(run_dir)]) == 0
    assert run_dir.with_name("run.rerun-2").is_dir()
    assert _snapshot(fresh) == first_rerun


@pytest.mark.parametrize("name", COMPARED)
def test_rerun_names_the_differing_file(original, tmp_path, capsys, name):
    run_dir = tmp_path / "run"
    shutil.copytree(original, run_dir)
    target = run_dir / name
    target.write_bytes(target.read_bytes().replace(b"\n", b"\r\n", 1))  # one byte of difference
    code = main(["rerun", str(run_dir), "--out", str(tmp_path / "fresh")])
    err = capsys.readouterr().err
    assert code not in (0, 2)
    lines = [line for line in err.splitlines() if line.startswith("sumo-attacks:")]
    assert len(lines) == 1
    assert name in lines[0]
    other = [n for n in COMPARED if n != name][0]
    assert other not in lines[0]
    assert "Traceback" not in err


def test_rerun_of_an_unfinished_run_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "metrics.csv").write_text("phase\n")
    assert main(["rerun", str(tmp_path / "half")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "run.json" in err[0] and "Traceback" not in err[0]


def test_rerun_revalidates_the_recorded_config(original, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(original, run_dir)
    record = json.loads((run_dir / "run.json").read_text())
    record["run_config"]["scenario"]["simulation"]["step_length_s"] = -1
    (run_dir / "run.json").write_text(json.dumps(record))
    assert main(["rerun", str(run_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "run.json" in err[0] and "simulation.step_length_s" in err[0]
    assert not run_dir.with_name("run.rerun").exists()  # refused before SUMO started


def test_rerun_refuses_a_seed_that_disagrees_with_the_config(original, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(original, run_dir)
    record = json.loads((run_dir / "run.json").read_text())
    record["run_config"]["plan"]["seed"] = record["run_config"]["plan"]["seed"] + 1
    (run_dir / "run.json").write_text(json.dumps(record))
    assert main(["rerun", str(run_dir)]) == 2
    assert "seed" in capsys.readouterr().err


def test_rerun_refuses_a_non_empty_out_folder(original, tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep.txt").write_text("mine")
    assert main(["rerun", str(original), "--out", str(taken)]) == 2
    assert "--out" in capsys.readouterr().err
    assert (taken / "keep.txt").read_text() == "mine"


def test_rerun_refuses_a_failed_run(original, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(original, run_dir)
    record = json.loads((run_dir / "run.json").read_text())
    record["status"] = "failed"
    (run_dir / "run.json").write_text(json.dumps(record))
    assert main(["rerun", str(run_dir)]) == 2
    err = capsys.readouterr().err
    assert "status" in err and "did not succeed" in err


# --------------------------------------------------------------------------- --sumocfg runs and sweep runs


@pytest.fixture(scope="module")
def ring_sumocfg(tmp_path_factory) -> Path:
    """The paper's ring as a user's own .sumocfg (bundled net, the ring's routes), 100 s."""
    from sumo_attacks.run.scenario import load_scenario
    from sumo_attacks.sumo.demand import ring_routes_xml
    from sumo_attacks.core.resources import bundled_network_path

    folder = tmp_path_factory.mktemp("sumocfg")
    scenario = load_scenario("paper-IV", {"simulation.duration_s": 100, "phases.post": [90.0, 100.0]})
    (folder / "ring.rou.xml").write_text(ring_routes_xml(scenario), encoding="utf-8")
    shutil.copyfile(bundled_network_path("ring300.net.xml"), folder / "ring300.net.xml")
    cfg = folder / "ring.sumocfg"
    cfg.write_text(
        '<configuration>\n  <input>\n    <net-file value="ring300.net.xml"/>\n    <route-files value="ring.rou.xml"/>\n'
        '  </input>\n  <time><end value="100"/><step-length value="0.033"/></time>\n'
        '  <processing><collision.action value="warn"/><collision.mingap-factor value="0"/>'
        '<default.speeddev value="0"/></processing>\n</configuration>\n',
        encoding="utf-8",
    )
    return cfg


@pytest.mark.parametrize("backend", ["libsumo", "traci"])
def test_rerun_of_a_sumocfg_run(ring_sumocfg, tmp_path, capsys, backend):
    out = tmp_path / "cfg-run"
    assert main(["run", "--sumocfg", str(ring_sumocfg), "--attack", "dpda", "--set", "delay_s=6",
                 "--targets", "ids:5,6", "--window", "60:90", "--out", str(out)]) == 0
    assert len((out / "collisions.csv").read_text().splitlines()) >= 2  # it collides: real rows to compare
    capsys.readouterr()
    assert main(["rerun", str(out), "--backend", backend, "--out", str(tmp_path / "again")]) == 0
    assert "identical" in capsys.readouterr().out
    for name in COMPARED:
        assert (tmp_path / "again" / name).read_bytes() == (out / name).read_bytes()
    # and a changed recorded parameter is noticed
    record = json.loads((out / "run.json").read_text())
    record["run_config"]["plan"]["params"]["delay_s"] = 2.0
    (out / "run.json").write_text(json.dumps(record))
    assert main(["rerun", str(out), "--out", str(tmp_path / "third")]) == 1
    assert "differs in" in capsys.readouterr().err


def test_rerun_of_a_sweep_run(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text('[base]\nscenario = "paper-IV"\nattack = "dpda"\nsimulation.duration_s = 100.0\n'
                     'phases.post = [90.0, 100.0]\n\n[grid]\ndelay_s = [6.0]\n\n[output]\nfcd = "drop"\n', encoding="utf-8")
    out = tmp_path / "sweep"
    assert main(["sweep", str(study), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    (run_dir,) = [p for p in (out / "runs").iterdir() if not p.name.startswith(".")]
    capsys.readouterr()
    assert main(["rerun", str(run_dir), "--out", str(tmp_path / "again")]) == 0
    for name in COMPARED:
        assert (tmp_path / "again" / name).read_bytes() == (run_dir / name).read_bytes()


def test_rerun_of_a_run_with_devices_and_mitigation(tmp_path, capsys):
    """run.json records the devices, the detectors and the mitigation; the rerun applies them
    again, so its device, detection and mitigation CSVs (and the collisions the mitigation
    avoids) come out byte-identical."""
    short = ["--set", "simulation.duration_s=80", "--set", "phases.post=[75.0, 80.0]", "--set", "phases.during=[60.0, 75.0]",
             "--window", "60:75"]
    mitigated, plain = tmp_path / "mitigated", tmp_path / "plain"
    assert main(["run", "paper-I", "--attack", "ba", *short, "--devices", "--mitigate", "--out", str(mitigated)]) == 0
    assert main(["run", "paper-I", "--attack", "ba", *short, "--out", str(plain)]) == 0
    # the mitigation changes the outcome, so a rerun that forgot it could not be identical
    assert len((plain / "collisions.csv").read_text().splitlines()) > 1
    assert (mitigated / "collisions.csv").read_text() != (plain / "collisions.csv").read_text()
    record = json.loads((mitigated / "run.json").read_text())
    assert record["devices"]["ssm_vehicles"] == "attacked" and record["controllers"][0]["kind"] == "mitigation"
    capsys.readouterr()
    assert main(["rerun", str(mitigated), "--out", str(tmp_path / "again")]) == 0
    out = capsys.readouterr().out
    for name in ("metrics.csv", "collisions.csv", "energy.csv", "detection.csv", "detection_summary.csv", "mitigation.csv"):
        assert name in out
        assert (tmp_path / "again" / name).read_bytes() == (mitigated / name).read_bytes(), name
    # a changed mitigation CSV is named
    target = mitigated / "mitigation.csv"
    target.write_bytes(target.read_bytes() + b"\n")
    assert main(["rerun", str(mitigated), "--out", str(tmp_path / "third")]) not in (0, 2)
    assert "mitigation.csv" in capsys.readouterr().err


@pytest.mark.parametrize(("change", "words"), [
    (lambda rc: rc["plan"].update(seed="7"), "run_config.plan: malformed (seed '7')"),  # before: ran, then "differs"
    (lambda rc: rc.update(sumo_args="--end 5"), "run_config.sumo_args: expected a list of strings"),  # before: split into characters
    (lambda rc: rc["plan"].update(targets="ids:nosuch"), "run_config (--targets: ids:nosuch): vehicle(s) nosuch not in"),
    (lambda rc: rc["plan"].update(windows_s=[[90, 60]]), "run_config (schedule: window): 90:60 is not a window"),
    (lambda rc: rc.update(backend="carrier-pigeon"), "run_config (--backend: carrier-pigeon): expected one of libsumo, traci"),
])
def test_a_tampered_sumocfg_run_json_is_one_line_naming_it(ring_sumocfg, tmp_path, capsys, change, words):
    out = tmp_path / "cfg-run"
    assert main(["run", "--sumocfg", str(ring_sumocfg), "--attack", "dpda", "--targets", "ids:5,6", "--window", "60:90",
                 "--no-fcd", "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    change(record["run_config"])
    (out / "run.json").write_text(json.dumps(record))
    capsys.readouterr()
    assert main(["rerun", str(out), "--out", str(tmp_path / "again")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"sumo-attacks: error: {out / 'run.json'}: ") and words in err, err


def test_rerun_from_another_folder_reads_the_run_relative_paths_from_the_run_folder(ring_sumocfg, tmp_path, capsys,
                                                                                     monkeypatch):
    """A run given a relative .sumocfg (and a relative file after `--`) reruns from any folder:
    run.json's `cwd` is where those paths are read again. Before, a rerun from elsewhere said the
    .sumocfg was not found."""
    folder = ring_sumocfg.parent
    (folder / "extra.add.xml").write_text('<additional><vType id="unused" accel="1"/></additional>\n', encoding="utf-8")
    out = tmp_path / "cfg-run"
    monkeypatch.chdir(folder)
    assert main(["run", "--sumocfg", ring_sumocfg.name, "--attack", "dpda", "--set", "delay_s=6", "--targets", "ids:5,6",
                 "--window", "60:90", "--no-fcd", "--out", str(out), "--", "--additional-files", "extra.add.xml"]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["cwd"] == str(folder) and record["run_config"]["sumocfg"] == ring_sumocfg.name
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    capsys.readouterr()
    assert main(["rerun", str(out), "--out", "again"]) == 0, capsys.readouterr().err
    assert "identical" in capsys.readouterr().out
    assert (elsewhere / "again" / "collisions.csv").is_file()  # a relative --out is the caller's, not the run's folder
    # a run folder that is gone: one line naming run.json's cwd
    record["cwd"] = str(tmp_path / "gone")
    (out / "run.json").write_text(json.dumps(record))
    assert main(["rerun", str(out), "--out", "third"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{out / 'run.json'}: cwd: the run's working folder" in err, err
    record["cwd"] = 5
    (out / "run.json").write_text(json.dumps(record))
    assert main(["rerun", str(out), "--out", "fourth"]) == 2
    assert "cwd: expected the run's working folder as a string" in capsys.readouterr().err
