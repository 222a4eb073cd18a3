"""When an attack is on: one or more windows [start_s, end_s), and how to build them from text.

Command-line / config syntax (all times in simulation seconds):

    --window 60:90                  one window
    --window 60:90,120:150          several windows (sorted, must not overlap)
    --window 60:300 --intermittent 10:30
                                    on for 10 s at the start of every 30 s within 60..300:
                                    60:70, 90:100, ..., 270:280 (the last is cut at the span's end)
    --window 60:300 --random-onset 30
                                    one 30 s window starting at a seeded random instant, so that
                                    it lies inside 60..300 (seed: --seed, 0 if not given)

`--intermittent` and `--random-onset` each need exactly one `--window` span and exclude each other.
"""

from __future__ import annotations

import math
import random
import re
from dataclasses import dataclass

from sumo_attacks.core.errors import ConfigError

#: a plain decimal number as written on a command line (float() would also take "1_0", "١" or "nan")
_DECIMAL = re.compile(r"\s*[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?\s*", re.ASCII)
#: the most windows --intermittent may make (each is checked at every step)
MAX_WINDOWS = 100_000


def _decimal(text: str) -> float:
    """A plain ASCII decimal number (ValueError otherwise, as float() raises)."""
    if not _DECIMAL.fullmatch(text):
        raise ValueError(text)
    return float(text)


@dataclass(frozen=True)
class Phase:
    """A named span of a run the metrics are measured over, half-open [start_s, end_s)."""

    name: str
    start_s: float
    end_s: float

    def contains(self, time_s: float) -> bool:
        return self.start_s <= time_s < self.end_s


@dataclass(frozen=True)
class Schedule:
    windows: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        windows = tuple(sorted((float(a), float(b)) for a, b in self.windows))
        object.__setattr__(self, "windows", windows)
        if not windows:
            raise ConfigError("schedule", "window", "at least one attack window is needed")
        for start, end in windows:
            if not (math.isfinite(start) and math.isfinite(end)) or start < 0 or end <= start:
                raise ConfigError("schedule", "window", f"{start:g}:{end:g} is not a window 0 <= START < END")
        for (_, end0), (start1, _) in zip(windows, windows[1:]):
            if start1 < end0:
                raise ConfigError("schedule", "window", f"windows overlap at {start1:g} s")

    @classmethod
    def single(cls, start_s: float, end_s: float) -> "Schedule":
        return cls(((start_s, end_s),))

    @classmethod
    def intermittent(cls, start_s: float, end_s: float, on_s: float, period_s: float) -> "Schedule":
        """On for `on_s` at the start of every `period_s`, from start_s until end_s."""
        if not (0 < on_s <= period_s) or not math.isfinite(period_s):
            raise ConfigError("--intermittent", f"{on_s:g}:{period_s:g}", "expected ON:PERIOD with 0 < ON <= PERIOD")
        count = math.ceil((end_s - start_s) / period_s - 1e-9)
        if count > MAX_WINDOWS:  # before: a period of 1e-9 s looped (and grew a list) for hours
            raise ConfigError("--intermittent", f"{on_s:g}:{period_s:g}", f"would cut the --window span into {count:.3g} "
                              f"windows (at most {MAX_WINDOWS}): choose a longer PERIOD")
        windows = []
        k = 0
        while True:
            a = start_s + k * period_s
            if a >= end_s - 1e-9:
                break
            windows.append((a, min(a + on_s, end_s)))
            k += 1
        return cls(tuple(windows))

    @classmethod
    def random_onset(cls, start_s: float, end_s: float, duration_s: float, seed: int) -> "Schedule":
        """One window of `duration_s` whose start is drawn uniformly (seeded) so it fits in the span."""
        if not (0 < duration_s <= end_s - start_s):
            raise ConfigError("--random-onset", f"{duration_s:g}", f"expected a duration in (0, {end_s - start_s:g}] s, the --window span")
        onset = random.Random(f"sumo-attacks-onset:{seed}").uniform(start_s, end_s - duration_s)
        onset = round(onset, 3)  # SUMO's clock ticks in whole milliseconds
        return cls(((onset, onset + duration_s),))

    def active(self, time_s: float) -> bool:
        for start, end in self.windows:  # a loop, not any(): asked once per step
            if start <= time_s < end:
                return True
        return False

    def recording(self, time_s: float, history_s: float) -> bool:
        """True while past perceptions must be kept: from history_s before a window to its end."""
        for start, end in self.windows:
            if start - history_s - 1.0 <= time_s < end:
                return True
        return False

    @property
    def first_start_s(self) -> float:
        return min(start for start, _ in self.windows)

    @property
    def last_end_s(self) -> float:
        return max(end for _, end in self.windows)

    def text(self) -> str:
        return ",".join(f"{a:g}:{b:g}" for a, b in self.windows)


def parse_windows(text: str, option: str = "--window") -> tuple[tuple[float, float], ...]:
    """`60:90` or `60:90,120:150`."""
    out = []
    for part in text.split(","):
        start, sep, end = part.strip().partition(":")
        try:
            window = (_decimal(start), _decimal(end))
        except ValueError:
            raise ConfigError(option, text, "expected START:END[,START:END...] in seconds, e.g. 60:90") from None
        if not sep or not all(math.isfinite(x) for x in window):
            raise ConfigError(option, text, "expected START:END[,START:END...] in seconds, e.g. 60:90")
        out.append(window)
    return tuple(out)


def parse_schedule(window: str, intermittent: str | None = None, random_onset: str | None = None, seed: int = 0) -> Schedule:
    """The Schedule the `--window`, `--intermittent ON:PERIOD` and `--random-onset DURATION` options describe."""
    windows = parse_windows(window)
    try:
        if intermittent is None and random_onset is None:
            return Schedule(windows)
        if intermittent is not None and random_onset is not None:
            raise ConfigError("--intermittent", intermittent, "cannot be combined with --random-onset")
        option = "--intermittent" if intermittent is not None else "--random-onset"
        if len(windows) != 1:
            raise ConfigError(option, window, "needs exactly one --window START:END span")
        (start, end), = windows
        Schedule(windows)  # the span itself must be a valid window
        if intermittent is not None:
            on, sep, period = intermittent.partition(":")
            try:
                on_s, period_s = _decimal(on), _decimal(period)
            except ValueError:
                raise ConfigError("--intermittent", intermittent, "expected ON:PERIOD in seconds, e.g. 10:30") from None
            if not sep:
                raise ConfigError("--intermittent", intermittent, "expected ON:PERIOD in seconds, e.g. 10:30")
            return Schedule.intermittent(start, end, on_s, period_s)
        try:
            duration_s = _decimal(str(random_onset))
        except ValueError:
            raise ConfigError("--random-onset", str(random_onset), "expected a duration in seconds, e.g. 30") from None
        return Schedule.random_onset(start, end, duration_s, seed)
    except ConfigError as exc:
        if exc.source == "schedule":
            raise ConfigError("--window", window, exc.problem) from None
        raise


def first_step_in(window: tuple[float, float], step_s: float, begin_s: float = 0.0) -> float | None:
    """The first time the attack can act in `window`: a step's end begin_s + k * step_s (k >= 1, the
    times the engine sees after each simulation step), or None when the window holds none."""
    start, end = window
    k = max(1, math.ceil((start - begin_s) / step_s - 1e-9))
    t = begin_s + k * step_s
    return t if t < end - 1e-9 else None


def check_steps(schedule: Schedule, step_s: float, begin_s: float, source: str) -> None:
    """Every window must hold a simulation step: in one that does not the attack never acts, and
    the run would be a baseline labelled as an attack."""
    for window in schedule.windows:
        if first_step_in(window, step_s, begin_s) is None:
            raise ConfigError("--window", schedule.text(), f"{window[0]:g}:{window[1]:g} holds no simulation step "
                              f"(steps of {step_s:g} s from {begin_s:g} s, {source}): the attack would never act in it")


def check_within(schedule: Schedule, begin_s: float, end_s: float | None, source: str, begin_source: str | None = None) -> None:
    """A window outside the simulated time [begin_s, end_s] is bad input (end_s None: unknown end).
    `source` names where end_s came from, `begin_source` (default: source) where begin_s did."""
    if schedule.first_start_s < begin_s:
        raise ConfigError("--window", schedule.text(), f"starts before the simulation begins ({begin_s:g} s, "
                          f"{begin_source or source})")
    if end_s is not None and schedule.last_end_s > end_s + 1e-9:
        raise ConfigError("--window", schedule.text(), f"ends after the simulation ends ({end_s:g} s, {source})")


def parse_window(text: str) -> list[float]:
    start, sep, end = text.partition(":")
    if not (_DECIMAL.fullmatch(start) and _DECIMAL.fullmatch(end)):
        raise ConfigError("--window", text, "expected START:END in seconds, e.g. 60:90")
    try:
        window = [float(start), float(end)]
    except ValueError:
        raise ConfigError("--window", text, "expected START:END in seconds, e.g. 60:90") from None
    if not sep or not all(math.isfinite(x) for x in window):
        raise ConfigError("--window", text, "expected START:END in seconds, e.g. 60:90")
    return window
