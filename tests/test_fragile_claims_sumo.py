"""Claims that sit within 0.5 s of an attack window's edge are pinned to their golden collision times.

The README's "DPDA 6 s collides in Scenario IV, EV" rests on a collision 42 ms before the window
closes (89.958 s, window 60-90 s): a small change of the inputs (the HDV decel 2.0 -> 2.2 m/s^2 in
data/idm_parameters.toml) moves it past the window and the claim with it. The fragile runs are
found from the goldens themselves (tests/golden/ring/plain/*/collisions.csv), so a new golden near
an edge is pinned too; each is run again and must collide at its golden time, on the same side of
the edge.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_attacks import api
from sumo_attacks.campaigns.experiments import paper_experiments
from sumo_attacks.run.scenario import load_scenario

pytestmark = pytest.mark.sumo

GOLDEN = Path(__file__).parent / "golden" / "ring" / "plain"
FRAGILE_MARGIN_S = 0.5  # a first collision this close to an attack window edge flips its claim easily [s]


def _first_collision(run_id: str) -> tuple[float, str, str] | None:
    rows = (GOLDEN / run_id / "collisions.csv").read_text().splitlines()[1:2]
    if not rows:
        return None
    t, collider, victim = rows[0].split(",")[:3]
    return float(t), collider, victim


def _window(experiment) -> tuple[float, float]:
    return tuple(load_scenario(f"paper-{experiment.scenario}").attack.window_s)


def fragile_cases() -> list:
    out = []
    for e in paper_experiments():
        first = _first_collision(e.id)
        if first is not None and min(abs(first[0] - edge) for edge in _window(e)) < FRAGILE_MARGIN_S:
            out.append(e)
    return out


CASES = fragile_cases()


def test_the_readme_claim_is_among_the_fragile_ones():
    ids = {e.id for e in CASES}
    assert "dpda-6s_IV_ev" in ids  # 89.958 s in a 60-90 s window
    (dpda,) = [e for e in CASES if e.id == "dpda-6s_IV_ev"]
    assert _window(dpda)[1] - _first_collision(dpda.id)[0] == pytest.approx(0.042, abs=1e-9)


@pytest.mark.parametrize("experiment", CASES, ids=lambda e: e.id)
def test_fragile_collision_stays_at_its_golden_time(experiment, tmp_path):
    want_t, want_collider, want_victim = _first_collision(experiment.id)
    result = api.run(experiment.settings(), tmp_path / "run")
    assert result.first_collision_s is not None, f"{experiment.id}: no collision any more (golden {want_t:.3f} s)"
    first = result.collisions[0]
    assert (first.collider, first.victim) == (want_collider, want_victim)
    # SUMO keeps whole milliseconds: the same collision is the same millisecond
    assert result.first_collision_s == pytest.approx(want_t, abs=5e-4), (
        f"{experiment.id}: first collision {result.first_collision_s:.3f} s, golden {want_t:.3f} s")
    start, end = _window(experiment)
    assert (start <= result.first_collision_s < end) == (start <= want_t < end)  # same side of the window edge
