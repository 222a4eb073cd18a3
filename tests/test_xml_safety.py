"""Hostile XML: every XML reader of the project refuses external entities and entity bombs.

Each hostile file is fed to every reader (sumo_attacks.sumo.xmlsafe, fcd, metrics, and every tool
under tools/ that reads XML, and the sumocfg reader once there is one). Each must refuse with a
one-line ConfigError naming the file, must not read the file the entity names (its secret
content appears nowhere), must not fetch a URL, and must not expand a bomb (it stays fast).
"""

from __future__ import annotations

import http.server
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sumo_attacks.sumo import fcd

from sumo_attacks.run import metrics

from sumo_attacks.sumo import xmlsafe
from sumo_attacks.run.scenario import Phase
from sumo_attacks.core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
TOOLS = ROOT / "tools"
SECRET = "TOPSECRET-7f3a91"
MAX_SECONDS = 5.0  # a refused file is refused in milliseconds; an expanded bomb takes far longer

FCD_BODY = (
    '<fcd-export>\n  <timestep time="0.00">\n'
    '    <vehicle id="{ref}" type="t" speed="1.0" pos="2.0" lane="e0_0" leaderID="2" leaderGap="3.0"/>\n'
    '    <vehicle id="2" type="t" speed="1.0" pos="8.0" lane="e0_0" leaderID="" leaderGap="-1"/>\n'
    '  </timestep>\n  <timestep time="1.00">\n'
    '    <vehicle id="a" type="t" speed="1.0" pos="3.0" lane="e0_0">{ref}</vehicle>\n'
    '  </timestep>\n'
    '  <collision time="1.00" collider="{ref}" victim="b" type="collision" lane="e0_0" pos="1"/>\n'
    "</fcd-export>\n"
)


def _bomb_dtd(levels: int = 10) -> str:
    rows = ['  <!ENTITY lol0 "lollollollollollollollollollol">']
    for i in range(1, levels):
        rows.append(f'  <!ENTITY lol{i} "' + f"&lol{i - 1};" * 10 + '">')
    return "\n".join(rows)


def hostile_files(folder: Path, url: str) -> dict[str, Path]:
    """name -> a hostile XML file, all shaped as SUMO FCD/collision output."""
    secret = folder / "secret.txt"
    secret.write_text(SECRET + "\n", encoding="utf-8")
    secret_dtd = folder / "secret.dtd"
    secret_dtd.write_text(f'<!ENTITY leak "{SECRET}">\n', encoding="utf-8")
    uri = secret.as_uri()
    docs = {
        "xxe_attribute": (f'<!DOCTYPE fcd-export [ <!ENTITY x SYSTEM "{uri}"> ]>', "&x;"),
        "xxe_passwd": ('<!DOCTYPE fcd-export [ <!ENTITY x SYSTEM "file:///etc/passwd"> ]>', "&x;"),
        "xxe_parameter": (f'<!DOCTYPE fcd-export [ <!ENTITY % p SYSTEM "{secret_dtd.as_uri()}"> %p; ]>', "&leak;"),
        "external_dtd": (f'<!DOCTYPE fcd-export SYSTEM "{secret_dtd.as_uri()}">', "&leak;"),
        "xxe_network": (f'<!DOCTYPE fcd-export [ <!ENTITY x SYSTEM "{url}/entity"> ]>', "&x;"),
        "network_dtd": (f'<!DOCTYPE fcd-export SYSTEM "{url}/dtd">', "x"),
        "billion_laughs": ("<!DOCTYPE fcd-export [\n" + _bomb_dtd(10) + "\n]>", "&lol9;"),
        "small_bomb": ("<!DOCTYPE fcd-export [\n" + _bomb_dtd(3) + "\n]>", "&lol2;"),
    }
    out = {}
    for name, (doctype, ref) in docs.items():
        path = folder / f"{name}.xml"
        body = FCD_BODY.replace("{ref}", ref)
        path.write_text(f'<?xml version="1.0" encoding="UTF-8"?>\n{doctype}\n{body}', encoding="utf-8")
        out[name] = path
    return out


class _Recorder(http.server.BaseHTTPRequestHandler):
    hits: list[str] = []

    def do_GET(self):  # noqa: N802 - the stdlib's name
        _Recorder.hits.append(self.path)
        body = f'<!ENTITY leak "{SECRET}">'.encode()
        self.send_response(200)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):  # keep pytest's output clean
        pass


@pytest.fixture(scope="module")
def loopback_url():
    """A tiny HTTP server on 127.0.0.1 that records every request (there must be none)."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Recorder)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


@pytest.fixture(scope="module")
def hostile(tmp_path_factory, loopback_url):
    return hostile_files(tmp_path_factory.mktemp("hostile"), loopback_url)


HOSTILE_NAMES = (
    "xxe_attribute", "xxe_passwd", "xxe_parameter", "external_dtd", "xxe_network", "network_dtd",
    "billion_laughs", "small_bomb",
)

READERS = {
    "xmlsafe.iter_elements": lambda p: list(xmlsafe.iter_elements(p, ("vehicle",))),
    "xmlsafe.iter_elements(no match)": lambda p: list(xmlsafe.iter_elements(p, ("nothing-matches",))),
    "xmlsafe.parse": xmlsafe.parse,
    "fcd.iter_fcd": lambda p: list(fcd.iter_fcd(p)),
    "fcd.read_collisions": fcd.read_collisions,
    "metrics_from_fcd": lambda p: metrics.metrics_from_fcd(p, [Phase("all", 0.0, 10.0)]),
}


def _passwd_line() -> str | None:
    try:
        first = Path("/etc/passwd").read_text(encoding="utf-8").splitlines()[0]
    except (OSError, IndexError):
        return None
    return first or None


def _assert_no_leak(text: str) -> None:
    assert SECRET not in text
    assert "lollollol" not in text  # no expanded bomb text
    passwd = _passwd_line()
    if passwd:
        assert passwd not in text


@pytest.mark.parametrize("reader", sorted(READERS))
@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_readers_refuse_hostile_xml(hostile, reader, name):
    _Recorder.hits.clear()
    path = hostile[name]
    started = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        READERS[reader](path)
    elapsed = time.perf_counter() - started
    message = str(info.value)
    assert elapsed < MAX_SECONDS
    assert "\n" not in message
    assert message.startswith(str(path))
    _assert_no_leak(message)
    assert _Recorder.hits == []  # nothing was fetched over the network


def test_well_formed_fcd_without_doctype_still_reads(tmp_path):
    """The guard refuses DTDs, not SUMO's ordinary outputs (the check could be too strict)."""
    path = tmp_path / "fcd.xml"
    path.write_text('<?xml version="1.0"?>\n' + FCD_BODY.replace("{ref}", "1"), encoding="utf-8")
    samples = list(fcd.iter_fcd(path))
    assert [s.vehicle_id for s in samples] == ["1", "2", "a"]
    assert samples[0].gap_m == 3.0 and samples[1].gap_m is None
    assert [(c.collider, c.victim) for c in fcd.read_collisions(path)] == [("1", "b")]


def test_gzipped_fcd_reads_as_the_plain_one(tmp_path):
    """SUMO writes fcd.xml.gz (`--fcd-format xml --fcd gzip`, the platoon's `--fcd gzip`); lxml
    does not decompress it itself here, so the readers failed on SUMO's own file."""
    import gzip

    plain = tmp_path / "fcd.xml"
    body = FCD_BODY.replace("{ref}", "1").replace('lane="e0_0">1<', 'lane="e0_0" leaderID="" leaderGap="-1">1<')
    plain.write_text('<?xml version="1.0"?>\n' + body, encoding="utf-8")  # with the leader attributes the metrics need
    packed = tmp_path / "fcd.xml.gz"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    assert list(fcd.iter_fcd(packed)) == list(fcd.iter_fcd(plain))
    assert fcd.read_collisions(packed) == fcd.read_collisions(plain)
    phases = [Phase("all", 0.0, 10.0)]
    assert metrics.metrics_from_fcd(packed, phases) == metrics.metrics_from_fcd(plain, phases)
    broken = tmp_path / "broken.xml.gz"
    broken.write_bytes(packed.read_bytes()[:40])
    with pytest.raises(ConfigError, match="broken.xml.gz"):
        list(fcd.iter_fcd(broken))


@pytest.mark.parametrize("reader", sorted(READERS))
@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_readers_refuse_hostile_xml_gzipped(hostile, reader, name, tmp_path):
    import gzip

    path = tmp_path / (hostile[name].name + ".gz")
    path.write_bytes(gzip.compress(hostile[name].read_bytes()))
    _Recorder.hits.clear()
    started = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        READERS[reader](path)
    assert time.perf_counter() - started < MAX_SECONDS
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path))
    _assert_no_leak(message)
    assert _Recorder.hits == []


# --------------------------------------------------------------------------- tools and the CLI


def _tool_scripts() -> list[Path]:
    return sorted(p for p in TOOLS.glob("*.py") if not p.name.startswith("_")) if TOOLS.is_dir() else []


def _reads_xml(script: Path) -> bool:
    text = script.read_text(encoding="utf-8", errors="replace")
    return any(word in text for word in ("xml", "fcd", "iter_fcd", "metrics_from_fcd", "etree"))


def _run_tool(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *argv], cwd=cwd, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL
    )


def test_every_xml_tool_is_covered():
    """A new XML-reading tool under tools/ must get a hostile-input case here."""
    covered = {"fcd_metrics.py", "spacetime.py"}
    covered.add("hostile_inputs.py")  # writes the hostile files itself, reads none a user hands it
    # benchmarks read no XML a user hands them, only what their own runs generate and write
    missing = [p.name for p in _tool_scripts()
               if _reads_xml(p) and p.name not in covered and not p.name.startswith("bench_")]
    assert missing == [], f"tools reading XML without a hostile-XML test: {missing}"


def _fcd_metrics_argv(script: Path, fcd_path: Path, out: Path) -> list[str]:
    """The fcd_metrics tool's command line, read from its --help (its options are its author's)."""
    help_text = _run_tool([str(script), "--help"], ROOT).stdout
    argv = [str(script)]
    if "--fcd" in help_text:
        argv += ["--fcd", str(fcd_path)]
    else:
        argv.append(str(fcd_path))
    if "--phases" in help_text:
        argv += ["--phases", "all=0:10"]
    if "--out" in help_text:
        argv += ["--out", str(out)]
    return argv


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_fcd_metrics_tool_refuses_hostile_xml(hostile, name, tmp_path):
    script = TOOLS / "fcd_metrics.py"
    assert script.is_file(), "tools/fcd_metrics.py is gone: its hostile-XML refusal is untested"
    _Recorder.hits.clear()
    started = time.perf_counter()
    proc = _run_tool(_fcd_metrics_argv(script, hostile[name], tmp_path / "out.csv"), tmp_path)
    elapsed = time.perf_counter() - started
    output = proc.stdout + proc.stderr
    assert proc.returncode != 0, output
    assert "Traceback" not in output
    errors = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(errors) == 1, proc.stderr
    assert hostile[name].name in errors[0]
    _assert_no_leak(output)
    for produced in tmp_path.iterdir():
        _assert_no_leak(produced.read_text(encoding="utf-8", errors="replace"))
    assert elapsed < MAX_SECONDS + 10  # a Python start-up plus a refusal
    assert _Recorder.hits == []


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_spacetime_tool_refuses_hostile_xml(hostile, name, tmp_path):
    script = TOOLS / "spacetime.py"
    assert script.is_file(), "tools/spacetime.py is gone: its hostile-XML refusal is untested"
    _Recorder.hits.clear()
    proc = _run_tool([str(script), str(hostile[name]), "--out", str(tmp_path / "st.png")], tmp_path)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 2, output
    assert "Traceback" not in output
    errors = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and hostile[name].name in errors[0], proc.stderr
    _assert_no_leak(output)
    assert not (tmp_path / "st.png").exists()
    assert _Recorder.hits == []


#: every sumocfg reader of the package (module, function name); a reader removed or renamed
#: fails these tests instead of turning them into a silent skip
SUMOCFG_READERS = (("sumo_attacks.sumo.sumocfg", "read_sumocfg"),)


def _sumocfg_readers():
    """The project's sumocfg reader(s) as (module, function name, function)."""
    import importlib

    found = []
    for module_name, fn_name in SUMOCFG_READERS:
        fn = getattr(importlib.import_module(module_name), fn_name, None)
        assert callable(fn), f"{module_name}.{fn_name} is not there any more"
        found.append((module_name, fn_name, fn))
    return found


def _hostile_sumocfg(folder: Path, kind: str) -> Path:
    secret = folder / "secret.txt"
    secret.write_text(SECRET + "\n", encoding="utf-8")
    if kind == "xxe":
        doctype, ref = f'<!DOCTYPE configuration [ <!ENTITY x SYSTEM "{secret.as_uri()}"> ]>', "&x;"
    else:
        doctype, ref = "<!DOCTYPE configuration [\n" + _bomb_dtd(10) + "\n]>", "&lol9;"
    path = folder / f"{kind}.sumocfg"
    path.write_text(
        f'<?xml version="1.0"?>\n{doctype}\n<configuration>\n  <input>\n'
        f'    <net-file value="{ref}"/>\n    <route-files value="r.rou.xml"/>\n  </input>\n</configuration>\n',
        encoding="utf-8",
    )
    return path


@pytest.mark.parametrize("kind", ["xxe", "bomb"])
def test_sumocfg_reader_refuses_hostile_xml(tmp_path, kind):
    readers = _sumocfg_readers()
    path = _hostile_sumocfg(tmp_path, kind)
    for module_name, fn_name, fn in readers:
        started = time.perf_counter()
        with pytest.raises(ConfigError) as info:
            fn(path)
        assert time.perf_counter() - started < MAX_SECONDS, f"{module_name}.{fn_name}"
        message = str(info.value)
        assert "\n" not in message and str(path) in message
        _assert_no_leak(message)


@pytest.mark.parametrize("kind", ["xxe_attribute", "billion_laughs", "xxe_parameter"])
@pytest.mark.parametrize("slot", ["route-files", "additional-files"])
def test_sumocfg_reader_refuses_hostile_route_and_additional_files(hostile, tmp_path, kind, slot):
    """A harmless .sumocfg that names a hostile route or additional file: the demand reader refuses it."""
    readers = _sumocfg_readers()
    evil = tmp_path / f"evil-{kind}.xml"
    evil.write_text(hostile[kind].read_text(encoding="utf-8").replace("fcd-export", "routes"), encoding="utf-8")
    (tmp_path / "net.net.xml").write_text("<net/>\n", encoding="utf-8")
    (tmp_path / "ok.rou.xml").write_text("<routes/>\n", encoding="utf-8")
    routes = evil.name if slot == "route-files" else "ok.rou.xml"
    extra = f'    <additional-files value="{evil.name}"/>\n' if slot == "additional-files" else ""
    cfg = tmp_path / "plain.sumocfg"
    cfg.write_text(
        '<configuration>\n  <input>\n    <net-file value="net.net.xml"/>\n'
        f'    <route-files value="{routes}"/>\n{extra}  </input>\n</configuration>\n',
        encoding="utf-8",
    )
    for module_name, fn_name, fn in readers:
        started = time.perf_counter()
        with pytest.raises(ConfigError) as info:
            fn(cfg)
        assert time.perf_counter() - started < MAX_SECONDS, f"{module_name}.{fn_name}"
        message = str(info.value)
        assert "\n" not in message and evil.name in message
        _assert_no_leak(message)


@pytest.mark.parametrize("kind", ["xxe", "bomb"])
def test_cli_sumocfg_refuses_hostile_xml(tmp_path, kind, capsys):
    from sumo_attacks.cli import main

    try:
        main(["run", "--help"])
    except SystemExit:
        pass
    assert "--sumocfg" in capsys.readouterr().out, "`run --sumocfg` is gone from the CLI"
    path = _hostile_sumocfg(tmp_path, kind)
    started = time.perf_counter()
    code = main(["run", "--sumocfg", str(path), "--attack", "dpda", "--targets", "fraction:0.5",
                 "--window", "10:20", "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert time.perf_counter() - started < MAX_SECONDS
    assert code == 2
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("sumo-attacks: error: ") and path.name in lines[0]
    _assert_no_leak(captured.out + captured.err)
    assert not (tmp_path / "out" / "run.json").exists()


def test_runner_never_parses_user_xml_with_an_unsafe_parser():
    """Every XML the package reads goes through xmlsafe: no other module parses XML itself."""
    package = ROOT / "sumo_attacks"
    offenders = []
    for source in package.rglob("*.py"):
        if source.name == "xmlsafe.py":
            continue
        text = source.read_text(encoding="utf-8").replace("xml.sax.saxutils", "")  # escaping, not parsing
        for needle in ("etree.parse(", "etree.iterparse(", "etree.fromstring(", "etree.XML(", "minidom", "xml.sax",
                       "ElementTree.parse(", "ET.parse(", "sumolib.xml", "sumolib.net.readNet"):
            if needle in text:
                offenders.append(f"{source.relative_to(ROOT)}: {needle}")
    assert offenders == []
