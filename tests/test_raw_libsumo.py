"""The session calls libsumo's SWIG functions directly only where libsumo's Python wrapper does nothing
but pass its arguments on (sumo/connection.py raw_libsumo): same call, one Python call fewer."""

from __future__ import annotations

import types

import pytest

from sumo_attacks.sumo.connection import _PASS_THROUGH, raw_libsumo


def _fake_libsumo(changed: str = "") -> types.ModuleType:
    """A module named libsumo whose wrappers pass on to its _libsumo (the one named `changed` does more)."""
    module = types.ModuleType("libsumo")
    module._libsumo = types.SimpleNamespace(**{f"{d}_{n}": (lambda *a: a) for d, n in _PASS_THROUGH})
    namespace = {"_libsumo": module._libsumo}
    domains: dict[str, dict] = {}
    for domain, name in _PASS_THROUGH:
        body = (f"def {name}(*args):\n    return _libsumo.{domain}_{name}(*args)\n" if name != changed else
                f"def {name}(*args):\n    return list(_libsumo.{domain}_{name}(*args))\n")
        exec(body, namespace)  # noqa: S102 - a wrapper's code, as libsumo.py writes it
        domains.setdefault(domain, {})[name] = staticmethod(namespace[name])
    for domain, methods in domains.items():
        setattr(module, domain, type(domain, (), methods))
    return module


def test_the_swig_module_only_where_every_wrapper_passes_its_arguments_on():
    fake = _fake_libsumo()
    assert raw_libsumo(fake) is fake._libsumo
    assert raw_libsumo(_fake_libsumo(changed="getStops")) is None  # a wrapper that does more: libsumo's API kept
    traci_like = types.SimpleNamespace(__name__="traci", vehicle=fake.vehicle)
    assert raw_libsumo(traci_like) is None


@pytest.mark.sumo
def test_the_installed_libsumo_passes_them_on():
    libsumo = pytest.importorskip("libsumo")
    assert raw_libsumo(libsumo) is libsumo._libsumo  # the calls of every command skip libsumo.py's frames
