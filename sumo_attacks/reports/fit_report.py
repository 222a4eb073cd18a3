"""report.md's section "Which reading reproduces the paper best", from DIR/fit.csv (written by
`reproduce --fit`, sumo_attacks/campaigns/fit.py, which defines the residual)."""

from __future__ import annotations

from pathlib import Path

#: the residual term of a cell or collision that one side has and the other has not, and the cap of
#: any cell's term, in units of the cell tolerance
MISS_PENALTY = 10.0


from sumo_attacks.reports.paper_tables import ATTACK_LABEL, ATTACK_ORDER, md_table
from sumo_attacks.reports.run_folder import read_csv_rows


def render_fit_section(out_dir: Path) -> str:
    """The report section from DIR/fit.csv ('' when there is none)."""
    rows = read_csv_rows(Path(out_dir) / "fit.csv")
    if not rows:
        return ""
    body = []
    for attack in ATTACK_ORDER:
        mine = [r for r in rows if r["attack"] == attack]
        if not mine:
            continue
        default = next((r for r in mine if r["default"] == "yes"), None)
        best = next((r for r in mine if r["best"] == "yes"), None)
        cell = lambda r: "n/a¹" if r is None or r["residual"] == "" else f"{float(r['residual']):.2f}"  # noqa: E731
        body.append([ATTACK_LABEL[attack], default["params"] if default else "n/a¹", cell(default),
                     best["params"] if best else "n/a¹", cell(best), str(len(mine))])
    return "\n".join([
        "## Which reading reproduces the paper best", "",
        "From `reproduce --fit` (DIR/fit.csv, runs in DIR/fit/): each attack's readings run in its table scenario, EV and ICE. "
        "Residual: the mean, over the paper's during/post cells of its attack table, of |ours - paper| / the cell's tolerance, "
        f"capped at {MISS_PENALTY:g}, which is also the term for a phase or collision one side has and the other has not, and the collision-time difference in s "
        "where the paper states a time (sumo_attacks/campaigns/fit.py). 0 is the paper; 1 is at the edge of agreement.", "",
        md_table(["Attack", "Default reading", "Residual", "Best reading", "Residual", "Readings tried"], body), ""])
