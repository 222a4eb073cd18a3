"""Fidelity with SUMO's randomness on: a taken-over vehicle keeps its speedFactor once, and dawdles as
its Krauss model would (`truth` against plain SUMO on a single-lane road, free flow, 0.5 s steps).

Both failed before: the speed cap multiplied TraCI's allowed speed, which already holds the
speedFactor, by the speedFactor again (a car of factor 0.8 drove at 0.64 of the limit), and a
commanded vehicle never dawdled (sigma 0.5: the taken-over cars drove 1.1 % faster than plain SUMO's).
"""

from __future__ import annotations

import statistics
from collections import defaultdict
from pathlib import Path

import pytest

from generated_nets import write_straight_road, write_sumocfg
from sumo_attacks.run.runner import run_settings
from sumo_attacks.sumo.fcd import iter_fcd

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def road(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("road")
    write_straight_road(d)
    return d


def _cfg(road: Path, name: str, vtype: str, vehs_per_hour: int, flow_end_s: float, end_s: float) -> Path:
    d = road / name
    d.mkdir()
    (d / "r.rou.xml").write_text(f'<routes><vType id="car" accel="2.6" decel="4.5" maxSpeed="33" {vtype}/>'
                                 f'<flow id="f" type="car" begin="0" end="{flow_end_s:g}" vehsPerHour="{vehs_per_hour}" '
                                 'from="AB" to="AB" departSpeed="max"/></routes>')
    return write_sumocfg(d, str(road / "r.net.xml"), "r.rou.xml", end_s)


def _pair(cfg: Path, out: Path, window: str):
    common = {"sumocfg": str(cfg), "targets": "type:car", "window": window, "seed": 3}
    return run_settings({**common, "attack": "none"}, out / "plain"), run_settings({**common, "attack": "truth", "command_truth": True}, out / "truth")


def _speeds(fcd: Path, after_s: float) -> dict[str, list[float]]:
    by_vehicle = defaultdict(list)
    for s in iter_fcd(fcd):
        if s.time_s >= after_s:
            by_vehicle[s.vehicle_id].append(s.speed_mps)
    return by_vehicle


def test_a_taken_over_car_keeps_its_speed_factor_once(road, tmp_path):
    """speedFactor 0.8, no randomness: the taken-over cars drive plain SUMO's trajectories (24 m/s)."""
    cfg = _cfg(road, "factor", 'sigma="0" speedFactor="0.8" speedDev="0"', 600, 60, 120)
    plain, truth = _pair(cfg, tmp_path, "0:120")
    assert len(truth.attacked) >= 8
    a, b = _speeds(plain.out_dir / "fcd.csv", 0.0), _speeds(truth.out_dir / "fcd.csv", 0.0)
    assert set(a) == set(b)
    worst = max(abs(x - y) for vid in a for x, y in zip(a[vid], b[vid], strict=True))
    assert worst <= 1e-6, worst
    assert max(max(v) for v in b.values()) == pytest.approx(24.0, abs=1e-6)


def test_a_taken_over_krauss_car_dawdles_like_plain_sumo(road, tmp_path):
    """sigma 0.5 on a free road: the same mean speed as plain SUMO (to 0.1 %; 0.003 % measured over four
    seeds), and speeds that spread; the same seed dawdles the same way again."""
    cfg = _cfg(road, "dawdle", 'sigma="0.5" speedDev="0"', 900, 240, 300)
    plain, truth = _pair(cfg, tmp_path, "0:300")
    assert len(truth.attacked) >= 50
    # the cars once they have left the insertion and are on the road, to the end
    a, b = _speeds(plain.out_dir / "fcd.csv", 20.0), _speeds(truth.out_dir / "fcd.csv", 20.0)
    mean_a = statistics.fmean(x for v in a.values() for x in v)
    mean_b = statistics.fmean(x for v in b.values() for x in v)
    assert abs(mean_b - mean_a) <= 0.001 * mean_a, (mean_a, mean_b)
    assert mean_a < 29.9  # plain SUMO's cars dawdle below the 30 m/s limit
    assert statistics.pstdev(x for v in b.values() for x in v) > 0.05  # so do the taken-over ones
    assert len(plain.collisions) == len(truth.collisions) == 0
    again = run_settings({"sumocfg": str(cfg), "targets": "type:car", "window": "0:300", "seed": 3, "attack": "truth",
                          "command_truth": True}, tmp_path / "again")
    assert (again.out_dir / "fcd.csv").read_bytes() == (truth.out_dir / "fcd.csv").read_bytes()
