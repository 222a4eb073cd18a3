"""Attack schedules: several windows, intermittent, seeded random onset, parsing, bounds."""

from __future__ import annotations

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.core.schedule import Schedule, check_within, parse_schedule, parse_windows


def test_single_window_is_half_open():
    s = parse_schedule("60:90")
    assert s.windows == ((60.0, 90.0),)
    assert not s.active(59.999) and s.active(60.0) and s.active(89.999) and not s.active(90.0)


def test_several_windows_are_sorted_and_gaps_are_off():
    s = parse_schedule("120:150,60:90")
    assert s.windows == ((60.0, 90.0), (120.0, 150.0))
    assert s.active(70) and not s.active(100) and s.active(130)
    assert (s.first_start_s, s.last_end_s) == (60.0, 150.0)


def test_overlapping_windows_are_refused():
    with pytest.raises(ConfigError, match="overlap"):
        parse_schedule("60:90,80:100")


@pytest.mark.parametrize("text", ["60", "a:b", "60:", "90:60", "60:inf", "-5:3"])
def test_bad_window_text_is_a_config_error(text):
    with pytest.raises(ConfigError) as err:
        parse_schedule(text)
    assert err.value.source == "--window"


def test_intermittent_on_x_every_y_within_the_span():
    s = parse_schedule("60:125", intermittent="10:30")
    assert s.windows == ((60.0, 70.0), (90.0, 100.0), (120.0, 125.0))  # the last cut at the span's end
    assert s.active(65) and not s.active(75) and s.active(95)


def test_intermittent_needs_on_not_longer_than_period():
    with pytest.raises(ConfigError, match="ON <= PERIOD"):
        parse_schedule("60:120", intermittent="40:30")


def test_intermittent_needs_one_span():
    with pytest.raises(ConfigError, match="exactly one"):
        parse_schedule("60:90,100:120", intermittent="5:10")


def test_random_onset_is_seeded_and_fits_the_span():
    a = parse_schedule("60:300", random_onset="30", seed=7)
    b = parse_schedule("60:300", random_onset="30", seed=7)
    starts = {parse_schedule("60:300", random_onset="30", seed=k).first_start_s for k in range(20)}
    assert a == b
    assert len(starts) > 10  # different seeds, different onsets
    for k in range(50):
        s = parse_schedule("60:300", random_onset="30", seed=k)
        (start, end), = s.windows
        assert 60.0 <= start and end <= 300.0 + 1e-9 and end - start == pytest.approx(30.0)


def test_random_onset_longer_than_span_is_refused():
    with pytest.raises(ConfigError):
        parse_schedule("60:80", random_onset="30")


def test_intermittent_and_random_onset_exclude_each_other():
    with pytest.raises(ConfigError, match="cannot be combined"):
        parse_schedule("60:300", intermittent="5:10", random_onset="30")


def test_recording_starts_history_before_each_window():
    s = Schedule(((60.0, 90.0), (200.0, 210.0)))
    assert s.recording(60 - 6 - 0.5, history_s=6.0)
    assert not s.recording(150.0, history_s=6.0)
    assert s.recording(193.5, history_s=6.0)


def test_window_outside_the_simulation_is_refused():
    s = parse_windows("100:400")
    with pytest.raises(ConfigError, match="ends after"):
        check_within(Schedule(s), 0.0, 300.0, "cfg")
    with pytest.raises(ConfigError, match="starts before"):
        check_within(Schedule(((10.0, 20.0),)), 50.0, 300.0, "cfg")
    check_within(Schedule(s), 0.0, None, "cfg")  # no end known: accepted
