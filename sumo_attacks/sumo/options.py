"""SUMO command-line options as SUMO reads them (the options a user passes after `--`)."""

from __future__ import annotations


def options_from_args(args: list[str]) -> dict[str, str]:
    """`--end 600`, `-e 600` and `--end=600` from the options after `--`."""
    out: dict[str, str] = {}
    i = 0
    while i < len(args):
        a = args[i]
        if a.startswith("-") and len(a) > 1:
            name = a.lstrip("-")
            if "=" in name:
                key, _, value = name.partition("=")
                out[key] = value
            elif i + 1 < len(args) and not (args[i + 1].startswith("-") and len(args[i + 1]) > 1 and not is_number(args[i + 1])):
                out[name] = args[i + 1]
                i += 1
        i += 1
    return out


def is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


#: what SUMO reads as true in a boolean option
SUMO_TRUE = ("true", "1", "yes", "on", "x")
#: why a mesoscopic simulation is refused (`run --sumocfg` and attach)
MESOSIM_PROBLEM = ("true: a mesoscopic simulation moves queues, not vehicles with a car-following model, so there "
                   "is nothing for an attack to corrupt; run it microscopically (mesosim false)")


def is_true(text: str) -> bool:
    """A boolean option's value as SUMO reads it."""
    return text.strip().lower() in SUMO_TRUE


def switched_on(file_options: dict, args: list[str] | tuple[str, ...], name: str) -> str | None:
    """Where a boolean SUMO option is switched on: "args" (the options after `--`, which win over the
    file), "file" (the sumocfg), or None when it is off."""
    for i, a in enumerate(args):
        if a == f"--{name}":
            value = args[i + 1] if i + 1 < len(args) and not args[i + 1].startswith("-") else "true"
        elif a.startswith(f"--{name}="):
            value = a.split("=", 1)[1]
        else:
            continue
        return "args" if is_true(value) else None
    return "file" if is_true(file_options.get(name, "")) else None


def _seconds(text: str | None) -> float | None:
    """A SUMO time value in seconds (`5`, `5.5`, `1:30`, `1:00:00`); None when unset or not one."""
    if text is None or not str(text).strip():
        return None
    try:
        parts = [float(p) for p in str(text).strip().split(":")]
    except ValueError:
        return None
    total = 0.0
    for p in parts:
        total = total * 60.0 + p
    return total


def fcd_thinning(file_options: dict, args: list[str] | tuple[str, ...], begin_s: float, step_length_s: float,
                 own_explicit: bool = False) -> list[tuple[str, str]]:
    """The SUMO options, (name, value), that thin the FCD output SUMO writes to fewer vehicles, steps or
    places: a recording period longer than the step, a recording begin after the simulation's, a
    device probability below 1, named vehicles (`own_explicit`: the plug-in names them itself), edge or
    shape filters. An option after `--` wins over the file's."""
    given = {**file_options, **options_from_args(list(args))}
    step = _seconds(given.get("step-length")) or step_length_s
    begin = _seconds(given.get("begin"))
    begin = begin_s if begin is None else begin
    found = []
    period = _seconds(given.get("device.fcd.period"))
    if period is not None and period > step + 1e-9:
        found.append(("device.fcd.period", given["device.fcd.period"]))
    fcd_begin = _seconds(given.get("device.fcd.begin"))
    if fcd_begin is not None and fcd_begin > begin + 1e-9:
        found.append(("device.fcd.begin", given["device.fcd.begin"]))
    try:
        probability = float(given.get("device.fcd.probability", "-1"))
    except ValueError:
        probability = -1.0
    if 0.0 <= probability < 1.0:  # SUMO's default, -1: every vehicle of a run with an fcd-output
        found.append(("device.fcd.probability", given["device.fcd.probability"]))
    for name in (() if own_explicit else ("device.fcd.explicit",)) + ("fcd-output.filter-edges.input-file",
                                                                         "fcd-output.filter-shapes"):
        if str(given.get(name, "")).strip():
            found.append((name, given[name]))
    return found
