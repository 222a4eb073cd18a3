"""Where SUMO writes a --sumocfg run's files, and putting them in place once SUMO has closed.

- The plug-in's own files (its FCD, collisions.xml, sumo.log) are written into the run's work
  folder. A user's `--output-prefix`/`--output-suffix` renames them too; they are renamed back
  (`own`), and the user's own outputs are read where SUMO wrote them (`theirs`).
- `into_run` (a sweep's runs, `run --sumo-outputs run`: RunConfig.sumo_outputs "run"): every run writes its own copies of the
  outputs the configuration asks for, into the run folder's `sumo-outputs/`, and SUMO's messages
  into its `sumo.log`; without it, the runs of one configuration would all write one file. The
  outputs its options name are given new paths; those its additional files name (a detector's
  `file`) SUMO writes where the file says, under a prefix of this run's own, and they are moved in.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from sumo_attacks.sumo.options import options_from_args, without_options
from sumo_attacks.sumo.output_options import (LOG_OPTIONS, OUTPUT_OPTIONS, OutputNaming, additional_outputs,
                                              into_folder, output_naming)

#: the folder of a run that holds the outputs its configuration asks for (into_run)
SUMO_OUTPUTS_FOLDER = "sumo-outputs"


class RunOutputs:
    def __init__(self, cfg, extra: list[str], work: Path, into_run: bool):
        cli = options_from_args(list(extra))
        self.naming, time_args = output_naming(cfg.options, cli)  # the user's; TIME as the time now
        self.folder = work / SUMO_OUTPUTS_FOLDER if into_run else None
        self.moved: dict[str, str] = {}
        self.declared: list[tuple[Path, str, str, Path]] = []
        args: list[str] = []
        extra = list(extra)
        if into_run:
            self.moved = into_folder(cfg.options, cli, self.folder)
            extra = without_options(extra, [n for o in self.moved for n in (o, *OUTPUT_OPTIONS[o])])
            extra = [*(a for option, value in self.moved.items() for a in (f"--{option}", value)), *extra]
            # SUMO's warnings off the terminal (--no-warnings) and into a log (--error-log re-attaches them there):
            # the run's sumo.log, or the log the configuration names, now in the folder
            if not any(o in self.moved for o in LOG_OPTIONS):
                args += ["--log", str(work / "sumo.log")]
            if "error-log" not in self.moved:
                log = self.moved.get("log", "")
                args += ["--error-log", log if log.startswith(str(self.folder)) else str(work / "sumo.log")]
            args += ["--no-warnings", "true"]
            self.declared = additional_outputs(cfg.additional_files)
            if self.moved or self.declared:  # a run whose configuration names no output has no such folder
                self.folder.mkdir()
        # a prefix no other run has, for the outputs the additional files name (they stay where those say)
        self._token = f"{work.name.lstrip('.')}-" if self.declared else ""  # no dot: the suffix goes where it would
        self.sumo_naming = OutputNaming(self.naming.prefix + self._token, self.naming.suffix)
        if time_args or self._token:
            extra = without_options(extra, ("output-prefix", "output-suffix"))
            args += ["--output-prefix", self.sumo_naming.prefix] if self.sumo_naming.prefix else []
            args += ["--output-suffix", self.sumo_naming.suffix] if self.sumo_naming.suffix else []
        self.args, self.extra = args, extra
        self._own: dict[Path, Path] = {}
        self.declared_moved: dict[Path, str] = {}  # the declared outputs' paths -> their names in the folder

    def own(self, path: Path) -> Path:
        """A file of the plug-in's in the work folder: under this name once SUMO has closed."""
        self._own[self.sumo_naming.applied(path)] = Path(path)
        return Path(path)

    def theirs(self, path: Path) -> Path:
        """Where an output the user's configuration names is, once SUMO has closed."""
        return self.naming.applied(path)

    def after_close(self) -> None:
        for written, name in self._own.items():
            if written != name and not written.exists() and not name.exists():
                written = self._written_otherwise(name) or written
            if written != name and written.exists():
                os.replace(written, name)
        if not self._token:
            return
        prefix, theirs = self.sumo_naming.prefix, self.naming.prefix
        for path in self.folder.iterdir():  # the outputs moved in by option, some of them several files (vtk)
            if path.name.startswith(prefix):
                os.replace(path, path.with_name(theirs + path.name[len(prefix):]))
        taken = {p.name for p in self.folder.iterdir()}
        for declared in dict.fromkeys(p for _, _, _, p in self.declared):  # one file, several detectors
            written = self.sumo_naming.applied(declared)
            if not written.exists():
                continue
            name = theirs + written.name[len(prefix):]
            if name in taken:
                name = f"additional.{name}"
            taken.add(name)
            shutil.move(str(written), str(self.folder / name))
            self.declared_moved[declared] = name

    def _written_otherwise(self, name: Path) -> Path | None:
        """The file SUMO wrote for `name` where its suffix went elsewhere than OutputNaming says (a
        prefix with dots of its own): the one whose name, less the prefix and one suffix, is name's."""
        prefix, suffix = self.sumo_naming.prefix, self.sumo_naming.suffix
        for path in name.parent.iterdir():
            text = path.name
            for at in range(len(text) - len(suffix) + 1) if suffix else ():
                if text.startswith(suffix, at) and (text[:at] + text[at + len(suffix):]) == prefix + name.name:
                    return path
        return None

    def recorded_path(self, path: Path) -> str:
        """A path as run.json names it: one of the outputs moved into the run's folder relative to the run
        folder (sumo-outputs/NAME, where it is once published), any other as it is."""
        if self.folder is not None and os.path.abspath(Path(path).parent) == os.path.abspath(self.folder):
            return f"{SUMO_OUTPUTS_FOLDER}/{Path(path).name}"
        return str(path)

    def record(self) -> dict:
        """run.json's account of the configuration's outputs this run moved into its folder."""
        if self.folder is None or not self.folder.is_dir():
            return {}
        inside = str(self.folder) + os.sep
        out = {"sumo_outputs": {o: v.replace(inside, f"{SUMO_OUTPUTS_FOLDER}/") for o, v in self.moved.items()}}
        for path, tag, ident, value in self.declared:
            name = self.declared_moved.get(value)
            if name is not None:
                out["sumo_outputs"][f"{path.name} {tag} {ident}"] = f"{SUMO_OUTPUTS_FOLDER}/{name}"
        return out
