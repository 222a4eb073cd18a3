"""The public plug-in API: attach an attack to a simulation someone else started and steps.

    import traci, sumo_attacks
    traci.start(["sumo", "-c", "my.sumocfg", "--collision.action", "warn"])
    attack = sumo_attacks.attach(traci, attack="ba", params={"hidden": 2}, targets="fraction:0.05",
                                 windows=[(200, 500)], seed=7)
    while traci.simulation.getMinExpectedNumber() > 0:
        traci.simulationStep()
    attack.detach()
    print(attack.attacked, attack.collisions)

`attach` adds one step listener (sumo_attacks/run/engine.py) to the connection; everything
after that happens inside the user's `simulationStep()` calls. With `out=DIR`, `detach` writes
`collisions.csv`, `metrics.csv` (measured online over the targeted vehicles, see
`OnlineMetrics`) and `run.json` (written last) into DIR.

Call `detach()` before closing the simulation; after a close it asks SUMO nothing and writes DIR
from what was recorded. A listener left attached stops itself (one warning) when its simulation's
clock goes back: another simulation (libsumo keeps step listeners across simulations). The attack
acts once per `simulationStep()` call: `simulationStep(t)` with a target time runs several SUMO steps
it cannot act in (one warning; run.json's `unseen_steps`).
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from sumo_attacks import __version__
from sumo_attacks.core.attacker_types import attacker_type
from sumo_attacks.core.errors import ConfigError
from sumo_attacks.run.config import DEFAULT_LOOKAHEAD_M, MESSAGE_FORMATS
from sumo_attacks.run.plan_keywords import make_plan
from sumo_attacks.run.engine import AttackEngine
from sumo_attacks.run.messages import MessageLogObserver
from sumo_attacks.run.metrics import PhaseAccumulator
from sumo_attacks.run.outputs import collisions_csv, csv_text, json_text, prepare_out_dir, write_text_atomic
from sumo_attacks.run.phases import phases_for
from sumo_attacks.run.plan_file import load_plan
from sumo_attacks.run.publish import SUMOCFG_METRICS_COLUMNS, publish_staged, staging_folder
from sumo_attacks.sumo.fcd import Collision
from sumo_attacks.sumo.options import MESOSIM_PROBLEM
from sumo_attacks.sumo.session import SumoSession

log = logging.getLogger(__name__)


class OnlineMetrics:
    """The paper's per-phase metrics over the targeted vehicles, from what SUMO reports each step
    (speed, and the gap to the leader within the look-ahead), so `attach` needs no FCD file.

    It reads only the targets still in the simulation: a target is read from the step it is
    targeted until it arrives (SUMO's arrived list) or is otherwise gone (no reading), never after,
    so SUMO is not asked about vehicles it no longer knows (over traci each such question prints an
    error line on SUMO's side)."""

    def __init__(self, engine: AttackEngine):
        self.engine = engine
        self.samples: list[tuple[float, str, float, float | None]] = []
        self._present: set[str] = set()
        self._known = 0  # how many of the selector's matches (in the order it made them) are in _present or gone

    def after_step(self, session: SumoSession) -> None:
        # the state SUMO's step to time_s left, stamped as SUMO's outputs (FCD, collisions) stamp it and as
        # run --sumocfg's metrics read it from the FCD: at the step's start
        t = session.time_s - session.step_length_s
        lookahead = self.engine.plan.lookahead_m
        matched = self.engine.selector.matched
        if len(matched) > self._known:
            self._present.update(matched[self._known:])
            self._known = len(matched)
        present = self._present
        if not present:
            return
        for vid in session.arrived_ids():
            present.discard(vid)
        for vid in sorted(present):
            truth = session.perceive(vid, 1, lookahead)
            if truth is None:  # gone within the step (teleported, removed): not asked about again
                present.discard(vid)
                continue
            gap = truth.chain[0].gap_m
            self.samples.append((t, vid, truth.speed_mps, gap if gap != float("inf") else None))

    def result(self, phases, first_collision_s):
        acc = PhaseAccumulator(phases)
        for sample in self.samples:
            acc.add(*sample)
        return acc.result(first_collision_s)


class Attachment:
    """An attack attached to a running simulation; `detach()` hands the vehicles back."""

    def __init__(self, session: SumoSession, engine: AttackEngine, out: Path | None):
        self._session = session
        self.engine = engine
        self.out = out
        self.begin_s = session.time_s
        self._session_begin_s = _begin_option_s(session)
        # read while the simulation is there: detach() after close() asks SUMO nothing
        self.sumo_version = session.version_or_blank
        self.step_length_s = session.step_length_s
        self._metrics = OnlineMetrics(engine) if out is not None else None
        if self._metrics is not None:
            engine.observers.append(self._metrics)
        self.detached = False
        self.message_log = None  # a MessageLogObserver when attach(..., messages="veremi")

    @property
    def attacked(self) -> list[str]:
        """The ids taken over so far, sorted."""
        return self.engine.attacked

    @property
    def targeted(self) -> list[str]:
        return self.engine.targeted

    @property
    def collisions(self) -> list[dict]:
        """One dict (time_s, collider, victim, kind) per collision event: SUMO's first report of each pair."""
        return [dict(c) for c in self.engine.collisions]

    def detach(self) -> None:
        """Remove the step listener, hand every attacked vehicle back to SUMO, write `out` if given.

        Call it before closing the simulation. After traci.close() / libsumo.close(), or once the
        engine stopped itself because another simulation runs, it asks SUMO nothing (there is nothing
        left to hand back) and writes `out` from what was recorded up to the last step it saw."""
        if self.detached:
            return
        self.engine.detach()
        end_s = self.engine.last_time_s if self.engine.last_time_s is not None else self.begin_s
        self._warn_if_idle(end_s)
        self.detached = True
        if self.out is not None:
            self._write(end_s)

    def _warn_if_idle(self, end_s: float) -> None:
        """One line each: listed target ids that never appeared, no vehicle targeted, none attacked."""
        plan, selector = self.engine.plan, self.engine.selector
        spec, span = plan.target_spec, f"between {self.begin_s:g} s and {end_s:g} s"
        if spec.ids is not None:
            missing = sorted(spec.ids - selector.listed_seen)
            if missing:
                # attach sees the vehicles present when it is called and those departing after: one that
                # had already left cannot be told from one that never came
                before = (f" (or left before attach was called at {self.begin_s:g} s)"
                          if self.begin_s > self._session_begin_s else "")
                log.warning("sumo_attacks.attach(targets=%r): vehicle(s) %s never appeared %s%s", plan.targets,
                            ", ".join(missing), span, before)
        if not selector.matched:
            log.warning("sumo_attacks.attach(targets=%r): no vehicle matched the targets %s; nothing was attacked",
                        plan.targets, span)
        elif plan.attack != "none" and not self.attacked:
            log.warning("sumo_attacks.attach(targets=%r): %d vehicle(s) targeted %s, none attacked: none drove while a "
                        "window (%s) was open", plan.targets, len(selector.matched), span, plan.schedule.text())

    def _write(self, end_s: float) -> None:
        """The outputs, staged and published as a run's are (run/publish.py): `out` holds either the
        previous run or this one whole, never a mix."""
        out_dir = prepare_out_dir(self.out, "out")
        out = staging_folder(out_dir)
        try:
            self._write_into(out, end_s)
        except BaseException:
            shutil.rmtree(out, ignore_errors=True)
            raise
        publish_staged(out, out_dir)

    def _write_into(self, out: Path, end_s: float) -> None:
        collisions = [Collision(c["time_s"], c["collider"], c["victim"], c["kind"]) for c in self.engine.collisions]
        first = collisions[0].time_s if collisions else None
        write_text_atomic(out / "collisions.csv", collisions_csv(collisions))
        plan = self.engine.plan
        step = self.step_length_s
        phases = phases_for(plan.schedule, self.begin_s, end_s + step)
        rows = [dict(m.row(), group="targeted", vehicles=m.vehicles) for m in self._metrics.result(phases, first)]
        write_text_atomic(out / "metrics.csv", csv_text(SUMOCFG_METRICS_COLUMNS, rows))
        if self.message_log is not None:
            self.message_log.finish(out, first, collisions)
        summary = {
            "package": "sumo-attacks", "package_version": __version__, "sumo_version": self.sumo_version,
            "backend": self._session.backend, "attached": True, "begin_s": self.begin_s, "end_s": end_s,
            "step_length_s": step, "attack": {"name": plan.attack, "params": plan.params_dict}, "plan": plan.to_record(),
            "targets": plan.targets, "targeted": self.targeted, "attacked": self.attacked,
            "windows_s": [list(w) for w in plan.windows_s], "first_collision_s": first, "collisions": len(collisions),
        }
        summary.update(self.engine.step_counts())  # as run --sumocfg's run.json, docs/outputs.md
        summary["unseen_steps"] = self.engine.unseen_steps  # SUMO steps inside simulationStep(t) jumps the attack could not act in
        summary["stopped"] = self.engine.stopped  # why the attack stopped before detach() (the simulation closed or replaced), or null
        write_text_atomic(out / "run.json", json_text(summary))


def _begin_option_s(session: SumoSession) -> float:
    """The simulation's begin time (SUMO's `begin` option); the attach time when it cannot be read."""
    try:
        return float(session.option("begin"))
    except Exception:  # noqa: BLE001 - an older SUMO, a closed connection: taken as attached at the start
        return session.time_s


def attach(
    conn,
    attack: str = "none",
    params: Mapping[str, Any] | None = None,
    targets: str | None = None,
    windows: Iterable[Sequence[float]] | None = None,
    seed: int | None = None,
    *,
    intermittent: str | None = None,
    random_onset: float | str | None = None,
    follow_model: str = "own",
    lookahead_m: float = DEFAULT_LOOKAHEAD_M,
    command_truth: bool = False,
    plan: str | Path | None = None,
    out: str | Path | None = None,
    messages: str | None = None,
    message_rate_hz: float = 10.0,
) -> Attachment:
    """Attach an attack to the simulation behind `conn` (the `traci` module, a traci.Connection or
    the `libsumo` module). Keyword arguments mirror `sumo-attacks run --sumocfg`; `plan` names a
    plan file (docs/porting.md) that gives them instead. `messages="veremi"` (with `out`) writes the
    V2X message logs of the taken-over vehicles into out/messages/ at `message_rate_hz` (docs/messages.md);
    `"veremi-gz"` writes them gzip-compressed.

    Vehicles already driving when attach is called are candidates like the ones that depart
    later (the same target rules and seeded draw). The traci module stands for its current connection (traci.switch, traci.start(label=...)). The
    attack acts after every `simulationStep()` call: one with a target time makes several SUMO steps
    it cannot act in (warned once). Call `detach()` before closing the simulation (docs/porting.md).
    Windows that all ended before now are a ConfigError; `detach()` warns about `ids:` targets that never
    appeared and about an attachment that targeted or attacked no vehicle."""
    for name, value in (("plan", plan), ("out", out)):
        if value is not None and (not isinstance(value, (str, Path)) or not str(value).strip()):
            raise ConfigError("attach", name, f"expected a path, got {value!r}")
    if plan is not None:
        attack_plan = load_plan(Path(plan))
        out = out if out is not None else attack_plan.out
        attack_plan = attack_plan.plan
    else:
        attack_plan = make_plan(attack, params, targets, windows, seed, intermittent=intermittent, random_onset=random_onset,
                                follow_model=follow_model, lookahead_m=lookahead_m, command_truth=command_truth)
    if messages is not None and (messages not in MESSAGE_FORMATS or out is None):
        raise ConfigError("attach", "messages", f"expected {' or '.join(map(repr, MESSAGE_FORMATS))} together with out=DIR, "
                                                f"got {messages!r} (out={out!r})")
    if isinstance(message_rate_hz, bool) or not isinstance(message_rate_hz, (int, float)) or not message_rate_hz > 0:
        raise ConfigError("attach", "message_rate_hz", f"expected a rate > 0 in Hz, got {message_rate_hz!r}")
    session = SumoSession.adopt(conn)
    if session.mesoscopic:
        raise ConfigError("attach", "mesosim", MESOSIM_PROBLEM)
    now_s = session.time_s
    if attack_plan.schedule.last_end_s <= now_s:  # it could never act: refused, as run --sumocfg refuses a window outside the run
        raise ConfigError(str(plan) if plan is not None else "attach", "windows",
                          f"{attack_plan.schedule.text()}: every window ended before attach was called at {now_s:g} s, "
                          "so the attack could never act")
    engine = AttackEngine(session, attack_plan)
    attachment = Attachment(session, engine, Path(out) if out is not None else None)
    if messages is not None:
        log = MessageLogObserver(code=attacker_type(attack_plan.attack, attack_plan.params_dict), rate_hz=float(message_rate_hz),
                                 lookahead_m=attack_plan.lookahead_m, idm_for=engine._idm_from_sumo,
                                 message_format=messages)
        log.attach(engine.controller)
        engine.observers.append(log)
        attachment.message_log = log
    if attachment.out is not None:
        prepare_out_dir(attachment.out, "out")  # a folder that cannot be made is said now, not after the run
    engine.attach()
    return attachment
