"""Hostile files named by a user's .sumocfg (or after `--`) are refused before SUMO starts.

An entity bomb, an external entity, a DOCTYPE or a foreign schema reference in any XML file SUMO
would read (net, routes, additional, included configuration; plain or gzipped) ends the
`run --sumocfg` command with exit 2 and one line naming that file, and the output folder keeps
what it held. The CLI runs in a subprocess: were a bomb to reach libsumo, it would kill only
that process, not the test session.
"""

from __future__ import annotations

import gzip
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo.input_files import check_sumo_inputs

SECRET = "TOPSECRET-5c1d"


def _bomb(root: str, levels: int = 10) -> str:
    rows = ['<!ENTITY lol0 "lollollollollollollollollollol">']
    rows += [f'<!ENTITY lol{i} "' + f"&lol{i - 1};" * 10 + '">' for i in range(1, levels)]
    return f"<!DOCTYPE {root} [\n" + "\n".join(rows) + "\n]>"


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> Path:
    """A 2x2 grid from netgenerate, a route file with a vType and a flow, a plain .sumocfg."""
    from sumolib import checkBinary

    d = tmp_path_factory.mktemp("inputs")
    subprocess.run([checkBinary("netgenerate"), "--grid", "--grid.number", "2", "--grid.length", "100", "-o", "net.net.xml"],
                   cwd=d, check=True, capture_output=True)
    (d / "demand.rou.xml").write_text(
        '<routes>\n  <vType id="acc" carFollowModel="IDM"/>\n'
        '  <flow id="f" type="acc" from="A0A1" to="A1B1" begin="0" end="10" period="2"/>\n</routes>\n')
    (d / "extra.add.xml").write_text("<additional/>\n")
    (d / "secret.txt").write_text(SECRET + "\n")
    return d


def _cfg(folder: Path, name: str = "my.sumocfg", net: str = "net.net.xml", routes: str = "demand.rou.xml",
         additional: str | None = None, include: str | None = None) -> Path:
    extra = f'<additional-files value="{additional}"/>' if additional else ""
    inc = f'<configuration-file value="{include}"/>' if include else ""
    path = folder / name
    path.write_text(f'<configuration>{inc}<input><net-file value="{net}"/><route-files value="{routes}"/>{extra}</input>'
                    '<time><end value="20"/><step-length value="0.1"/></time></configuration>\n')
    return path


def _hostile_net(scenario: Path, folder: Path, name: str = "bomb.net.xml") -> Path:
    """netgenerate's grid net with an entity bomb declared in its prolog and expanded in an attribute."""
    text = (scenario / "net.net.xml").read_text()
    decl, _, rest = text.partition("?>")
    path = folder / name
    path.write_text(decl + "?>\n" + _bomb("net") + rest.replace("<location ", '<location bomb="&lol9;" ', 1))
    return path


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("sumo-attacks")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "sumo_attacks"]
    return subprocess.run(cmd + args, cwd=cwd, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})


def _run_refused(cfg: Path, out: Path, file_named: Path, *sumo_args: str) -> str:
    """Run the CLI on cfg into out (which holds an earlier run); assert exit 2, one line naming the file, out intact."""
    out.mkdir(exist_ok=True)
    (out / "run.json").write_text('{"status": "ok"}\n')
    (out / "metrics.csv").write_text("phase\npre\n")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    args = ["run", "--sumocfg", str(cfg), "--attack", "ba", "--targets", "fraction:0.1", "--window", "1:2", "--out", str(out)]
    proc = _cli(args + (["--", *sumo_args] if sumo_args else []), cfg.parent)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert str(file_named) in lines[0], lines[0]
    assert SECRET not in proc.stderr + proc.stdout
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # nothing lost, nothing half-written
    return lines[0]


def test_entity_bomb_net_file_is_refused(scenario, tmp_path):
    net = _hostile_net(scenario, tmp_path)
    for f in ("demand.rou.xml",):
        (tmp_path / f).write_bytes((scenario / f).read_bytes())
    line = _run_refused(_cfg(tmp_path, net=net.name), tmp_path / "D", net)
    assert "DOCTYPE" in line


def test_external_entity_routes_file_is_refused(scenario, tmp_path):
    routes = tmp_path / "leak.rou.xml"
    routes.write_text(f'<?xml version="1.0"?>\n<!DOCTYPE routes [ <!ENTITY x SYSTEM "{(scenario / "secret.txt").as_uri()}"> ]>\n'
                      '<routes><vType id="&x;"/></routes>\n')
    cfg = _cfg(tmp_path, net=str(scenario / "net.net.xml"), routes=routes.name)
    _run_refused(cfg, tmp_path / "D", routes)


def test_doctype_in_an_additional_file_is_refused(scenario, tmp_path):
    add = tmp_path / "dt.add.xml"
    add.write_text('<!DOCTYPE additional SYSTEM "http://127.0.0.1:9/x.dtd">\n<additional/>\n')
    cfg = _cfg(tmp_path, net=str(scenario / "net.net.xml"), routes=str(scenario / "demand.rou.xml"),
               additional=f"{scenario / 'extra.add.xml'}, {add.name}")
    _run_refused(cfg, tmp_path / "D", add)


def test_doctype_in_an_included_configuration_is_refused(scenario, tmp_path):
    (tmp_path / "sub").mkdir()
    inner = tmp_path / "sub" / "inner.sumocfg"
    inner.write_text("<!DOCTYPE configuration [ <!ENTITY e 'x'> ]>\n<configuration><input/></configuration>\n")
    cfg = _cfg(tmp_path, net=str(scenario / "net.net.xml"), routes=str(scenario / "demand.rou.xml"), include="sub/inner.sumocfg")
    _run_refused(cfg, tmp_path / "D", inner)


def test_hostile_file_after_the_double_dash_is_refused(scenario, tmp_path):
    add = tmp_path / "x.xml"
    add.write_text(_bomb("additional", 3) + "\n<additional>&lol2;</additional>\n")
    cfg = _cfg(tmp_path, net=str(scenario / "net.net.xml"), routes=str(scenario / "demand.rou.xml"))
    _run_refused(cfg, tmp_path / "D", Path("x.xml"), "--additional-files", "x.xml")


def test_gzipped_bomb_is_refused(scenario, tmp_path):
    net = _hostile_net(scenario, tmp_path)
    gz = tmp_path / "bomb.net.xml.gz"
    gz.write_bytes(gzip.compress(net.read_bytes()))
    cfg = _cfg(tmp_path, net=gz.name, routes=str(scenario / "demand.rou.xml"))
    with pytest.raises(ConfigError, match="DOCTYPE") as info:
        check_sumo_inputs(cfg)
    assert info.value.source == str(gz)


def test_foreign_schema_reference_is_refused_and_sumo_schema_is_not(scenario, tmp_path):
    ok = tmp_path / "ok.rou.xml"
    ok.write_text('<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
                  'xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd"/>\n')
    check_sumo_inputs(_cfg(tmp_path, net=str(scenario / "net.net.xml"), routes=ok.name))
    bad = tmp_path / "bad.rou.xml"
    bad.write_text('<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
                   'xsi:noNamespaceSchemaLocation="http://evil.example/r.xsd"/>\n')
    with pytest.raises(ConfigError, match="external reference") as info:
        check_sumo_inputs(_cfg(tmp_path, net=str(scenario / "net.net.xml"), routes=bad.name))
    assert info.value.source == str(tmp_path / "bad.rou.xml")


def test_plain_inputs_pass_and_an_overridden_file_is_not_read(scenario, tmp_path):
    check_sumo_inputs(_cfg(scenario))  # netgenerate's own net, with SUMO's schema reference
    gz = tmp_path / "net.net.xml.gz"
    gz.write_bytes(gzip.compress((scenario / "net.net.xml").read_bytes()))
    check_sumo_inputs(_cfg(tmp_path, net=gz.name, routes=str(scenario / "demand.rou.xml")))
    # the file's net is replaced by the one after `--`: SUMO never reads the bomb, so neither do we
    _hostile_net(scenario, tmp_path)
    cfg = _cfg(tmp_path, name="o.sumocfg", net="bomb.net.xml", routes=str(scenario / "demand.rou.xml"))
    check_sumo_inputs(cfg, ["--net-file", str(scenario / "net.net.xml")])
    with pytest.raises(ConfigError, match="DOCTYPE"):
        check_sumo_inputs(cfg)


def test_missing_file_is_named(scenario, tmp_path):
    cfg = _cfg(tmp_path, net=str(scenario / "net.net.xml"), routes="nowhere.rou.xml")
    with pytest.raises(ConfigError, match="file not found") as info:
        check_sumo_inputs(cfg)
    assert info.value.source == str(tmp_path / "nowhere.rou.xml")


def test_a_file_that_is_not_xml_is_left_to_sumo(scenario, tmp_path):
    """SUMO reports a broken net itself (sumo/start_messages.py: exit 2, naming it); only hostile XML is refused here."""
    (tmp_path / "broken.net.xml").write_text("not a network\n")
    check_sumo_inputs(_cfg(tmp_path, net="broken.net.xml", routes=str(scenario / "demand.rou.xml")))
    (tmp_path / "broken2.net.xml").write_text("<!DOCTYPE net [ <!ENTITY a 'b'>\n<net")  # gives up inside the DTD
    with pytest.raises(ConfigError, match="DOCTYPE"):
        check_sumo_inputs(_cfg(tmp_path, net="broken2.net.xml", routes=str(scenario / "demand.rou.xml")))
