"""Figures from a sweep's results.parquet: heatmaps, curves with 95 % intervals, collision onset.

The tables behind the figures (`collision_probability`, `collision_onset`, `aggregate`) are
plain pandas functions; the `plot_*` functions draw them with matplotlib (Agg) into a PNG.
Only runs with status ok count; failed runs are left out and counted in the title.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.stats import mean_interval, wilson_interval
from sumo_attacks.reports.png import save_png

KINDS = ("heatmap", "curve", "onset")


def ok_runs(frame):
    return frame[frame["status"] == "ok"] if "status" in frame.columns else frame


def _require(frame, columns: Sequence[str], source: str) -> None:
    for col in columns:
        if col not in frame.columns:
            known = ", ".join(c for c in frame.columns)
            raise ConfigError(source, col, f"no such column in the results (columns: {known})")


def check_value(frame, value: str, source: str) -> None:
    """The shown column must be numbers or yes/no: a text column would be drawn as nothing (all NaN)."""
    _require(frame, [value], source)
    series = frame[value]
    if not _is_bool(series) and str(series.dtype) in ("object", "string", "str") and not series.dropna().empty:
        import pandas as pd

        if pd.to_numeric(series.dropna(), errors="coerce").isna().all():
            raise ConfigError("--value", value, "is a text column: give a numeric or yes/no one (e.g. collided, first_collision_s)")


def _is_bool(series) -> bool:
    return str(series.dtype) in ("bool", "boolean")


def collision_probability(frame, by: Sequence[str], value: str = "collided"):
    """Per group: runs n, collided k, p = k/n and its 95 % Wilson interval (p_low, p_high)."""
    import pandas as pd

    rows = []
    data = ok_runs(frame)
    groups = data.groupby(list(by), sort=True, dropna=False) if by else [((), data)]
    for key, part in groups:
        key = key if isinstance(key, tuple) else (key,)
        flags = part[value].astype("boolean").fillna(False)
        n, k = int(len(flags)), int(flags.sum())
        low, high = wilson_interval(k, n)
        rows.append({**dict(zip(by, key)), "n": n, "k": k, "p": k / n if n else math.nan, "p_low": low, "p_high": high})
    return pd.DataFrame(rows)


def collision_onset(frame, x: str, by: Sequence[str], value: str = "collided"):
    """Per group: the smallest x with a collision (NaN if none), and whether every larger x collides too."""
    import pandas as pd

    rows = []
    data = ok_runs(frame)
    for key, part in data.groupby(list(by), sort=True, dropna=False) if by else [((), data)]:
        key = key if isinstance(key, tuple) else (key,)
        per_x = part.groupby(x)[value].apply(lambda s: bool(s.astype("boolean").fillna(False).any())).sort_index()
        hits = [xv for xv, hit in per_x.items() if hit]
        onset = hits[0] if hits else math.nan
        monotone = bool(hits) and all(per_x[xv] for xv in per_x.index if xv >= onset)
        rows.append({**dict(zip(by, key)), f"onset_{x}": onset, "collides_beyond": monotone, "points": int(len(per_x))})
    return pd.DataFrame(rows)


def aggregate(frame, by: Sequence[str], value: str):
    """Per group: n, mean of value and its 95 % interval (Wilson for a yes/no column, Student-t otherwise)."""
    if _is_bool(frame[value]):
        out = collision_probability(frame, by, value)
        return out.rename(columns={"p": "mean", "p_low": "low", "p_high": "high"})
    import pandas as pd

    rows = []
    data = ok_runs(frame)
    for key, part in data.groupby(list(by), sort=True, dropna=False) if by else [((), data)]:
        key = key if isinstance(key, tuple) else (key,)
        vals = pd.to_numeric(part[value], errors="coerce").dropna()
        n = int(len(vals))
        mean, low, high = mean_interval(vals.tolist())
        rows.append({**dict(zip(by, key)), "n": n, "mean": mean, "low": low, "high": high})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- choosing columns


def default_axes(frame, meta: dict) -> dict[str, Any]:
    """x: the first numeric swept column (not seed); the other swept columns group the runs."""
    swept = [c for c in meta.get("swept", []) if c in frame.columns]
    numeric = [c for c in swept if c != "seed" and str(frame[c].dtype) in ("float64", "int64", "Float64", "Int64")]
    x = numeric[0] if numeric else None
    others = [c for c in swept if c not in (x, "seed")]
    return {"x": x, "groups": others}


def filter_rows(frame, where: Sequence[str], source: str = "--where"):
    """Keep rows where each KEY=VALUE holds: VALUE compared as a number to a numeric column (delay_s=6 keeps
    6.0), as true/false to a boolean one (collided=true, True or 1), else as text."""
    import pandas as pd

    for item in where:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(source, item, "expected KEY=VALUE")
        _require(frame, [key], source)
        column = frame[key]
        present = column.dropna()
        if pd.api.types.is_bool_dtype(column) or (len(present) and all(isinstance(v, bool) for v in present)):
            wanted = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}.get(value.strip().lower())
            if wanted is None:
                raise ConfigError(source, item, f"{key} is true or false, got {value!r}")
            keep = column == wanted
        elif pd.api.types.is_numeric_dtype(column):
            try:
                number = float(value)
            except ValueError:
                raise ConfigError(source, item, f"{key} is a number, got {value!r}") from None
            keep = (column - number).abs() <= 1e-9 * max(1.0, abs(number))
        else:
            keep = column.astype("string") == value
        frame = frame[keep.fillna(False)]
        if frame.empty:
            raise ConfigError(source, item, "no runs match")
    return frame


def _label(key: Sequence[Any], by: Sequence[str]) -> str:
    return ", ".join(f"{v}" if b in ("scenario", "powertrain", "attack") else f"{b}={v}" for b, v in zip(by, key))


def _n_text(ns) -> str:
    """The runs behind each point: "n=5", or "n=3-5" when points differ."""
    ns = [int(n) for n in ns]
    if not ns:
        return "n=0"
    return f"n={min(ns)}" if min(ns) == max(ns) else f"n={min(ns)}-{max(ns)}"


def _title(frame, text: str) -> str:
    failed = int((frame["status"] != "ok").sum()) if "status" in frame.columns else 0
    return f"{text} ({failed} failed runs left out)" if failed else text


# --------------------------------------------------------------------------- figures


def _figure(nplots: int = 1):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(3, nplots)
    rows = math.ceil(nplots / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.0 * cols, 3.6 * rows), squeeze=False)
    return fig, [ax for row in axes for ax in row]


def _save(fig, out: Path) -> Path:
    fig.tight_layout()
    return save_png(fig, out, dpi=120)


def heatmap_label(value: str, ns) -> str:
    """What a heatmap cell shows: a collision probability only when cells hold several runs; with one
    deterministic run per cell it is whether that run collided (1) or not (0)."""
    if value != "collided":
        return f"{value} (mean)" if max(ns, default=1) > 1 else value
    return "collided (1 = yes, 0 = no; one run per cell)" if max(ns, default=1) <= 1 else "share of runs that collided"


def plot_heatmap(frame, x: str, y: Sequence[str], value: str, out: Path, source: str = "results") -> Path:
    """Mean of value (collision probability for `collided`) over x (columns) and y (rows)."""
    _require(frame, [x, value, *y], source)
    table = aggregate(frame, [*y, x], value)
    table["_row"] = table[list(y)].astype(str).agg(", ".join, axis=1) if y else value
    grid = table.pivot(index="_row", columns=x, values="mean").sort_index()
    fig, (ax, *_) = _figure()
    fig.set_size_inches(max(6.0, 0.45 * grid.shape[1] + 3), max(3.0, 0.45 * grid.shape[0] + 1.8))
    im = ax.imshow(grid.to_numpy(dtype=float), aspect="auto", cmap="viridis", interpolation="nearest")
    ax.set_xticks(range(grid.shape[1]), [f"{c:g}" if isinstance(c, float) else str(c) for c in grid.columns], rotation=90)
    ax.set_yticks(range(grid.shape[0]), list(grid.index))
    ax.set_xlabel(x)
    ax.set_ylabel(", ".join(y))
    label = heatmap_label(value, table["n"])
    fig.colorbar(im, ax=ax, label=label)
    ax.set_title(_title(frame, f"{label} ({_n_text(table['n'])} runs per cell)"))
    return _save(fig, out)


def plot_curve(frame, x: str, value: str, out: Path, groups: Sequence[str] = (), facet: str | None = None, source: str = "results") -> Path:
    """value against x, one line per group, shaded 95 % interval; one panel per facet value."""
    _require(frame, [x, value, *groups, *([facet] if facet else [])], source)
    panels = sorted(frame[facet].dropna().unique(), key=str) if facet else [None]
    fig, axes = _figure(len(panels))
    label = "collision probability (95 % Wilson CI)" if value == "collided" else f"{value} (mean, 95 % Student-t CI)"
    for ax, panel in zip(axes, panels):
        part = frame if panel is None else frame[frame[facet] == panel]
        table = aggregate(part, [*groups, x], value)
        series = table.groupby(list(groups), sort=True) if groups else [((), table)]
        for key, line in series:
            key = key if isinstance(key, tuple) else (key,)
            line = line.sort_values(x)
            err = [line["mean"] - line["low"], line["high"] - line["mean"]]
            name = f"{_label(key, groups) or value} ({_n_text(line['n'])})"
            drawn = ax.errorbar(line[x], line["mean"], yerr=err, marker="o", ms=3, capsize=3, label=name)
            ax.fill_between(line[x], line["low"], line["high"], alpha=0.15, color=drawn[0].get_color())
        ax.set_xlabel(x)
        ax.set_ylabel(label)
        if value == "collided":
            ax.set_ylim(-0.02, 1.02)
        ax.set_title(f"{facet} = {panel}" if panel is not None else _title(frame, value))
        ax.legend(fontsize=8)  # the runs behind each point (n) are in the labels
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    return _save(fig, out)


def plot_onset(frame, x: str, groups: Sequence[str], out: Path, value: str = "collided", source: str = "results") -> Path:
    """Bars: the smallest x with a collision, per group (no bar: no collision anywhere)."""
    _require(frame, [x, value, *groups], source)
    table = collision_onset(frame, x, groups, value)
    fig, (ax, *_) = _figure()
    labels = [_label(tuple(r[g] for g in groups), groups) for _, r in table.iterrows()] if groups else ["all"]
    heights = table[f"onset_{x}"].astype(float).tolist()
    ax.bar(range(len(labels)), [0 if math.isnan(h) else h for h in heights], color=["#bbbbbb" if math.isnan(h) else "C3" for h in heights])
    for i, h in enumerate(heights):
        ax.text(i, 0 if math.isnan(h) else h, "none" if math.isnan(h) else f"{h:g}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right")
    ax.set_ylabel(f"smallest {x} with a collision")
    ax.set_title(_title(frame, "collision onset"))
    return _save(fig, out)
