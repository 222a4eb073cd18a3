"""Space-time diagrams: each vehicle's position along a path of edges against time, colour = speed.

`path_positions` turns FCD samples (edge lane and position on it) into a position along an ordered
edge path: the ring's four edges for the paper's runs, `--edges` or the route of one vehicle
(`--route VEH`) for a general network. Samples off the path (other edges, SUMO's internal junction
lanes) are left out. A vehicle's points end at its first contact (collisions.csv), where an X marks it.
`plot_spacetime` draws one panel per run side by side (EV and ICE in the reproduction) and returns
the points it drew, so a test can check the drawing itself.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.reports.fcd_columns import path_points, read_fcd_columns
from sumo_attacks.reports.png import save_png
from sumo_attacks.reports.run_folder import RunFolder, read_csv_rows
from sumo_attacks.run.fcd_metrics import find_fcd
from sumo_attacks.sumo.fcd import FcdSample, iter_fcd, read_collisions
from sumo_attacks.sumo.network import RING_EDGES

#: draw every SAMPLE_EVERY-th FCD sample (30 Hz -> 6 Hz: dense enough for the eye, a fifth of the points)
SAMPLE_EVERY = 5


def edge_of(lane: str) -> str:
    """'e0_0' -> 'e0' (SUMO lane ids are <edge>_<index>)."""
    return lane.rsplit("_", 1)[0] if "_" in lane else lane


@dataclass
class SpaceTime:
    """What one panel draws: per vehicle, times, positions along the path and speeds; and the contacts."""

    times: dict[str, list[float]] = field(default_factory=dict)
    positions_m: dict[str, list[float]] = field(default_factory=dict)
    speeds_mps: dict[str, list[float]] = field(default_factory=dict)
    contacts: dict[str, tuple[float, float]] = field(default_factory=dict)  # vehicle -> (time_s, position_m)
    length_m: float = 0.0


def edge_offsets(edges: Sequence[str], lengths_m: dict[str, float]) -> dict[str, float]:
    """edge -> its start along the path."""
    out, at = {}, 0.0
    for e in edges:
        if e not in lengths_m:
            raise ConfigError("--edges", e, "is not an edge any vehicle of the FCD drives on")
        out[e] = at
        at += lengths_m[e]
    return out


def learned_lengths(samples: Iterable[FcdSample]) -> dict[str, float]:
    """edge -> the largest position seen on it (an edge's length as the FCD knows it, to a step's travel)."""
    out: dict[str, float] = {}
    for s in samples:
        if s.pos_m is not None and not s.lane.startswith(":"):
            e = edge_of(s.lane)
            out[e] = max(out.get(e, 0.0), s.pos_m)
    return out


def route_of(samples: Iterable[FcdSample], vehicle: str) -> list[str]:
    """The edges `vehicle` drives on, in the order it first enters them."""
    out: list[str] = []
    for s in samples:
        if s.vehicle_id == vehicle and not s.lane.startswith(":"):
            e = edge_of(s.lane)
            if e not in out:
                out.append(e)
    if not out:
        raise ConfigError("--route", vehicle, "is no vehicle of the FCD")
    return out


def path_positions(samples: Iterable[FcdSample], edges: Sequence[str], lengths_m: dict[str, float],
                   contacts: dict[str, float] | None = None, every: int = 1) -> SpaceTime:
    """The space-time points of the samples on the path; a vehicle's points end at its first contact."""
    offsets = edge_offsets(edges, lengths_m)
    contacts = contacts or {}
    st = SpaceTime(length_m=sum(lengths_m[e] for e in edges))
    count: dict[str, int] = {}
    for s in samples:
        v = s.vehicle_id
        tc = contacts.get(v)
        if tc is not None and s.time_s > tc + 1e-9:
            continue
        e = edge_of(s.lane)
        if s.pos_m is None or e not in offsets:
            continue
        x = offsets[e] + s.pos_m
        if tc is not None and abs(s.time_s - tc) <= 1e-9:
            st.contacts[v] = (s.time_s, x)
        n = count.get(v, 0)
        count[v] = n + 1
        if n % every and not (tc is not None and abs(s.time_s - tc) <= 1e-9):
            continue
        st.times.setdefault(v, []).append(s.time_s)
        st.positions_m.setdefault(v, []).append(x)
        st.speeds_mps.setdefault(v, []).append(s.speed_mps)
    return st


def plot_spacetime(panels: Sequence[tuple[str, SpaceTime]], out_path: Path, title: str = "",
                   window_s: tuple[float, float] | None = None, vmax_mps: float | None = None) -> dict[str, dict]:
    """One panel per (title, SpaceTime), side by side, sharing the colour scale; returns, per panel title,
    the points drawn ({"points": [(t, x, v), ...], "contacts": [(t, x), ...]}) read back from the artists."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vmax = vmax_mps if vmax_mps is not None else max(
        (max(v) for _, st in panels for v in st.speeds_mps.values() if v), default=1.0)
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 5.2), sharey=True, squeeze=False)
    drawn: dict[str, dict] = {}
    sc = None
    for ax, (name, st) in zip(axes[0], panels):
        if window_s:
            ax.axvspan(*window_s, color="#f2c6c6", alpha=0.35, lw=0, label="attack window")
        # float arrays, not lists: matplotlib checks a list's every element for a mask
        t, x, c = (np.fromiter((p for v in st.times for p in series[v]), dtype=float)
                   for series in (st.times, st.positions_m, st.speeds_mps))
        sc = ax.scatter(t, x, c=c, s=1.5, cmap="viridis", vmin=0.0, vmax=vmax, linewidths=0, rasterized=True)
        ct = sorted(st.contacts.values())
        marks = ax.plot([p[0] for p in ct], [p[1] for p in ct], ls="none", marker="X", color="red", ms=8,
                        mec="black", label="first contact")[0]
        ax.set_title(name, fontsize=10, y=1.0)  # placed, not auto-placed: nothing is drawn above the axes
        ax.set_xlabel("time (s)")
        ax.set_ylim(0, st.length_m or None)
        ax.grid(True, lw=0.3, alpha=0.5)
        offsets, colours = np.asarray(sc.get_offsets(), dtype=float), np.asarray(sc.get_array(), dtype=float)
        drawn[name] = {"points": list(zip(offsets[:, 0].tolist(), offsets[:, 1].tolist(), colours.tolist())) if len(colours) else [],
                       "contacts": list(zip(map(float, marks.get_xdata()), map(float, marks.get_ydata())))}
        if ct or window_s:
            ax.legend(fontsize=7, loc="upper right")
    axes[0][0].set_ylabel("position along the path (m)")
    if sc is not None:
        fig.colorbar(sc, ax=list(axes[0]), label="speed (m/s)", shrink=0.9)
    if title:
        fig.suptitle(title, fontsize=12)
    save_png(fig, out_path)
    return drawn


def ring_spacetime(run_dir: Path, every: int = SAMPLE_EVERY) -> SpaceTime:
    """The space-time points of a ring run folder (the ring's edges e0..e3, lengths from run.json)."""
    run = RunFolder(run_dir)
    length = float((((run.summary or {}).get("config") or {}).get("ring") or {}).get("length_m", 300.0))
    edges = [f"e{i}" for i in range(RING_EDGES)]
    lengths = {e: length / RING_EDGES for e in edges}

    fcd = find_fcd(Path(run_dir))
    if fcd is None:
        raise ConfigError(str(run_dir), "fcd", "the run folder keeps no FCD (run with --fcd keep or gzip)")
    # path_positions over the run's FCD columns (read once for the 2x2 figure and this diagram)
    points, contacts = path_points(read_fcd_columns(fcd), edge_offsets(edges, lengths), run.contacts, every, edge_of)
    st = SpaceTime(length_m=sum(lengths[e] for e in edges), contacts=contacts)
    for vid, t, x, v in points:
        st.times[vid], st.positions_m[vid], st.speeds_mps[vid] = t, x, v
    return st


def plot_ring_case(ev_dir: Path, ice_dir: Path, out_path: Path, title: str) -> dict[str, dict]:
    """The reproduction's space-time figure of one case: EV and ICE side by side."""
    window = (RunFolder(ev_dir).summary or {}).get("window_s")
    attack = ((RunFolder(ev_dir).summary or {}).get("attack") or {}).get("name", "none")
    panels = [("(a) EV", ring_spacetime(ev_dir)), ("(b) ICE vehicle", ring_spacetime(ice_dir))]
    return plot_spacetime(panels, out_path, title, tuple(window) if window and attack != "none" else None)


def fcd_spacetime(fcd: Path, edges: Sequence[str] | None = None, route_vehicle: str | None = None,
                  collisions: Path | None = None, every: int = SAMPLE_EVERY) -> SpaceTime:
    """Any FCD: along `edges`, or the route of `route_vehicle`, or (neither) every edge in the order first driven on."""
    samples = list(iter_fcd(fcd))
    lengths = learned_lengths(samples)
    if edges is None:
        edges = route_of(samples, route_vehicle) if route_vehicle else route_of(samples, samples[0].vehicle_id) if samples else []
    contacts: dict[str, float] = {}
    if collisions is not None:
        if Path(collisions).suffix == ".csv":  # a run folder's collisions.csv
            events = _collisions_csv(Path(collisions))
        else:  # SUMO's --collision-output
            events = [(c.time_s, c.collider, c.victim) for c in read_collisions(collisions)]
        for t, *vehicles in events:
            for v in vehicles:
                contacts[v] = min(contacts.get(v, t), t)
    return path_positions(samples, edges, lengths, contacts, every)


def _collisions_csv(path: Path) -> list[tuple[float, str, str]]:
    """(time s, collider, victim) of a run folder's collisions.csv; bad input is a ConfigError naming the file."""
    if not path.is_file():
        raise ConfigError(str(path), "", "collisions file not found")
    try:
        rows = read_csv_rows(path)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ConfigError(str(path), "", f"cannot be read ({exc})") from None
    events = []
    for line, row in enumerate(rows, start=2):
        for column in ("time_s", "collider", "victim"):
            if row.get(column) is None:
                raise ConfigError(str(path), column, "missing column")
        try:
            time_s = float(row["time_s"])
        except ValueError:
            time_s = math.nan
        if not math.isfinite(time_s):
            raise ConfigError(str(path), f"line {line}: time_s", f"expected a time in s, got {row['time_s']!r}")
        events.append((time_s, row["collider"], row["victim"]))
    return events
