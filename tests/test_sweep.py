"""Sweep files without SUMO: expansion, validation errors, run ids, sampling, penetration draws, Wilson CI."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sumo_attacks.cli import main
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.campaigns.results import results_frame
from sumo_attacks.campaigns.penetration import draw_fleet, resolve_settings
from sumo_attacks.campaigns.run_ids import run_id
from sumo_attacks.core.stats import wilson_interval
from sumo_attacks.campaigns.sweep_file import SampleParam, SampleSpec, load_sweep, parse_sweep

SHORT = 'simulation.duration_s = 20.0\nwindow = "5:10"\nphases.pre = [0.0, 5.0]\nphases.during = [5.0, 10.0]\nphases.post = [10.0, 20.0]\n'


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def sweep_error(tmp_path: Path, text: str) -> ConfigError:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_sweep(path).runs()
    assert info.value.source == str(path)
    return info.value


# --------------------------------------------------------------------------- expansion


def test_grid_is_the_product_on_top_of_base(tmp_path):
    path = write(tmp_path, f'[base]\nscenario = "paper-I"\nattack = "dpda"\n{SHORT}[grid]\ndelay_s = [1.0, 2.0, 3.0]\npowertrain = ["ev", "ice"]\n')
    runs = load_sweep(path).runs()
    assert len(runs) == 6
    combos = {(r.settings["delay_s"], r.settings["powertrain"]) for r in runs}
    assert combos == {(d, p) for d in (1.0, 2.0, 3.0) for p in ("ev", "ice")}
    assert all(r.settings["attack"] == "dpda" and r.settings["simulation.duration_s"] == 20.0 for r in runs)
    assert runs[0].swept == ("powertrain", "delay_s")  # readable order: powertrain before the rest
    assert len({r.run_id for r in runs}) == 6


def test_sample_points_cross_the_grid(tmp_path):
    path = write(
        tmp_path,
        f'[base]\nscenario = "paper-I"\nattack = "dpda"\n{SHORT}[grid]\npowertrain = ["ev", "ice"]\n'
        "[sample]\nn = 4\nseed = 9\n[sample.params]\ndelay_s = { low = 0.0, high = 10.0 }\n",
    )
    runs = load_sweep(path).runs()
    assert len(runs) == 8
    delays_ev = sorted(r.settings["delay_s"] for r in runs if r.settings["powertrain"] == "ev")
    delays_ice = sorted(r.settings["delay_s"] for r in runs if r.settings["powertrain"] == "ice")
    assert delays_ev == delays_ice and len(set(delays_ev)) == 4
    assert all(0.0 <= d <= 10.0 for d in delays_ev)


def test_unquoted_dotted_keys_are_scenario_fields(tmp_path):
    path = write(tmp_path, '[base]\nscenario = "paper-I"\nsimulation.duration_s = 20.0\nwindow = "5:10"\n'
                 "phases.pre = [0.0, 5.0]\nphases.during = [5.0, 10.0]\nphases.post = [10.0, 20.0]\n[grid]\nsimulation.seed = [1, 2]\n")
    runs = load_sweep(path).runs()
    assert [r.settings["simulation.seed"] for r in runs] == [1, 2]
    assert runs[0].settings["simulation.duration_s"] == 20.0


def test_bundled_studies_expand_to_their_sizes():
    dpda = load_sweep("dpda-delay")
    runs = dpda.expand()
    assert len(runs) == 21 * 4 * 2
    assert sorted({r.settings["delay_s"] for r in runs}) == [0.5 * i for i in range(21)]
    pen = load_sweep("penetration").expand()
    seeds = {r.settings["seed"] for r in pen}
    assert len(seeds) >= 20
    assert sorted({r.settings["acc_penetration_pct"] for r in pen}) == list(range(10, 101, 10))


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "text, field, words",
    [
        ('[base]\nscenario = "paper-I"\n[grids]\n', "grids", "unknown table"),
        ('[base]\nscenario = "paper-I"\n[grid]\ndelay_sx = [1.0]\n', "grid.delay_sx", "unknown setting"),
        ('[base]\nscenario = "paper-I"\n[grid]\ndelay_s = 3.0\n', "grid.delay_s", "non-empty list"),
        ('[base]\nscenario = "paper-I"\n[grid]\ndelay_s = []\n', "grid.delay_s", "non-empty list"),
        ('[base]\nscenario = "paper-I"\nattack = "dpda"\n[grid]\ndelay_s = [1.0, 1]\n', "grid.delay_s", "listed twice"),
        ('[base]\nscenario = "paper-I"\ndelay_s = 1.0\n[grid]\ndelay_s = [1.0]\n', "grid.delay_s", "also set in [base]"),
        ('[base]\nattack = "dpda"\n', "base.scenario", "missing"),
        ('[base]\nscenario = "paper-I"\n[sample]\nn = 0\nseed = 1\n[sample.params]\ndelay_s = { low = 0.0, high = 1.0 }\n', "sample.n", "from 1 to"),
        ('[base]\nscenario = "paper-I"\n[sample]\nn = 100000000\nseed = 1\n[sample.params]\ndelay_s = { low = 0.0, high = 1.0 }\n', "sample.n", "from 1 to"),
        ('[base]\nscenario = "paper-I"\n[sample]\nn = 2\nseed = 1\n[sample.params]\ndelay_s = { low = 5.0, high = 1.0 }\n', "sample.params.delay_s", "low <= high"),
        ('[base]\nscenario = "paper-I"\n[sample]\nn = 2\nseed = 1\n[sample.params]\ndelay_s = { low = 0.0 }\n', "sample.params.delay_s.high", "finite number"),
        ('[base]\nscenario = "paper-I"\n[output]\nfcd = "zip"\n', "output.fcd", "keep, gzip, drop"),
        ('[base]\nscenario = "paper-I"\nacc_penetration_pct = 150\n', "base.acc_penetration_pct", "(0, 100]"),
        ('[base]\nscenario = "paper-I"\nattacked_count = 1\nattacked_fraction = 0.5\n', "base.attacked_fraction", "not both"),
        ('[base]\nscenario = "paper-I"\nattacked_count = 1\n[grid]\ntargets = [[1]]\n', "base.attacked_count", "targets"),
    ],
)
def test_sweep_file_errors_name_file_and_field(tmp_path, text, field, words):
    err = sweep_error(tmp_path, text)
    assert err.field == field
    assert words in err.problem


def test_a_bad_value_for_one_run_is_found_before_anything_runs(tmp_path):
    # the window of the second grid value ends after the 120 s simulation: found in validation
    err = sweep_error(tmp_path, '[base]\nscenario = "paper-I"\n[grid]\nwindow = ["60:90", "60:130"]\n')
    assert err.field == "grid.window"
    assert "after the simulation" in err.problem and "run " in err.problem


def test_an_attack_parameter_wrong_for_the_attack_names_the_grid_field(tmp_path):
    err = sweep_error(tmp_path, '[base]\nscenario = "paper-I"\ndelay_s = 2.0\n[grid]\nattack = ["dpda", "pa"]\n')
    assert err.field == "base.delay_s"
    assert "pa" in err.problem


def test_sumocfg_runs_refuse_ring_only_settings(tmp_path):
    (tmp_path / "city.sumocfg").write_text("<configuration/>", encoding="utf-8")
    err = sweep_error(tmp_path, '[base]\nsumocfg = "city.sumocfg"\ntargets = "ids:a"\nwindow = "1:2"\n[grid]\npowertrain = ["ev"]\n')
    assert err.field == "grid.powertrain" and "ring" in err.problem
    err = sweep_error(tmp_path, '[base]\nsumocfg = "city.sumocfg"\nwindow = "1:2"\n')
    assert err.field == "base.targets" and "required" in err.problem


def test_cli_reports_a_bad_sweep_in_one_line(tmp_path, capsys):
    path = write(tmp_path, '[base]\nscenario = "paper-I"\n[grid]\ndelay_sx = [1.0]\n')
    code = main(["sweep", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.count("\n") == 0
    assert err.startswith("sumo-attacks: error: ") and str(path) in err and "grid.delay_sx" in err
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- run ids


def test_run_ids_are_stable_and_readable():
    settings = {"scenario": "paper-IV", "attack": "dpda", "delay_s": 6.5, "powertrain": "ev"}
    rid = run_id(settings, ("scenario", "powertrain", "delay_s"))
    assert rid == run_id(dict(reversed(list(settings.items()))), ("scenario", "powertrain", "delay_s"))
    assert rid.startswith("paper-IV_ev_delay_s-6.5__")
    assert len(rid.rsplit("__", 1)[1]) == 10
    # 6 and 6.0 are the same run; a changed base value is a different run even if not swept
    assert run_id({**settings, "delay_s": 6}, ()) == run_id({**settings, "delay_s": 6.0}, ())
    assert run_id(settings, ()) != run_id({**settings, "simulation.seed": 3}, ())


def test_run_ids_are_distinct_over_a_grid(tmp_path):
    path = write(tmp_path, '[base]\nscenario = "paper-I"\nattack = "dpda"\n[grid]\ndelay_s = [0.5, 1.0, 1.5, 2.0]\nseed = [1, 2, 3]\n')
    ids = [r.run_id for r in load_sweep(path).expand()]
    assert len(set(ids)) == 12
    assert ids == [r.run_id for r in load_sweep(path).expand()]
    assert all("/" not in i and " " not in i for i in ids)


def test_scenario_paths_are_shortened_in_ids(tmp_path, scenario_file):
    path = scenario_file("paper-I", filename="my-ring.toml")
    rid = run_id({"scenario": str(path), "seed": 1}, ("scenario", "seed"))
    assert rid.startswith("my-ring_seed-1__")


# --------------------------------------------------------------------------- sampling


def test_sample_is_reproducible_with_its_seed():
    params = (SampleParam("delay_s", low=0.0, high=10.0), SampleParam("seed", low=1, high=50, integer=True),
              SampleParam("attack", choices=("dpda", "pa")))
    a = SampleSpec(n=30, seed=4, params=params).points()
    b = SampleSpec(n=30, seed=4, params=tuple(reversed(params))).points()
    c = SampleSpec(n=30, seed=5, params=params).points()
    assert a == b
    assert a != c
    assert all(0.0 <= p["delay_s"] <= 10.0 for p in a)
    assert all(isinstance(p["seed"], int) and 1 <= p["seed"] <= 50 for p in a)
    assert {p["attack"] for p in a} == {"dpda", "pa"}


def test_integer_ranges_from_integer_bounds(tmp_path):
    data = {"base": {"scenario": "paper-I"}, "sample": {"n": 5, "seed": 1, "params": {"seed": {"low": 1, "high": 3}}}}
    sweep = parse_sweep(data, "inline")
    assert all(isinstance(r.settings["seed"], int) for r in sweep.expand())


# --------------------------------------------------------------------------- penetration


@pytest.mark.parametrize("pct", [10, 25, 50, 73, 100])
def test_penetration_draw_is_reproducible_and_within_bounds(pct):
    n = 10
    expected_acc = max(1, math.floor(pct / 100 * n + 0.5))
    for seed in range(40):
        acc, attacked = draw_fleet(n, seed, acc_penetration_pct=pct, attacked_fraction=0.5)
        assert (acc, attacked) == draw_fleet(n, seed, acc_penetration_pct=pct, attacked_fraction=0.5)
        assert len(acc) == expected_acc and len(set(acc)) == len(acc)
        assert all(1 <= v <= n for v in acc)
        assert set(attacked) <= set(acc)
        assert len(attacked) == max(1, math.floor(0.5 * len(acc) + 0.5))


def test_penetration_draws_vary_with_the_seed():
    draws = {tuple(draw_fleet(10, seed, acc_penetration_pct=30, attacked_count=1)[0]) for seed in range(30)}
    assert len(draws) > 10


def test_attacked_count_is_capped_by_the_acc_vehicles():
    acc, attacked = draw_fleet(10, 1, acc_penetration_pct=20, attacked_count=5)
    assert len(acc) == 2 and attacked == acc


def test_resolve_settings_fills_fleet_and_targets():
    settings = {"scenario": "paper-IV", "attack": "dpda", "seed": 7, "acc_penetration_pct": 40, "attacked_count": 2}
    resolved = resolve_settings(settings)
    assert not any(k in resolved for k in ("acc_penetration_pct", "attacked_count"))
    assert len(resolved["fleet.acc_vehicles"]) == 4
    assert len(resolved["targets"]) == 2 and set(resolved["targets"]) <= set(resolved["fleet.acc_vehicles"])
    assert resolved == resolve_settings(settings)
    # attacked vehicles among the scenario's own ACC vehicles when no penetration is given
    own = resolve_settings({"scenario": "paper-IV", "seed": 3, "attacked_count": 2})
    assert own["fleet.acc_vehicles"] == [1, 3, 5, 6, 7] and set(own["targets"]) <= {1, 3, 5, 6, 7}


# --------------------------------------------------------------------------- statistics and tables


def test_wilson_interval_against_hand_computed_values():
    z2 = 1.959963984540054 ** 2
    low, high = wilson_interval(0, 20)
    assert low == 0.0 and high == pytest.approx(z2 / (20 + z2), abs=1e-12)
    low, high = wilson_interval(20, 20)
    assert low == pytest.approx(20 / (20 + z2), abs=1e-12) and high == 1.0
    low, high = wilson_interval(5, 10)
    assert (low, high) == pytest.approx((0.236593, 0.763407), abs=1e-6)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_results_frame_types():
    rows = [
        {"run_id": "b", "status": "ok", "error": None, "delay_s": 1, "targets": "1,5", "collided": True, "first_collision_s": 80.0},
        {"run_id": "a", "status": "failed", "error": "SimulationError: x", "delay_s": 2.5, "targets": "1", "collided": None,
         "first_collision_s": math.nan},
    ]
    frame = results_frame(rows)
    assert list(frame["run_id"]) == ["a", "b"]
    assert str(frame["collided"].dtype) == "boolean" and frame["collided"].isna().tolist() == [True, False]
    assert str(frame["delay_s"].dtype) == "float64"
    assert str(frame["targets"].dtype) == "string"


def test_collision_probability_and_onset_tables():
    import pandas as pd

    from sumo_attacks.reports.plots import collision_onset, collision_probability

    frame = pd.DataFrame(
        {
            "status": ["ok"] * 6 + ["failed"],
            "scenario": ["I", "I", "I", "II", "II", "II", "II"],
            "delay_s": [1.0, 2.0, 3.0, 1.0, 2.0, 3.0, 0.5],
            "collided": pd.array([False, True, True, False, False, False, None], dtype="boolean"),
        }
    )
    onset = collision_onset(frame, "delay_s", ["scenario"]).set_index("scenario")
    assert onset.loc["I", "onset_delay_s"] == 2.0 and bool(onset.loc["I", "collides_beyond"])
    assert math.isnan(onset.loc["II", "onset_delay_s"])
    prob = collision_probability(frame, ["scenario"]).set_index("scenario")
    assert prob.loc["I", "k"] == 2 and prob.loc["I", "n"] == 3  # the failed run is left out
    assert prob.loc["II", "n"] == 3 and prob.loc["II", "p"] == 0.0
    assert prob.loc["I", "p_low"] < 2 / 3 < prob.loc["I", "p_high"]


# --------------------------------------------------------------------------- results file and plots


def synthetic_rows() -> list[dict]:
    """A made-up penetration study: collisions become likelier with penetration, more for ICE."""
    rows = []
    for attack in ("dpda", "pa"):
        for powertrain in ("ev", "ice"):
            for pct in (10, 50, 100):
                for seed in range(1, 6):
                    collided = seed <= pct // 25 + (1 if powertrain == "ice" else 0)
                    rows.append({
                        "run_id": f"{attack}_{powertrain}_{pct}_{seed}", "status": "ok", "error": None, "attack": attack,
                        "powertrain": powertrain, "acc_penetration_pct": pct, "seed": seed, "collided": collided,
                        "first_collision_s": 70.0 if collided else math.nan, "during_v_avg_mps": 15.0 - pct / 100,
                    })
    rows.append({"run_id": "zz_failed", "status": "failed", "error": "SimulationError: boom", "attack": "dpda",
                 "powertrain": "ev", "acc_penetration_pct": 10, "seed": 9, "collided": None, "first_collision_s": math.nan})
    return rows


def test_results_parquet_round_trip(tmp_path):
    from sumo_attacks.campaigns.results import read_results, write_results

    path = write_results(synthetic_rows(), tmp_path, {"swept": ["attack", "powertrain", "acc_penetration_pct", "seed"]})
    assert path == tmp_path / "results.parquet"
    assert [p.name for p in tmp_path.iterdir()] == ["results.parquet"]  # no temporary file left
    frame, meta = read_results(tmp_path)
    assert len(frame) == 61 and meta["swept"][0] == "attack"
    assert str(frame["collided"].dtype) == "boolean"
    assert frame.loc[frame["run_id"] == "zz_failed", "error"].item() == "SimulationError: boom"


# What synthetic_rows() makes each plot show, worked out by hand from its rule
# (collided = seed <= pct // 25, one more seed for ICE; the failed run left out):
# ev 0/5, 2/5, 4/5 and ice 1/5, 3/5, 5/5 at 10, 50 and 100 %, for both attacks.
HAND_RATES = {"ev": [0.0, 0.4, 0.8], "ice": [0.2, 0.6, 1.0]}
PCTS = [10.0, 50.0, 100.0]


def _captured_figures(monkeypatch) -> list:
    """The figures the plot functions close after saving, kept open to read back what was drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kept: list = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    return kept


def _lines(ax) -> dict[str, tuple[list, list]]:
    """label -> (x, y) of each errorbar line of an axes."""
    out = {}
    for container in ax.containers:
        line = container.lines[0]
        out[container.get_label().split(" (")[0]] = (list(line.get_xdata()), list(line.get_ydata()))
    return out


@pytest.mark.parametrize(
    ("args", "kind"),
    [
        (["--kind", "curve", "--x", "acc_penetration_pct", "--y", "powertrain", "--facet", "attack"], "curve"),
        (["--kind", "heatmap", "--x", "acc_penetration_pct", "--y", "attack", "--y", "powertrain"], "heatmap"),
        (["--kind", "onset", "--x", "acc_penetration_pct", "--y", "attack"], "onset"),
        (["--kind", "curve", "--value", "during_v_avg_mps", "--where", "attack=pa"], "speed"),
    ],
)
def test_plot_command_draws_the_results(tmp_path, capsys, monkeypatch, args, kind):
    from sumo_attacks.campaigns.results import write_results

    write_results(synthetic_rows(), tmp_path, {"swept": ["attack", "powertrain", "acc_penetration_pct", "seed"]})
    figures = _captured_figures(monkeypatch)
    out = tmp_path / "fig.png"
    assert main(["plot", str(tmp_path / "results.parquet"), "--out", str(out), *args]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out
    (fig,) = figures
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>"]
    if kind == "curve":  # one panel per attack, one line per powertrain
        assert sorted(ax.get_title() for ax in axes) == ["attack = dpda", "attack = pa"]
        for ax in axes:
            lines = _lines(ax)
            assert sorted(lines) == ["powertrain=ev", "powertrain=ice"] or sorted(lines) == ["ev", "ice"], lines
            for name, (x, y) in lines.items():
                assert x == PCTS and y == pytest.approx(HAND_RATES[name.split("=")[-1]])
    elif kind == "heatmap":  # rows attack x powertrain, columns the penetrations
        grid = axes[0].images[0].get_array()
        assert [t.get_text() for t in axes[0].get_yticklabels()] == ["dpda, ev", "dpda, ice", "pa, ev", "pa, ice"]
        assert [v for row in grid.tolist() for v in row] == pytest.approx((HAND_RATES["ev"] + HAND_RATES["ice"]) * 2)
    elif kind == "onset":  # ICE collides at 10 % for both attacks
        assert [p.get_height() for p in axes[0].patches] == [10.0, 10.0]
    else:  # during_v_avg_mps = 15 - pct / 100, the same for every seed
        lines = _lines(axes[0])
        assert lines  # one line per remaining group (the default axes split by powertrain)
        for x, y in lines.values():
            assert x == PCTS and y == pytest.approx([14.9, 14.5, 14.0])


def test_plot_curve_table_has_wilson_intervals(tmp_path, capsys):
    from sumo_attacks.campaigns.results import write_results

    write_results(synthetic_rows(), tmp_path, {"swept": ["attack", "powertrain", "acc_penetration_pct", "seed"]})
    main(["plot", str(tmp_path), "--kind", "curve", "--x", "acc_penetration_pct", "--y", "powertrain",
          "--where", "attack=dpda", "--out", str(tmp_path / "c.png")])
    text = capsys.readouterr().out
    # ice at 100 %: seeds 1..5 all collide (5 of 5) -> Wilson lower bound 5 / (5 + z^2)
    low = 5 / (5 + 1.959963984540054 ** 2)
    assert f"{low:.6f}"[:6] in text


def test_plot_errors_are_one_line(tmp_path, capsys):
    from sumo_attacks.campaigns.results import write_results

    write_results(synthetic_rows(), tmp_path, {})
    assert main(["plot", str(tmp_path), "--kind", "curve", "--x", "nope", "--out", str(tmp_path / "c.png")]) == 2
    assert "nope" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "missing.parquet"), "--kind", "curve", "--out", str(tmp_path / "c.png")]) == 2


def test_repeated_sample_points_run_once(tmp_path):
    data = {"base": {"scenario": "paper-I", "attack": "dpda"},
            "sample": {"n": 20, "seed": 2, "params": {"delay_s": {"choices": [1.0, 2.0, 3.0]}}}}
    runs = parse_sweep(data, "inline").runs()
    assert sorted(r.settings["delay_s"] for r in runs) == [1.0, 2.0, 3.0]


def test_a_broken_scenario_file_is_named_with_the_sweep_field(tmp_path):
    (tmp_path / "broken.toml").write_text('[scenario]\nname = "x"\n', encoding="utf-8")
    err = sweep_error(tmp_path, '[base]\nattack = "dpda"\n[grid]\nscenario = ["paper-I", "broken.toml"]\n')
    assert err.field == "grid.scenario"
    assert str(tmp_path / "broken.toml") in err.problem and "fleet" in err.problem


def test_reordering_a_sweep_file_keeps_its_run_ids(tmp_path):
    a = write(tmp_path, '[base]\nscenario = "paper-I"\nattack = "dpda"\n[grid]\ndelay_s = [1.0, 2.0]\nseed = [1, 2]\n', "a.toml")
    b = write(tmp_path, '[grid]\nseed = [1, 2]\ndelay_s = [1.0, 2.0]\n[base]\nattack = "dpda"\nscenario = "paper-I"\n', "b.toml")
    assert sorted(r.run_id for r in load_sweep(a).expand()) == sorted(r.run_id for r in load_sweep(b).expand())


def test_dry_run_lists_the_runs_and_runs_nothing(tmp_path, capsys):
    path = write(tmp_path, '[base]\nscenario = "paper-I"\nattack = "dpda"\n[grid]\ndelay_s = [1.0, 2.0, 3.0]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[:3] == [r.run_id for r in load_sweep(path).expand()]
    assert "3 runs" in lines[-1]
    assert not (tmp_path / "out").exists()


def test_plot_where_compares_numbers_as_numbers_and_booleans_as_true_or_false():
    """Before, every value was compared as text: delay_s=6 matched no run of 6.0, collided=true none of True."""
    import pandas as pd

    from sumo_attacks.reports.plots import filter_rows

    frame = pd.DataFrame({"delay_s": [6.0, 3.0, 6.0], "seed": [1, 2, 3], "collided": [True, False, False],
                          "attack": ["dpda", "dpda", "pa"], "flag": pd.Series([True, None, False], dtype=object)})
    assert list(filter_rows(frame, ["delay_s=6"]).seed) == [1, 3]
    assert list(filter_rows(frame, ["delay_s=6.0", "attack=pa"]).seed) == [3]
    assert list(filter_rows(frame, ["seed=2"]).seed) == [2]
    assert list(filter_rows(frame, ["collided=true"]).seed) == [1]
    assert list(filter_rows(frame, ["collided=False"]).seed) == [2, 3]
    assert list(filter_rows(frame, ["flag=true"]).seed) == [1]  # a column of true/false and empty cells
    for where, words in (("delay_s=soon", "delay_s is a number"), ("collided=maybe", "collided is true or false"),
                         ("seed=9", "no runs match")):
        with pytest.raises(ConfigError, match=words):
            filter_rows(frame, [where])
