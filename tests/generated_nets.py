"""Small generated SUMO networks shared by the SUMO-marked tests (netgenerate, netconvert, randomTrips)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def sumo_release() -> tuple[int, ...]:
    """The installed SUMO release, (1, 28, 0)."""
    from importlib.metadata import version

    return tuple(int(x) for x in version("eclipse-sumo").split(".")[:3] if x.isdigit())


def binary(name: str) -> str:
    from sumolib import checkBinary

    return checkBinary(name)


def write_sumocfg(d: Path, net: str, routes: str, end_s: float, additional: str = "", step_length_s: float = 0.5) -> Path:
    """d/scenario.sumocfg naming these files, from 0 to end_s at step_length_s."""
    extra = f'<additional-files value="{additional}"/>' if additional else ""
    cfg = d / "scenario.sumocfg"
    cfg.write_text(f"""<configuration>
  <input><net-file value="{net}"/><route-files value="{routes}"/>{extra}</input>
  <time><begin value="0"/><end value="{end_s:g}"/><step-length value="{step_length_s:g}"/></time>
</configuration>
""", encoding="utf-8")
    return cfg


def one_lane_grid(d: Path, junction_type: str, vtype_attributes: str = 'sigma="0" speedDev="0"', *options: str,
                  period_s: float = 1.0, trips_end_s: float = 150.0, end_s: float = 200.0, size: int = 3) -> Path:
    """A size x size (3x3) one-lane grid of `junction_type` junctions with left turns (netgenerate, with
    these extra options), randomTrips demand every period_s for trips_end_s (seed 42) and the default vType
    with these attributes, end_s at 0.5 s steps; returns its .sumocfg."""
    subprocess.run([binary("netgenerate"), "--grid", "--grid.number", str(size), "--grid.length", "150", "--default.lanenumber", "1",
                    "--no-left-connections", "false", "--default-junction-type", junction_type, *options, "-o", "g.net.xml"],
                   cwd=d, check=True, capture_output=True)
    import sumo

    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "g.net.xml", "-b", "0", "-e", f"{trips_end_s:g}", "-p", f"{period_s:g}", "--seed", "42",
                    "-o", "trips.xml", "--validate"], cwd=d, check=True, capture_output=True)
    (d / "types.add.xml").write_text(f'<additional><vType id="DEFAULT_VEHTYPE" {vtype_attributes}/></additional>')
    return write_sumocfg(d, "g.net.xml", "trips.xml", end_s, additional="types.add.xml")


def netconvert_net(d: Path, name: str, nodes: str, edges: str, *options: str) -> Path:
    """d/<name>.net.xml built by netconvert from these <node> and <edge> elements (and options);
    returns its path."""
    (d / f"{name}.nod.xml").write_text(f"<nodes>{nodes}</nodes>")
    (d / f"{name}.edg.xml").write_text(f"<edges>{edges}</edges>")
    subprocess.run([binary("netconvert"), "-n", f"{name}.nod.xml", "-e", f"{name}.edg.xml", "-o", f"{name}.net.xml", *options],
                   cwd=d, check=True, capture_output=True)
    return d / f"{name}.net.xml"


def write_straight_road(d: Path, length_m: float = 2000.0, speed_mps: float = 30.0) -> Path:
    """d/r.net.xml: one single-lane edge AB of length_m at speed_mps (netconvert); returns its path."""
    return netconvert_net(d, "r", f'<node id="A" x="0" y="0"/><node id="B" x="{length_m:g}" y="0"/>',
                          f'<edge id="AB" from="A" to="B" numLanes="1" speed="{speed_mps:g}"/>')


def write_onramp_highway(d: Path, flow_end_s: float) -> None:
    """hw.net.xml and hw.rou.xml in d: a 2-lane motorway, an on-ramp joining a 3-lane section whose
    right lane ends; Krauss cars and trucks, sigma 0, flows until flow_end_s."""
    (d / "hw.nod.xml").write_text('<nodes><node id="A" x="0" y="0"/><node id="B" x="600" y="0"/><node id="C" x="800" y="0"/>'
                                  '<node id="D" x="1400" y="0"/><node id="R" x="350" y="-60"/></nodes>')
    (d / "hw.edg.xml").write_text('<edges><edge id="AB" from="A" to="B" numLanes="2" speed="33.33" priority="10"/>'
                                  '<edge id="RB" from="R" to="B" numLanes="1" speed="22.22" priority="5"/>'
                                  '<edge id="BC" from="B" to="C" numLanes="3" speed="33.33" priority="10"/>'
                                  '<edge id="CD" from="C" to="D" numLanes="2" speed="33.33" priority="10"/></edges>')
    (d / "hw.con.xml").write_text('<connections><connection from="AB" to="BC" fromLane="0" toLane="1"/>'
                                  '<connection from="AB" to="BC" fromLane="1" toLane="2"/>'
                                  '<connection from="RB" to="BC" fromLane="0" toLane="0"/>'
                                  '<connection from="BC" to="CD" fromLane="1" toLane="0"/>'
                                  '<connection from="BC" to="CD" fromLane="2" toLane="1"/></connections>')
    subprocess.run([binary("netconvert"), "-n", "hw.nod.xml", "-e", "hw.edg.xml", "-x", "hw.con.xml", "-o", "hw.net.xml"],
                   cwd=d, check=True, capture_output=True)
    end = f"{flow_end_s:g}"
    (d / "hw.rou.xml").write_text(
        '<routes><vType id="car" sigma="0" speedDev="0" accel="2.6" decel="4.5" maxSpeed="33"/>'
        '<vType id="truck" vClass="truck" sigma="0" speedDev="0" length="12" minGap="3" accel="1.1" decel="4" maxSpeed="25"/>'
        '<route id="m" edges="AB BC CD"/><route id="ramp" edges="RB BC CD"/>'
        f'<flow id="mc" type="car" route="m" begin="0" end="{end}" vehsPerHour="1800" departLane="random" departSpeed="max"/>'
        f'<flow id="mt" type="truck" route="m" begin="0" end="{end}" vehsPerHour="400" departLane="0" departSpeed="max"/>'
        f'<flow id="rc" type="car" route="ramp" begin="0" end="{end}" vehsPerHour="600" departSpeed="max"/></routes>')


def spider(d: Path) -> Path:
    """A netgenerate spider (5 arms, 3 circles, 100 m apart: priority junctions, an unregulated
    centre) with randomTrips demand every 0.5 s for 120 s, sigma 0; its scenario.sumocfg (150 s, 0.5 s steps)."""
    import sumo

    subprocess.run([binary("netgenerate"), "--spider", "--spider.arm-number", "5", "--spider.circle-number", "3",
                    "--spider.space-radius", "100", "-o", "net.net.xml"], cwd=d, check=True, capture_output=True)
    random_trips = Path(sumo.__file__).parent / "tools" / "randomTrips.py"
    subprocess.run([sys.executable, str(random_trips), "-n", "net.net.xml", "-b", "0", "-e", "120", "-p", "0.5", "--seed", "42",
                    "-r", "trips.rou.xml", "-o", "trips.xml", "--validate"], cwd=d, check=True, capture_output=True)
    (d / "types.add.xml").write_text('<additional><vType id="DEFAULT_VEHTYPE" sigma="0" speedDev="0"/></additional>')
    return write_sumocfg(d, "net.net.xml", "trips.rou.xml", 150, "types.add.xml")
