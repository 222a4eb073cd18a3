"""Whether a campaign draws its progress bar: only when asked and when stderr is a terminal
(a bar redrawn into a log file or a pipe is noise: hundreds of carriage-return lines)."""

from __future__ import annotations

import sys
from typing import TextIO


def show_progress(requested: bool, stream: TextIO | None = None) -> bool:
    stream = sys.stderr if stream is None else stream
    try:
        return bool(requested) and stream.isatty()
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False
