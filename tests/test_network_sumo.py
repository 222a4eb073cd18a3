"""The ring network generated with netconvert: reproducible, exactly its length, never capping speed."""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_attacks.cli import main
from sumo_attacks.sumo.network import REFERENCE_RING_FILE, RingSpec, net_content, write_ring_net
from sumo_attacks.core.resources import bundled_network_path
from sumo_attacks.sumo.vehicle_types import paper_vehicle_types
from sumo_attacks.sumo.xmlsafe import parse

pytestmark = pytest.mark.sumo


def _lanes(path: Path) -> list[tuple[str, float, float]]:
    """(lane id, length_m, speed_mps) of every lane of a normal (non-internal) edge."""
    root = parse(path).getroot()
    out = []
    for edge in root.iter("edge"):
        if edge.get("function") == "internal":
            continue
        for lane in edge.iter("lane"):
            out.append((lane.get("id"), float(lane.get("length")), float(lane.get("speed"))))
    return out


@pytest.fixture(scope="module")
def reference_net() -> Path:
    path = bundled_network_path(REFERENCE_RING_FILE)
    assert path is not None, "networks/ring300.net.xml is missing"
    return path


def test_regenerated_ring_equals_committed_reference(tmp_path, reference_net):
    fresh = write_ring_net(RingSpec(), tmp_path / "ring.net.xml")
    assert net_content(fresh) == net_content(reference_net)


def test_reference_ring_is_exactly_300_m_and_has_no_internal_lanes(reference_net):
    lanes = _lanes(reference_net)
    assert len(lanes) == 4
    assert sum(length for _, length, _ in lanes) == pytest.approx(300.0, abs=1e-9)
    root = parse(reference_net).getroot()
    assert not [e for e in root.iter("edge") if e.get("function") == "internal"]


def test_sumolib_sees_a_closed_300_m_loop(reference_net):
    import sumolib

    net = sumolib.net.readNet(str(reference_net))
    edges = net.getEdges()
    assert sum(e.getLength() for e in edges) == pytest.approx(300.0, abs=1e-9)
    for edge in edges:  # every edge has exactly one successor: a loop
        assert len(edge.getOutgoing()) == 1


def test_lane_speed_above_every_vtype_max_speed(reference_net):
    fastest = max(t.max_speed_mps for t in paper_vehicle_types().values())
    assert all(speed > fastest for _, _, speed in _lanes(reference_net))


def test_net_ring_command_other_length(tmp_path, capsys):
    output = tmp_path / "nets" / "ring450.net.xml"
    assert main(["net", "ring", "--length", "450", "--output", str(output)]) == 0
    assert str(output) in capsys.readouterr().out
    lanes = _lanes(output)
    assert sum(length for _, length, _ in lanes) == pytest.approx(450.0, abs=1e-9)
