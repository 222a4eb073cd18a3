"""The figures draw what happened: curves end at a vehicle's first contact, phase bounds are marked,
and the space-time diagram is drawn from a small hand-made FCD (asserted on the points drawn)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("matplotlib", reason="matplotlib is not installed: the figures cannot be drawn")

from sumo_attacks.reports import figures  # noqa: E402
from sumo_attacks.reports.run_folder import RunFolder  # noqa: E402
from sumo_attacks.reports.spacetime import fcd_spacetime, plot_spacetime, ring_spacetime  # noqa: E402

#: vehicle -> (edge, start pos, speed); three vehicles, 0.5 s steps over 0..4 s
VEHICLES = {"1": ("e1", 10.0, 4.0), "2": ("e0", 40.0, 6.0), "3": ("e0", 20.0, 8.0)}
CONTACT_S = 2.5  # vehicle 3 runs into vehicle 2 at 2.5 s


def write_run(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    steps = []
    for k in range(9):
        t = 0.5 * k
        rows = []
        for vid, (edge, pos, v) in VEHICLES.items():
            rows.append(f'<vehicle id="{vid}" type="{"ACC" if vid == "3" else "HDV"}" speed="{v:.2f}" pos="{pos + v * t:.2f}" '
                        f'lane="{edge}_0" leaderGap="{30.0 - 2.0 * t:.2f}" leaderID="x"/>')
        steps.append(f'<timestep time="{t:.2f}">' + "".join(rows) + "</timestep>")
    (folder / "fcd.xml").write_text("<fcd-export>" + "".join(steps) + "</fcd-export>", encoding="utf-8")
    (folder / "collisions.csv").write_text(f"time_s,collider,victim,kind\n{CONTACT_S:.6f},3,2,collision\n", encoding="utf-8")
    (folder / "run.json").write_text(json.dumps({
        "attack": {"name": "dpda"}, "window_s": [1.0, 3.0], "attacked": ["3"], "first_collision_s": CONTACT_S,
        "config": {"phases": {"pre": [0.0, 1.0], "during": [1.0, 3.0], "post": [3.0, 4.0]}, "ring": {"length_m": 300.0}},
    }), encoding="utf-8")
    return folder


def test_collided_curves_end_at_first_contact(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = RunFolder(write_run(tmp_path / "run")).series()
    assert series.contacts == {"3": CONTACT_S, "2": CONTACT_S}
    assert figures.phase_bounds(series) == [0.0, 1.0, 3.0, 4.0]
    fig, ax = plt.subplots()
    figures._panel(ax, series, series.gaps, "spacing (m)", "t")
    lines = {ln.get_label(): ln for ln in ax.lines}
    attacked = lines["veh 3 (attacked)"]  # the collider
    assert max(attacked.get_xdata()) == pytest.approx(CONTACT_S)
    drawn_ends = sorted(max(ln.get_xdata()) for ln in ax.lines if len(ln.get_xdata()) > 2)
    assert drawn_ends[:2] == pytest.approx([CONTACT_S, CONTACT_S])  # 2 and 3 stop at the contact
    assert drawn_ends[2] > CONTACT_S  # 1 never collided: it goes on
    marks = [ln for ln in ax.lines if ln.get_marker() == "X"]
    assert "first contact (curve ends)" in lines
    assert sorted(float(ln.get_xdata()[0]) for ln in marks) == pytest.approx([CONTACT_S, CONTACT_S])
    bounds = sorted(ln.get_xdata()[0] for ln in ax.lines if ln.get_linestyle() == ":")
    assert bounds == pytest.approx([0.0, 1.0, 3.0, 4.0])
    plt.close(fig)


def test_spacetime_points_are_positions_along_the_ring(tmp_path):
    run = write_run(tmp_path / "run")
    st = ring_spacetime(run, every=1)
    # vehicle 1 is on e1 (starts 75 m along the ring of four 75 m edges), 10 m + 4 m/s x t
    assert st.positions_m["1"] == pytest.approx([75.0 + 10.0 + 4.0 * 0.5 * k for k in range(9)])
    # vehicle 3 collides at 2.5 s: its points end there, with the contact at its position then
    assert st.times["3"][-1] == pytest.approx(CONTACT_S)
    assert st.contacts["3"] == pytest.approx((CONTACT_S, 20.0 + 8.0 * CONTACT_S))
    drawn = plot_spacetime([("EV", st), ("ICE", st)], tmp_path / "st.png", window_s=(1.0, 3.0))
    assert (tmp_path / "st.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pts = drawn["EV"]["points"]
    assert len(pts) == 9 + 6 + 6  # vehicle 1 all 9 samples, 2 and 3 up to 2.5 s
    assert (2.0, 85.0 + 8.0, 4.0) in [(round(t, 3), round(x, 3), round(v, 3)) for t, x, v in pts]
    assert max(t for t, x, v in pts if v == 8.0) == pytest.approx(CONTACT_S)  # nothing of vehicle 3 after contact
    contacts = [x for point in sorted(drawn["ICE"]["contacts"]) for x in point]
    assert contacts == pytest.approx([CONTACT_S, 20.0 + 8.0 * CONTACT_S, CONTACT_S, 40.0 + 6.0 * CONTACT_S])


def test_spacetime_tool_on_a_general_path(tmp_path, capsys):
    import importlib.util

    run = write_run(tmp_path / "run")
    st = fcd_spacetime(run / "fcd.xml", edges=["e1"], every=1)
    assert set(st.times) == {"1"} and st.positions_m["1"][0] == pytest.approx(10.0)  # e1 alone: offset 0
    spec = importlib.util.spec_from_file_location("spacetime_tool", Path(__file__).parents[1] / "tools" / "spacetime.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    out = tmp_path / "tool.png"
    assert tool.main(tool.get_options([str(run / "fcd.xml"), "--route", "3", "--out", str(out)])) == 0
    assert out.is_file() and "2 with a contact" in capsys.readouterr().out  # collisions.csv beside the FCD
    assert tool.main(tool.get_options([str(run / "fcd.xml"), "--edges", "nowhere", "--out", str(out)])) == 2
    assert capsys.readouterr().err == "spacetime: error: --edges: nowhere: is not an edge any vehicle of the FCD drives on\n"
    # a collisions.csv named that is missing or broken: before, drawn without contacts, or a traceback
    (tmp_path / "no_time.csv").write_text("collider,victim\n1,2\n")
    (tmp_path / "bad_time.csv").write_text("time_s,collider,victim\nsoon,1,2\n")
    for name, words in (("missing.csv", "collisions file not found"), ("no_time.csv", "time_s: missing column"),
                        ("bad_time.csv", "line 2: time_s: expected a time in s, got 'soon'")):
        assert tool.main(tool.get_options([str(run / "fcd.xml"), "--route", "3", "--collisions", str(tmp_path / name),
                                           "--out", str(out)])) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and name in err and words in err, err


def test_heatmap_colour_bar_says_what_a_cell_is():
    from sumo_attacks.reports.plots import heatmap_label

    assert heatmap_label("collided", [1, 1, 1]) == "collided (1 = yes, 0 = no; one run per cell)"
    assert heatmap_label("collided", [1, 20]) == "share of runs that collided"
    assert heatmap_label("v_avg_mps", [5]) == "v_avg_mps (mean)"
