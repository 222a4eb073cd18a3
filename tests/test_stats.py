"""Confidence intervals against hand-computed values (no SciPy): Student-t for means, Wilson for proportions."""

from __future__ import annotations

import math

import pytest

from sumo_attacks.core.stats import Z_975, mean_interval, t_cdf, t_quantile, wilson_interval

# t_{0.975, df} from the standard tables (to 9 digits)
T_975 = {1: 12.706204736, 2: 4.302652730, 3: 3.182446305, 4: 2.776445105, 5: 2.570581836, 9: 2.262157163,
         10: 2.228138852, 19: 2.093024054, 29: 2.045229642, 30: 2.042272456, 100: 1.983971519}


@pytest.mark.parametrize("df,expected", sorted(T_975.items()))
def test_t_quantile_matches_the_table(df, expected):
    assert t_quantile(0.975, df) == pytest.approx(expected, abs=1e-8)


def test_t_quantile_symmetry_and_limits():
    assert t_quantile(0.5, 7) == 0.0
    assert t_quantile(0.025, 4) == pytest.approx(-2.776445105, abs=1e-8)
    assert t_quantile(0.995, 3) == pytest.approx(5.840909310, abs=1e-8)
    assert t_quantile(0.975, 1e7) == pytest.approx(Z_975, abs=1e-6)  # the normal in the limit
    assert t_cdf(1.0, 1) == pytest.approx(0.75, abs=1e-14)  # Cauchy: 1/2 + atan(1)/pi
    with pytest.raises(ValueError):
        t_quantile(1.0, 3)
    with pytest.raises(ValueError):
        t_quantile(0.9, 0)


def test_mean_interval_of_five_seeds_uses_t_2776():
    # 1..5: mean 3, s = sqrt(2.5), se = sqrt(2.5 / 5) = 0.70711; half = 2.776445 * 0.70711 = 1.963243
    mean, low, high = mean_interval([1, 2, 3, 4, 5])
    assert mean == 3.0
    assert (low, high) == pytest.approx((3 - 1.963243, 3 + 1.963243), abs=1e-6)
    z_half = Z_975 * math.sqrt(0.5)
    assert (high - mean) / z_half == pytest.approx(2.776445 / 1.959964, abs=1e-6)  # 42 % wider than z


def test_mean_interval_edge_cases():
    assert mean_interval([4.0]) == (4.0, 4.0, 4.0)
    assert all(math.isnan(v) for v in mean_interval([]))
    mean, low, high = mean_interval([2.0, 2.0, 2.0])
    assert low == high == mean == 2.0
    # two values 0 and 2: mean 1, s = sqrt(2), se = 1, half = t_{0.975,1} = 12.7062
    assert mean_interval([0, 2]) == pytest.approx((1.0, 1 - 12.706204736, 1 + 12.706204736), abs=1e-8)


def test_wilson_interval_against_hand_computed_values():
    z2 = Z_975 ** 2
    low, high = wilson_interval(0, 20)
    assert low == 0.0 and high == pytest.approx(z2 / (20 + z2), abs=1e-12)
    assert wilson_interval(5, 10) == pytest.approx((0.236593, 0.763407), abs=1e-6)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_sweep_aggregate_uses_t_and_the_curve_shows_n(tmp_path, monkeypatch):
    import pandas as pd

    from sumo_attacks.reports import plots

    frame = pd.DataFrame({"x": [1.0] * 5 + [2.0] * 3, "v": [1, 2, 3, 4, 5, 2, 2, 2], "g": ["a"] * 8, "status": ["ok"] * 8})
    table = plots.aggregate(frame, ["x"], "v")
    first = table[table["x"] == 1.0].iloc[0]
    assert first["n"] == 5 and (first["low"], first["high"]) == pytest.approx((3 - 1.963243, 3 + 1.963243), abs=1e-6)
    shown = {}

    def keep(fig, out):
        shown["labels"] = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
        shown["titles"] = [ax.get_title() for ax in fig.axes]
        import matplotlib.pyplot as plt

        plt.close(fig)
        return out

    monkeypatch.setattr(plots, "_save", keep)
    plots.plot_curve(frame, "x", "v", tmp_path / "c.png")
    assert shown["labels"] == ["v (n=3-5)"]
    plots.plot_curve(frame, "x", "v", tmp_path / "c.png", groups=["g"])
    assert shown["labels"] == ["g=a (n=3-5)"]
    plots.plot_heatmap(frame, "x", ["g"], "v", tmp_path / "h.png")
    assert "n=3-5 runs per cell" in shown["titles"][0]
