"""Property-based tests (hypothesis) of the attack transforms, the controller's clamp, History
and the metrics. Pure: no SUMO."""

from __future__ import annotations

import math
import random
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from controller_fakes import OneCarSession
from sumo_attacks.attacks import build_attack
from sumo_attacks.attacks.base import registered
from sumo_attacks.run.scenario import Phase
from sumo_attacks.run.controller import AttackController
from sumo_attacks.core.idm import IdmParams
from sumo_attacks.run.metrics import PhaseAccumulator, metrics_from_fcd
from sumo_attacks.core.perception import History, Perceived, Perception, VehicleState
from sumo_attacks.core.schedule import Schedule

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

speeds = st.floats(min_value=0.0, max_value=60.0, allow_nan=False)
gaps = st.one_of(st.floats(min_value=0.0, max_value=2000.0, allow_nan=False), st.just(math.inf))
lengths = st.floats(min_value=0.5, max_value=20.0, allow_nan=False)


@st.composite
def chains(draw, min_size: int = 1, max_size: int = 8) -> tuple[VehicleState, ...]:
    n = draw(st.integers(min_size, max_size))
    out = []
    for z in range(n):
        gap = draw(gaps) if z == n - 1 else draw(st.floats(min_value=0.0, max_value=2000.0, allow_nan=False))
        out.append(VehicleState(str(z), draw(speeds), gap, draw(lengths)))
    return tuple(out)


@st.composite
def perceptions(draw, time_s: float | None = None) -> Perception:
    t = draw(st.floats(min_value=0.0, max_value=1e4, allow_nan=False)) if time_s is None else time_s
    return Perception(t, draw(chains()))


@st.composite
def timelines(draw) -> tuple[list[Perception], list[float]]:
    """Perceptions on SUMO's millisecond clock (step 1..1000 ms) and the whole seconds among them."""
    step_ms = draw(st.one_of(st.sampled_from([1, 10, 20, 25, 33, 40, 50, 100, 125, 200, 250, 500, 1000]),
                             st.integers(1, 1000)))
    steps = draw(st.integers(1, 400))
    start_ms = draw(st.integers(0, 5000))
    times = [(start_ms + k * step_ms) / 1000.0 for k in range(steps)]
    whole = [t for t in times if abs(t - round(t)) < 1e-9]
    assume(whole)
    rng = random.Random(draw(st.integers(0, 2**32 - 1)))  # many chains, cheaply
    items = []
    for t in times:
        n = rng.randint(2, 5)
        chain = tuple(
            VehicleState(str(z), rng.uniform(0.0, 60.0), math.inf if z == n - 1 and rng.random() < 0.2
                         else rng.uniform(0.0, 300.0), rng.uniform(0.5, 20.0))
            for z in range(n)
        )
        items.append(Perception(t, chain))
    return items, whole


def _history_until(items: list[Perception], t: float) -> tuple[History, Perception]:
    history = History()
    now = None
    for p in items:
        if p.time_s > t + 1e-12:
            break
        history.append(p)
        now = p
    assert now is not None
    return history, now


# --------------------------------------------------------------------------- BA


@SETTINGS
@given(
    now=perceptions(),
    hidden=st.integers(0, 6),
    cap=st.floats(min_value=0.0, max_value=500.0, allow_nan=False),
    include_lengths=st.booleans(),
)
def test_ba_gap_is_capped_and_never_below_the_true_gap_up_to_the_cap(now, hidden, cap, include_lengths):
    attack = build_attack("ba", {"hidden": hidden, "max_gap_m": cap, "include_lengths": include_lengths})
    perceived = attack.perceive(now, History(), now)
    assert perceived.gap_m <= cap
    assert perceived.gap_m >= min(now.gap_m, cap)
    assert perceived.speed_mps == now.speed_mps


@SETTINGS
@given(now=perceptions(), hidden=st.integers(0, 6))
def test_ba_with_a_huge_cap_sees_the_sum_of_the_hidden_gaps(now, hidden):
    attack = build_attack("ba", {"hidden": hidden, "max_gap_m": 1e300})
    expected = sum(now.gap_of(z) for z in range(hidden + 1))
    assert attack.perceive(now, History(), now).gap_m == min(expected, 1e300)


# --------------------------------------------------------------------------- zero-parameter limits


@SETTINGS
@given(data=timelines(), pick=st.integers(0, 10**6))
def test_dpda_with_zero_delay_is_no_attack_at_whole_seconds(data, pick):
    items, whole = data
    t = whole[pick % len(whole)]
    history, now = _history_until(items, t)
    dpda = build_attack("dpda", {"delay_s": 0.0}).perceive(now, history, items[0])
    none = build_attack("none").perceive(now, history, items[0])
    assert dpda == none


@SETTINGS
@given(data=timelines(), pick=st.integers(0, 10**6), offset=st.integers(1, 4))
def test_ma_with_zero_delay_is_pa_at_whole_seconds(data, pick, offset):
    items, whole = data
    t = whole[pick % len(whole)]
    history, now = _history_until(items, t)
    ma = build_attack("ma", {"delay_s": 0.0, "source_offset": offset}).perceive(now, history, items[0])
    pa = build_attack("pa", {"source_offset": offset}).perceive(now, history, items[0])
    assert ma == pa


@SETTINGS
@given(
    now=perceptions(),
    onset_time=st.floats(min_value=0.0, max_value=1e4, allow_nan=False),
    omega=st.floats(min_value=-100.0, max_value=100.0, allow_nan=False),
)
def test_ava_with_k_zero_is_no_attack(now, onset_time, omega):
    onset = Perception(min(onset_time, now.time_s), now.chain)
    ava = build_attack("ava", {"k": 0.0, "omega_radps": omega}).perceive(now, History(), onset)
    assert ava == build_attack("none").perceive(now, History(), onset)


# --------------------------------------------------------------------------- the controller's clamp


class _FakeSession(OneCarSession):
    """The calls AttackController makes, answered from one fixed perception."""

    def __init__(self, perception: Perception, dt: float):
        super().__init__(perception.time_s, dt)
        self.perception = perception
        self.commanded: list[float] = []

    def perceive(self, vid, vehicles_ahead, lookahead_m):
        return self.perception

    def take_over(self, vid, speed_mode):
        pass

    def command_speed(self, vid, speed):
        self.commanded.append(speed)

    def release(self, vid):
        pass

    def speed_cap_mps(self, vid):
        return None  # no lane limit below the vType's maxSpeed

    def position_m(self, vid):
        return 0.0

    def junction_limit(self, vid, speed, dt, commanded_mps=None):
        return None, False  # an open road: no light, no lane end, no junction foe

    def release_if_present(self, vid):
        return True


idm_params = st.builds(
    IdmParams,
    accel_mps2=st.floats(0.1, 5.0),
    decel_mps2=st.floats(0.1, 10.0),
    delta=st.floats(1.0, 8.0),
    min_gap_m=st.floats(0.0, 5.0),
    tau_s=st.floats(0.1, 3.0),
    desired_speed_mps=st.floats(1.0, 60.0),
)


def _attacks_driving_idm():
    out = []
    for name in registered():
        attack = build_attack(name)
        if getattr(attack, "mode", None) == "hold":
            continue
        out.append(attack)
    out.append(build_attack("ava", {"form": "cos", "omega_radps": 3.0}))
    out.append(build_attack("ba", {"hidden": 3, "max_gap_m": 0.0}))
    return out


@SETTINGS
@given(
    chain=chains(1, 6),
    time_s=st.floats(min_value=0.0, max_value=1000.0, allow_nan=False),
    params=idm_params,
    emergency=st.floats(0.5, 15.0),
    dt_ms=st.integers(1, 1000),
    which=st.integers(0, 1000),
    overlap=st.floats(min_value=-10.0, max_value=0.0),
)
def test_idm_acceleration_after_the_clamp_is_bounded(chain, time_s, params, emergency, dt_ms, which, overlap):
    if overlap < 0:  # the vehicle overlaps its leader (after a collision SUMO reports a negative gap)
        chain = (VehicleState(chain[0].vehicle_id, chain[0].speed_mps, overlap, chain[0].length_m), *chain[1:])
    attacks = _attacks_driving_idm()
    attack = attacks[which % len(attacks)]
    seen: list[float] = []
    controller = AttackController(
        attack=attack,
        targets=("0",),
        schedule=Schedule.single(0.0, 1e9),
        idm_for=lambda vid: params,
        emergency_decel_mps2=emergency,
        on_command=lambda vid, truth, perceived, accel: seen.append(accel),
    )
    session = _FakeSession(Perception(time_s, chain), dt_ms / 1000.0)
    controller.after_step(session)
    assert len(seen) == 1 and len(session.commanded) == 1
    assert -emergency <= seen[0] <= params.accel_mps2
    assert math.isfinite(session.commanded[0]) and session.commanded[0] >= 0.0


# --------------------------------------------------------------------------- History


@SETTINGS
@given(
    offsets_ms=st.lists(st.integers(1, 2000), min_size=1, max_size=60),
    start_ms=st.integers(0, 10_000),
    query=st.floats(min_value=-10.0, max_value=200.0, allow_nan=False),
)
def test_history_at_is_the_latest_sample_at_or_before_t(offsets_ms, start_ms, query):
    times, t_ms = [], start_ms
    for d in offsets_ms:
        t_ms += d
        times.append(t_ms / 1000.0)
    history = History()
    for i, t in enumerate(times):
        history.append(Perception(t, (VehicleState(str(i), float(i), 1.0, 5.0),)))
    got = history.at(query)
    earlier = [t for t in times if t <= query + 1e-9]
    expected = max(earlier) if earlier else times[0]
    assert got.time_s == expected


@SETTINGS
@given(
    step_ms=st.integers(1, 500),
    steps=st.integers(2, 300),
    horizon=st.floats(min_value=0.0, max_value=20.0, allow_nan=False),
    back=st.floats(min_value=0.0, max_value=1.0),
)
def test_history_keeps_what_its_horizon_promises(step_ms, steps, horizon, back):
    """Pruning never drops a sample that a query within horizon_s of now needs."""
    full, pruned = History(), History(horizon)
    for k in range(steps):
        p = Perception(k * step_ms / 1000.0, (VehicleState("v", float(k), 1.0, 5.0),))
        full.append(p)
        pruned.append(p)
    latest = full.latest.time_s
    query = latest - back * horizon
    assert pruned.at(query) == full.at(query)


# --------------------------------------------------------------------------- metrics


@st.composite
def fcd_streams(draw):
    vehicles = draw(st.integers(1, 6))
    steps = draw(st.integers(1, 40))
    samples = []
    for k in range(steps):
        t = k * 0.5
        for v in range(vehicles):
            gap = draw(st.one_of(st.none(), st.floats(0.0, 300.0)))
            samples.append((t, str(v + 1), draw(st.floats(0.0, 50.0)), gap))
    return samples


PHASES = (Phase("a", 0.0, 7.5), Phase("b", 5.0, 20.0), Phase("c", 19.0, 30.0))


def _close(x: float, y: float) -> bool:
    return (math.isnan(x) and math.isnan(y)) or math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-9)


def _same_metrics(a, b) -> bool:
    for ma, mb in zip(a, b, strict=True):
        if (ma.phase, ma.vehicles, ma.valid) != (mb.phase, mb.vehicles, mb.valid):
            return False
        for column in ("v_avg_mps", "vsd_mean_mps", "ssd_mean_m", "thw_mean_s"):
            if not _close(getattr(ma, column), getattr(mb, column)):
                return False
    return True


@SETTINGS
@given(samples=fcd_streams(), seed=st.integers(0, 2**32 - 1))
def test_metrics_do_not_depend_on_sample_order(samples, seed):
    shuffled = list(samples)
    random.Random(seed).shuffle(shuffled)
    results = []
    for stream in (samples, shuffled):
        acc = PhaseAccumulator(PHASES)
        for sample in stream:
            acc.add(*sample)
        results.append(acc.result())
    assert _same_metrics(*results)


def _fcd_xml(samples, order: list[str]) -> str:
    by_time: dict[float, dict[str, tuple]] = {}
    for t, vid, speed, gap in samples:
        by_time.setdefault(t, {})[vid] = (speed, gap)
    lines = ['<?xml version="1.0"?>', "<fcd-export>"]
    for t in sorted(by_time):
        lines.append(f'  <timestep time="{t:.2f}">')
        for vid in order:
            if vid not in by_time[t]:
                continue
            speed, gap = by_time[t][vid]
            leader = f'leaderID="x" leaderGap="{gap!r}"' if gap is not None else 'leaderID="" leaderGap="-1.00"'
            lines.append(f'    <vehicle id="{vid}" type="t" speed="{speed!r}" pos="0" lane="e0_0" {leader}/>')
        lines.append("  </timestep>")
    lines.append("</fcd-export>")
    return "\n".join(lines) + "\n"


@SETTINGS
@given(samples=fcd_streams(), seed=st.integers(0, 2**32 - 1), first=st.one_of(st.none(), st.floats(0.0, 30.0)))
def test_metrics_from_fcd_do_not_depend_on_vehicle_order(samples, seed, first):
    ids = sorted({s[1] for s in samples})
    permuted = list(ids)
    random.Random(seed).shuffle(permuted)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, order in enumerate((ids, permuted)):
            path = Path(tmp) / f"fcd{i}.xml"
            path.write_text(_fcd_xml(samples, order), encoding="utf-8")
            results.append(metrics_from_fcd(path, PHASES, first_collision_s=first))
    assert _same_metrics(*results)
    # and both agree with the accumulator fed straight from the samples
    acc = PhaseAccumulator(PHASES)
    for sample in samples:
        acc.add(*sample)
    assert _same_metrics(results[0], acc.result(first))


@SETTINGS
@given(samples=fcd_streams())
def test_metrics_respect_their_definitions(samples):
    """V_avg lies within the sampled speeds of its phase; deviations are >= 0."""
    acc = PhaseAccumulator(PHASES)
    for sample in samples:
        acc.add(*sample)
    for phase, m in zip(PHASES, acc.result()):
        inside = [s for s in samples if phase.contains(s[0])]
        if not inside:
            assert m.vehicles == 0 and math.isnan(m.v_avg_mps)
            continue
        lo, hi = min(s[2] for s in inside), max(s[2] for s in inside)
        assert lo - 1e-9 <= m.v_avg_mps <= hi + 1e-9
        assert m.vsd_mean_mps >= 0.0
        assert math.isnan(m.ssd_mean_m) or m.ssd_mean_m >= 0.0


def test_perceived_truth_is_the_identity_of_none():
    p = Perception(1.0, (VehicleState("1", 3.0, 10.0, 5.0), VehicleState("2", 4.0, 12.0, 5.0)))
    assert build_attack("none").perceive(p, History(), p) == Perceived(3.0, 10.0, 1.0)
