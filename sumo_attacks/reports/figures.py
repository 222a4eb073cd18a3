"""The paper's 2x2 figures (EV spacing, EV speed, ICE spacing, ICE speed) from the runs' FCD (fcd.csv.gz).

One line per vehicle, the attacked vehicles highlighted (in the baseline: the scenario's target
positions, dashed), ACC and human-driven vehicles in two greys, the attack window shaded, the phase
bounds dotted, the first collision marked; a collided vehicle's curve ends at its first contact (X).
Each figure case also gets its space-time diagram (sumo_attacks/reports/spacetime.py).
Matplotlib runs on the Agg backend (files only, no display).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from sumo_attacks.campaigns.experiments import BASELINE, POWERTRAINS, TABLE_FAMILY, family
from sumo_attacks.reports.png import save_png
from sumo_attacks.reports.run_folder import RunFolder, Series

#: (family key, scenario) of every figure: the baseline in Scenario III and each attack in the
#: scenario the paper shows it in; then the alternative readings, in the same scenario
FIGURES = (
    (BASELINE.key, "III"),
    (TABLE_FAMILY["dpda"], "IV"),
    (TABLE_FAMILY["pa"], "IV"),
    (TABLE_FAMILY["fa"], "IV"),
    (TABLE_FAMILY["ba"], "I"),
    (TABLE_FAMILY["ava"], "IV"),
    (TABLE_FAMILY["ma"], "IV"),
    ("fa-hold", "IV"),
    ("pa-j2", "IV"),
)

#: the 2x2 figure's subplot parameters (fractions of the 13 x 7.5 in figure)
FIGURE_MARGINS = {"left": 0.05, "right": 0.82, "bottom": 0.07, "top": 0.91, "wspace": 0.15, "hspace": 0.13}

ATTACKED_COLORS = ("#d62728", "#ff7f0e", "#9467bd", "#8c564b")
ACC_COLOR = "#5a5a5a"  # ACC vehicles not attacked
HDV_COLOR = "#b4b4b4"  # human-driven vehicles


def read_series(run_dir: Path) -> Series:
    """The time series of one run folder (its FCD streamed, run.json, collisions.csv)."""
    return RunFolder(run_dir).series()


def _vehicle_order(ids) -> list[str]:
    return sorted(ids, key=lambda v: (0, int(v)) if v.isdigit() else (1, v))


#: plot every PLOT_EVERY-th sample (30 Hz FCD -> 10 Hz lines: the same curves, a third of the drawing)
PLOT_EVERY = 3


def drawn_samples(series: Series, values: dict[str, list[float]], vid: str) -> tuple[list[float], list[float]]:
    """The (times, values) drawn for one vehicle: every PLOT_EVERY-th sample up to its first contact, and the
    contact sample itself (a collided vehicle's curve ends there; under collision.action warn SUMO lets it drive
    on through its leader, which no real vehicle does)."""
    n = series.until_contact(vid)
    t, y = series.times[vid][:n], values[vid][:n]
    idx = list(range(0, len(t), PLOT_EVERY))
    if vid in series.contacts and t and idx[-1] != len(t) - 1:
        idx.append(len(t) - 1)
    return [t[i] for i in idx], [y[i] for i in idx]


def phase_bounds(series: Series) -> list[float]:
    """The distinct phase start and end times inside the run (drawn as dotted lines)."""
    return sorted({b for start_end in series.phases.values() for b in start_end})


def _panel(ax, series: Series, values: dict[str, list[float]], ylabel: str, title: str) -> None:
    if series.window_s:
        ax.axvspan(*series.window_s, color="#f2c6c6", alpha=0.45, lw=0, label="attack window")
    for i, b in enumerate(phase_bounds(series)):
        ax.axvline(b, color="#4c72b0", ls=":", lw=0.8, zorder=1, label="phase bounds" if i == 0 else None)
    k = 0
    role = "attacked" if series.under_attack else "target, no attack"
    for vid in _vehicle_order(values):
        t, y = drawn_samples(series, values, vid)
        if vid in series.attacked:
            color = ATTACKED_COLORS[k % len(ATTACKED_COLORS)]
            k += 1
            ax.plot(t, y, color=color, lw=1.6, ls="-" if series.under_attack else "--", label=f"veh {vid} ({role})", zorder=3)
        elif "ACC" in series.types.get(vid, "").upper():
            ax.plot(t, y, color=ACC_COLOR, lw=0.8, zorder=2)
        else:
            ax.plot(t, y, color=HDV_COLOR, lw=0.7, zorder=1)
    ax.plot([], [], color=ACC_COLOR, lw=0.8, label="other ACC vehicles")
    ax.plot([], [], color=HDV_COLOR, lw=0.7, label="human-driven vehicles")
    first = True
    for vid, tc in sorted(series.contacts.items(), key=lambda kv: kv[1]):
        if vid not in series.times:
            continue
        t, y = drawn_samples(series, values, vid)
        if t:
            ax.plot([t[-1]], [y[-1]], marker="X", color="black", ms=7, zorder=5, ls="none",
                    label="first contact (curve ends)" if first else None)
            first = False
    if series.first_collision_s is not None:
        ax.axvline(series.first_collision_s, color="black", ls="--", lw=1.0, zorder=4,
                   label=f"first collision {series.first_collision_s:.2f} s (veh {series.first_collider})")
    ax.set_title(title, fontsize=10, y=1.0)  # placed, not auto-placed: nothing is drawn above the axes
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.3, alpha=0.6)


def plot_figure(ev_dir: Path, ice_dir: Path, out_path: Path, title: str) -> Path:
    """One 2x2 figure: (a) EV spacing, (b) EV speed, (c) ICE spacing, (d) ICE speed."""
    import matplotlib  # heavy (~0.5 s) and only needed to draw: not imported by the report or the runs

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {"ev": read_series(ev_dir), "ice": read_series(ice_dir)}
    fig, axes = plt.subplots(2, 2, figsize=(13, 7.5), sharex=True)
    names = {"ev": "EV", "ice": "ICE vehicle"}
    letters = iter("abcd")
    for row, pt in enumerate(POWERTRAINS):
        s = runs[pt]
        _panel(axes[row][0], s, s.gaps, "spacing (m)", f"({next(letters)}) {names[pt]} spacing")
        _panel(axes[row][1], s, s.speeds, "speed (m/s)", f"({next(letters)}) {names[pt]} speed")
        axes[row][1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    for ax in axes[0]:
        ax.set_xlabel("")
    fig.suptitle(title, fontsize=12)
    # fixed margins (the legends to the right of the speed panels): tight_layout measured every
    # tick label of the four panels and took a quarter of the figure's drawing time
    fig.subplots_adjust(**FIGURE_MARGINS)
    return save_png(fig, out_path)


def figure_name(family_key: str, scenario: str) -> str:
    return f"{family_key}_{scenario}.png"


def spacetime_name(family_key: str, scenario: str) -> str:
    return f"{family_key}_{scenario}_spacetime.png"


def figure_files(out_dir: Path, figures: Sequence[tuple[str, str]] = FIGURES) -> list[str]:
    """The figure files of DIR/figures/ that exist, in the report's order: each case's 2x2 figure, then its
    space-time diagram (the beyond report's figure is not among them: its section embeds it)."""
    folder = Path(out_dir) / "figures"
    out = []
    for key, scenario in figures:
        for name in (figure_name(key, scenario), spacetime_name(key, scenario)):
            if (folder / name).is_file():
                out.append(str(folder / name))
    return out


def figure_jobs(out_dir: Path, available: set[str] | None = None, figures: Sequence[tuple[str, str]] = FIGURES) -> list[tuple]:
    """(ev_dir, ice_dir, out_path, title) of every figure whose two runs exist (ids in `available`)."""
    runs = Path(out_dir) / "runs"
    jobs = []
    for key, scenario in figures:
        ids = [f"{key}_{scenario}_{pt}" for pt in POWERTRAINS]
        if available is not None and not all(i in available for i in ids):
            continue
        if not all((runs / i / "run.json").is_file() for i in ids):
            continue
        title = f"{family(key).label}, Scenario {scenario}"
        jobs.append((runs / ids[0], runs / ids[1], Path(out_dir) / "figures" / figure_name(key, scenario), title))
    return jobs


def plot_job(job: tuple) -> str:
    """The case's 2x2 figure and its space-time diagram (figures/<family>_<scenario>_spacetime.png)."""
    from sumo_attacks.reports.spacetime import plot_ring_case  # lazy: loads lxml, numpy, pyarrow

    ev_dir, ice_dir, out_path, title = job
    path = plot_figure(*job)
    out_path = Path(out_path)
    plot_ring_case(ev_dir, ice_dir, out_path.with_name(f"{out_path.stem}_spacetime.png"), f"{title}: space-time diagram")
    return str(path)
