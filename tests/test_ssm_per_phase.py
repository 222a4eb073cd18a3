"""The SSM reduction per phase (sumo_attacks/run/devices.py, vectorised per conflict) against the
per-sample loop it replaced, on a hand-made SSM output: NA values, non-following encounter types,
spans of unequal length, pairs with and without an attacked vehicle, samples on phase bounds."""

from __future__ import annotations

import math
import random

import pytest

from sumo_attacks.core.schedule import Phase
from sumo_attacks.run.devices import _FOLLOWING_TYPES, _finite_or_nan, _floats, ssm_per_phase
from sumo_attacks.sumo.xmlsafe import iter_elements

PHASES = (Phase("pre", 0.0, 30.0), Phase("during", 30.0, 60.0), Phase("post", 60.0, 90.0))


def reference(path, phases, attacked):
    """The per-sample loop of before (kept here as the reference)."""
    attacked = set(attacked)
    min_ttc, max_drac, fleet_ttc = [math.inf] * len(phases), [-math.inf] * len(phases), [math.inf] * len(phases)
    for conflict in iter_elements(path, ("conflict",)):
        involved = conflict.get("ego") in attacked or conflict.get("foe") in attacked
        spans = {child.tag: child.get("values") for child in conflict}
        times, types = _floats(spans.get("timeSpan")), (spans.get("typeSpan") or "").split()
        ttcs, dracs = _floats(spans.get("TTCSpan")), _floats(spans.get("DRACSpan"))
        for k, t in enumerate(times):
            if k >= len(types) or types[k] not in _FOLLOWING_TYPES:
                continue
            ttc = ttcs[k] if k < len(ttcs) else math.nan
            drac = dracs[k] if k < len(dracs) else math.nan
            for i, phase in enumerate(phases):
                if not phase.contains(t):
                    continue
                if not math.isnan(ttc):
                    fleet_ttc[i] = min(fleet_ttc[i], ttc)
                    if involved:
                        min_ttc[i] = min(min_ttc[i], ttc)
                if involved and not math.isnan(drac):
                    max_drac[i] = max(max_drac[i], drac)
    return [{"min_ttc_s": _finite_or_nan(min_ttc[i]), "max_drac_mps2": _finite_or_nan(max_drac[i]),
             "min_ttc_fleet_s": _finite_or_nan(fleet_ttc[i])} for i in range(len(phases))]


def write_ssm(path, seed):
    rng = random.Random(seed)
    conflicts = []
    for c in range(12):
        n = rng.randint(1, 80)
        start = rng.choice([0.0, 25.0, 29.0, 55.0, 59.7])
        times = [round(start + 0.1 * k, 1) for k in range(n)] + ([30.0, 60.0] if c % 4 == 0 else [])
        types = [rng.choice(["1", "2", "3", "4", "0", "7"]) for _ in times][: len(times) - (c % 3)]
        ttc = ["NA" if rng.random() < 0.2 else f"{rng.uniform(0.1, 40):.2f}" for _ in times][: len(times) - (c % 2)]
        drac = ["NA" if rng.random() < 0.3 else f"{rng.uniform(0, 9):.2f}" for _ in times]
        ego, foe = rng.choice(["1", "2", "3", "4"]), rng.choice(["1", "5", "6"])
        conflicts.append(f'<conflict begin="{times[0]}" end="{times[-1]}" ego="{ego}" foe="{foe}">'
                         f'<timeSpan values="{" ".join(map(str, times))}"/><typeSpan values="{" ".join(types)}"/>'
                         f'<TTCSpan values="{" ".join(ttc)}"/><DRACSpan values="{" ".join(drac)}"/></conflict>')
    path.write_text('<?xml version="1.0"?><SSMLog>' + "".join(conflicts) + "</SSMLog>", encoding="utf-8")
    return path


def same(a, b):
    return all(x.keys() == y.keys() and all((math.isnan(x[k]) and math.isnan(y[k])) or x[k] == y[k] for k in x)
               for x, y in zip(a, b)) and len(a) == len(b)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("attacked", [("1",), ("2", "5"), ()])
def test_ssm_per_phase_equals_the_per_sample_loop(tmp_path, seed, attacked):
    path = write_ssm(tmp_path / "ssm.xml", seed)
    got, want = ssm_per_phase(path, PHASES, attacked), reference(path, PHASES, attacked)
    assert same(got, want), (got, want)


def test_the_hand_made_outputs_have_values_to_compare(tmp_path):
    rows = [ssm_per_phase(write_ssm(tmp_path / f"s{k}.xml", k), PHASES, ("1",)) for k in range(6)]
    assert sum(not math.isnan(r["min_ttc_s"]) for run in rows for r in run) >= 6
    assert sum(not math.isnan(r["max_drac_mps2"]) for run in rows for r in run) >= 6


@pytest.mark.parametrize("text", ["1.5 NA 2.25 0.000 1e-3 164432.602", "NA", "", None, "  1.0  2.0 ", "1.0\t2.0", "7",
                                  "1_000 2"])  # numpy refuses the last one, float() reads it
def test_span_parses_as_float_does(text):
    """numpy's parser on SUMO's single-spaced spans, float() itself on anything else: the same floats, bit for bit."""
    import numpy as np

    from sumo_attacks.run.devices import _span

    got = _span(text)
    want = np.array(_floats(text), dtype=float)
    assert got.dtype == float and got.tobytes() == want.tobytes()
    assert _span(text, 3).size == 3  # cut or padded with NaN


def test_span_refuses_what_float_refuses():
    from sumo_attacks.run.devices import _span

    with pytest.raises(ValueError):
        _span("1.0 x 2.0")


# ------------------------------------------------------------------ the fast reading of SUMO's own output

def lxml_conflicts(path):
    from sumo_attacks.run.devices import _SPANS

    return [(c.get("ego"), c.get("foe"), {ch.tag: ch.get("values") for ch in c if ch.tag in _SPANS})
            for c in iter_elements(path, ("conflict",))]


SUMO_LIKE = """<?xml version="1.0" encoding="UTF-8"?>

<!-- generated by Eclipse SUMO libsumo 1.28.0 (an option value with <, > and & in a comment: a&b) -->

<SSMLog>
    <conflict begin="0.000" end="0.066" ego="{ego}" foe="7">
        <timeSpan values="0.000 0.033 0.066"/>
        <typeSpan values="2 2 18"/>
        <egoPosition values="1.0,2.0 1.5,2.0 2.0,2.0"/>
        <conflictPoint values="NA NA NA"/>
        <TTCSpan values="4.50 NA 3.25"/>
        <DRACSpan values="0.10 0.20 NA"/>
    </conflict>
    <conflict begin="0.000" end="0.066" ego="{ego}" foe="8">
        <timeSpan values="0.000 0.033"/>
        <typeSpan values="1 1"/>
        <TTCSpan values="9.00 2.00"/>
        <DRACSpan values="0.30 0.40"/>
    </conflict>
</SSMLog>
"""


@pytest.mark.parametrize("seed", range(3))
def test_the_fast_reading_takes_what_lxml_takes(tmp_path, seed):
    from sumo_attacks.run.devices import _ssm_conflicts_fast

    for path in (write_ssm(tmp_path / "hand.xml", seed), tmp_path / "sumo.xml"):
        if path.name == "sumo.xml":
            path.write_text(SUMO_LIKE.format(ego="3"), encoding="utf-8")
        fast = _ssm_conflicts_fast(path)
        assert fast is not None  # SUMO's layout: no fallback
        assert fast == lxml_conflicts(path)


@pytest.mark.parametrize("change", ["escaped id", "doctype", "truncated", "unclosed conflict", "bare conflict"])
def test_what_is_not_plainly_sumos_output_goes_through_the_xml_parser(tmp_path, change):
    """An escaped character, a doctype, a cut file: the safe parser decides, as before the fast path."""
    from sumo_attacks.core.errors import ConfigError
    from sumo_attacks.run.devices import _ssm_conflicts_fast

    text = SUMO_LIKE.format(ego="a&amp;b" if change == "escaped id" else "3")
    if change == "doctype":
        text = text.replace("<SSMLog>", '<!DOCTYPE SSMLog [<!ENTITY e "x">]>\n<SSMLog>', 1)
    elif change == "truncated":
        text = text[: text.index("</conflict>") + len("</conflict>")]  # a whole first conflict, then the end
    elif change == "unclosed conflict":
        text = text.replace("</conflict>\n</SSMLog>", "\n</SSMLog>")
    elif change == "bare conflict":  # well-formed, but not how SUMO writes a conflict: lxml reads it
        text = text.replace("</SSMLog>", '<conflict><timeSpan values="0.0"/><typeSpan values="2"/>'
                            '<TTCSpan values="0.5"/><DRACSpan values="7.0"/></conflict>\n</SSMLog>')
    path = tmp_path / "ssm.xml"
    path.write_text(text, encoding="utf-8")
    assert _ssm_conflicts_fast(path) is None
    if change == "escaped id":  # read by lxml, with its escape decoded: the attacked vehicle "a&b" is found
        rows = ssm_per_phase(path, PHASES, ("a&b",))
        assert rows[0]["min_ttc_s"] == 2.0 and rows[0]["max_drac_mps2"] == 0.4
        assert ssm_per_phase(path, PHASES, ("a&amp;b",))[0]["min_ttc_s"] != 2.0
    elif change == "bare conflict":  # its sample counts for the fleet
        assert ssm_per_phase(path, PHASES, ("3",))[0]["min_ttc_fleet_s"] == 0.5
    else:
        with pytest.raises(ConfigError):
            ssm_per_phase(path, PHASES, ("3",))


def test_sumo_like_output_per_phase(tmp_path):
    """The two conflicts above: following types only (18 is not), NA skipped, both pairs of vehicle 3."""
    path = tmp_path / "ssm.xml"
    path.write_text(SUMO_LIKE.format(ego="3"), encoding="utf-8")
    pre = ssm_per_phase(path, PHASES, ("3",))[0]
    assert pre == {"min_ttc_s": 2.0, "max_drac_mps2": 0.4, "min_ttc_fleet_s": 2.0}
    assert math.isnan(ssm_per_phase(path, PHASES, ("9",))[0]["min_ttc_s"])
    assert ssm_per_phase(path, PHASES, ("9",))[0]["min_ttc_fleet_s"] == 2.0
