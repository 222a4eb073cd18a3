"""The hostile-input table of SECURITY.md: each input run through the CLI, one markdown row each.

    python tools/hostile_inputs.py > table.md

Builds the files in a temporary folder (a 2x2 grid from netgenerate), runs `sumo-attacks` on each
in a subprocess and prints the exit code and the last line of stderr. Nothing outside the
temporary folder is read or written (the FCD case runs tools/fcd_metrics.py).
"""
import gzip, os, re, shutil, subprocess, sys, tempfile
from pathlib import Path

from sumolib import checkBinary

ROOT = Path(__file__).resolve().parents[1]
D = Path(tempfile.mkdtemp(prefix="hostile-"))
os.chdir(D)
ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}
CLI = [sys.executable, "-m", "sumo_attacks"]
subprocess.run([checkBinary("netgenerate"), "--grid", "--grid.number", "2", "--grid.length", "100", "-o", "net.net.xml"], check=True, capture_output=True)
Path("r.rou.xml").write_text('<routes><vType id="acc" carFollowModel="IDM"/><flow id="f" type="acc" from="A0A1" to="A1B1" begin="0" end="10" period="2"/></routes>\n')
bomb = "<!DOCTYPE net [\n" + '<!ENTITY lol0 "lollollollollollollollollollol">\n' + "\n".join(f'<!ENTITY lol{i} "' + f"&lol{i-1};" * 10 + '">' for i in range(1, 10)) + "\n]>"
decl, _, rest = Path("net.net.xml").read_text().partition("?>")
Path("bomb.net.xml").write_text(decl + "?>\n" + bomb + rest.replace("<location ", '<location bomb="&lol9;" ', 1))
Path("bomb.net.xml.gz").write_bytes(gzip.compress(Path("bomb.net.xml").read_bytes()))
Path("leak.rou.xml").write_text('<!DOCTYPE routes [ <!ENTITY x SYSTEM "file:///etc/passwd"> ]>\n<routes><vType id="&x;"/></routes>\n')
Path("dtd.add.xml").write_text('<!DOCTYPE additional SYSTEM "http://127.0.0.1:9/x.dtd">\n<additional/>\n')
Path("schema.rou.xml").write_text('<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://evil.example/r.xsd"/>\n')
Path("inner.sumocfg").write_text("<!DOCTYPE configuration [ <!ENTITY e 'x'> ]>\n<configuration/>\n")
Path("x.xml").write_text(bomb.replace("net [", "additional [") + "\n<additional>&lol9;</additional>\n")
Path("broken.net.xml").write_text("not a network\n")
Path("doctype.sumocfg").write_text('<!DOCTYPE configuration [ <!ENTITY e "x"> ]>\n<configuration><input><net-file value="net.net.xml"/></input></configuration>\n')
Path("xxe.fcd.xml").write_text('<!DOCTYPE fcd-export [ <!ENTITY x SYSTEM "file:///etc/passwd"> ]>\n<fcd-export><timestep time="0"><vehicle id="&x;" speed="1" pos="1" lane="a_0"/></timestep></fcd-export>\n')
Path("bad.toml").write_text('[simulation\nduration_s = 1\n')
Path("bomblog").mkdir()
Path("bomblog/traceGroundTruthJSON-0.json").write_text('{"type": 4, "messageID": 1}\n')
with gzip.open("bomblog/traceJSON-1-1-A0-0-0.json.gz", "wb") as gz:  # about 200 kB that decompress to 200 MB
    for _ in range(400):
        gz.write(b" " * (1 << 19) + b"\n")
Path("inc.rou.xml").write_text('<routes><include href="leak.rou.xml"/></routes>\n')
Path("self.rou.xml").write_text('<routes><include href="self.rou.xml"/></routes>\n')
Path("badedge.rou.xml").write_text('<routes><vehicle id="v" depart="0"><route edges="NOPE"/></vehicle></routes>\n')
Path("cut.net.xml").write_text(Path("net.net.xml").read_text()[:2000])
os.symlink("loop.net.xml", "loop.net.xml")
Path("F").write_text("a file, not a folder\n")
Path("nan.toml").write_text(re.sub(r"(?m)^duration_s\s*=.*$", "duration_s = nan", (ROOT / "scenarios" / "paper-IV.toml").read_text()))

def cfg(name, net="net.net.xml", routes="r.rou.xml", add=None, inc=None):
    a = f'<additional-files value="{add}"/>' if add else ""
    i = f'<configuration-file value="{inc}"/>' if inc else ""
    Path(name).write_text(f'<configuration>{i}<input><net-file value="{net}"/><route-files value="{routes}"/>{a}</input><time><end value="20"/></time></configuration>\n')
    return name

RUN = ["run", "--attack", "ba", "--targets", "fraction:0.1", "--window", "1:2", "--out", "D"]
cases = [
    ("entity bomb (billion laughs) as `net-file` of a .sumocfg", ["run", "--sumocfg", cfg("c1.sumocfg", net="bomb.net.xml"), *RUN[1:]]),
    ("the same bomb gzipped (`bomb.net.xml.gz`)", ["run", "--sumocfg", cfg("c2.sumocfg", net="bomb.net.xml.gz"), *RUN[1:]]),
    ("external entity (`file:///etc/passwd`) in a `route-files` file", ["run", "--sumocfg", cfg("c3.sumocfg", routes="leak.rou.xml"), *RUN[1:]]),
    ("external DTD (`http://...`) in an `additional-files` file (second of a list)", ["run", "--sumocfg", cfg("c4.sumocfg", add="r.rou.xml, dtd.add.xml"), *RUN[1:]]),
    ("DOCTYPE in an included configuration (`<configuration-file value=...>`)", ["run", "--sumocfg", cfg("c5.sumocfg", inc="inner.sumocfg"), *RUN[1:]]),
    ("entity bomb given after `--` (`-- --additional-files x.xml`)", ["run", "--sumocfg", cfg("c6.sumocfg"), *RUN[1:], "--", "--additional-files", "x.xml"]),
    ("foreign schema reference (`xsi:noNamespaceSchemaLocation=\"http://evil.example/...\"`)", ["run", "--sumocfg", cfg("c7.sumocfg", routes="schema.rou.xml"), *RUN[1:]]),
    ("DOCTYPE in the .sumocfg itself", ["run", "--sumocfg", "doctype.sumocfg", *RUN[1:]]),
    ("external entity in a file a route file includes (`<include href=...>`, which SUMO reads in its place)", ["run", "--sumocfg", cfg("c15.sumocfg", routes="inc.rou.xml"), *RUN[1:]]),
    ("a route file that includes itself (SUMO: a segmentation fault)", ["run", "--sumocfg", cfg("c16.sumocfg", routes="self.rou.xml"), *RUN[1:]]),
    ("a net file that is not XML (`not a network`)", ["run", "--sumocfg", cfg("c8.sumocfg", net="broken.net.xml"), *RUN[1:]]),
    ("a net file cut short (its first 2000 bytes)", ["run", "--sumocfg", cfg("c10.sumocfg", net="cut.net.xml"), *RUN[1:]]),
    ("a route on an edge the net lacks", ["run", "--sumocfg", cfg("c11.sumocfg", routes="badedge.rou.xml"), *RUN[1:]]),
    ("a net file that is a symbolic link to itself", ["run", "--sumocfg", cfg("c12.sumocfg", net="loop.net.xml"), *RUN[1:]]),
    ("an unknown SUMO option after `--`", ["run", "--sumocfg", cfg("c13.sumocfg"), *RUN[1:], "--", "--frobnicate", "1"]),
    ("an `--out` under a file (`F/sub`)", ["run", "--sumocfg", cfg("c14.sumocfg"), *RUN[1:-1], "F/sub"]),
    ("a .sumocfg naming a missing route file", ["run", "--sumocfg", cfg("c9.sumocfg", routes="nowhere.rou.xml"), *RUN[1:]]),
    ("external entity in an FCD file given to `tools/fcd_metrics.py`", ["@tool", "xxe.fcd.xml"]),
    ("scenario TOML with `duration_s = nan`", ["run", "nan.toml", "--out", "D"]),
    ("malformed TOML", ["run", "bad.toml", "--out", "D"]),
    ("a gzipped message log that decompresses 1000-fold (`bomblog/traceJSON-1-1-A0-0-0.json.gz`)", ["detect", "bomblog", "--out", "D"]),
    ("`--set ring.length_m=-5`", ["run", "paper-IV", "--set", "ring.length_m=-5", "--out", "D"]),
    ("`--window 1_0:20`", ["run", "paper-IV", "--attack", "dpda", "--window", "1_0:20", "--out", "D"]),
    ("`--targets ids:+1`", ["run", "paper-IV", "--attack", "dpda", "--targets", "ids:+1", "--out", "D"]),
    ("unknown attack (`--attack nope`)", ["run", "paper-IV", "--attack", "nope", "--out", "D"]),
    ("SUMO packages of two releases (a `traci 1.27.0` dist-info first on the path)", ["@mixed", "run", "paper-IV", "--out", "D"]),
    ("a .sumocfg naming no network, traci backend", ["run", "--sumocfg", "nonet.sumocfg", *RUN[1:-2], "--backend", "traci", "--out", "D"]),
    ("an empty `--out ''`", ["run", "paper-IV", "--out", ""]),
    ("a message log whose `receivers.json` is not JSON", ["detect", "badmeta", "--out", "D"]),
]
Path("nonet.sumocfg").write_text('<configuration><input><route-files value="r.rou.xml"/></input><time><end value="20"/></time></configuration>\n')
Path("badmeta").mkdir()
Path("badmeta/traceGroundTruthJSON-0.json").write_text('{"type": 4, "messageID": 1}\n')
Path("badmeta/traceJSON-1-1-A0-0-0.json").write_text('{"type": 3, "rcvTime": 0.0, "messageID": 1}\n')
Path("badmeta/receivers.json").write_text("{not json\n")
fake = D / "fake" / "traci-1.27.0.dist-info"
fake.mkdir(parents=True)
(fake / "METADATA").write_text("Metadata-Version: 2.1\nName: traci\nVersion: 1.27.0\n")
print("| input | command | exit | message |\n| --- | --- | --- | --- |")
for what, args in cases:
    env = ENV
    if args[0] == "@mixed":
        args = args[1:]
        env = {**ENV, "PYTHONPATH": os.pathsep.join(p for p in (str(D / "fake"), ENV.get("PYTHONPATH", "")) if p)}
    if args[0] == "@tool":
        cmd = [sys.executable, str(ROOT / "tools" / "fcd_metrics.py"), *args[1:]]
        shown = "python tools/fcd_metrics.py " + " ".join(args[1:])
    else:
        cmd = CLI + args
        shown = "sumo-attacks " + " ".join(a or "''" for a in args)
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    lines = [l for l in p.stderr.strip().splitlines() if l.strip()]
    msg = lines[-1] if lines else p.stdout.strip().splitlines()[-1]
    assert "Traceback" not in p.stderr, p.stderr
    made = Path("D").exists()
    finished = (Path("D") / "run.json").exists()
    shutil.rmtree("D", ignore_errors=True)
    msg = msg.replace(str(D) + "/", "").replace(str(ROOT) + "/", "").replace("|", "\\|")
    print(f"| {what} | `{shown}` | {p.returncode} | `{msg}` ({len(lines)} line{'s' if len(lines) != 1 else ''}{'; D created, no run.json' if made and not finished else ''}) |")
shutil.rmtree(D, ignore_errors=True)
