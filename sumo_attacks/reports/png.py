"""Writing a matplotlib figure as a PNG atomically (a half-written figure is never seen), then closing it."""

from __future__ import annotations

from pathlib import Path


def save_png(fig, out_path: Path, dpi: int = 110) -> Path:
    import matplotlib.pyplot as plt  # only drawing code calls this: matplotlib is already loaded

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(f".{out_path.stem}.part{out_path.suffix}")
    try:
        fig.savefig(tmp, dpi=dpi)
        tmp.replace(out_path)
    except BaseException:  # a full disk, an interrupt: no half-written figure left behind
        tmp.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return out_path
