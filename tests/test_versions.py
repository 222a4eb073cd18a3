"""The four SUMO packages must be one release (a faked metadata look-up, no SUMO started)."""

from __future__ import annotations

import logging
from importlib import metadata

import pytest

from sumo_attacks.core.errors import ConfigError
from sumo_attacks.sumo import versions
from sumo_attacks.sumo.versions import check_sumo_versions


def _lookup(table: dict):
    def version(name: str) -> str:
        if table.get(name) is None:
            raise metadata.PackageNotFoundError(name)
        return table[name]

    return version


AGREE = {"eclipse-sumo": "1.28.0", "libsumo": "1.28.0", "sumolib": "1.28.0", "traci": "1.28.0", "pyarrow": "26.0.1"}


def test_agreeing_versions_are_returned_with_pyarrow():
    assert check_sumo_versions(_lookup(AGREE)) == AGREE


def test_a_post_release_is_the_same_release_and_pyarrow_may_be_missing():
    table = {**AGREE, "traci": "1.28.0.post1", "pyarrow": None}
    assert check_sumo_versions(_lookup(table))["pyarrow"] is None


def test_different_versions_are_one_line_naming_all_four():
    with pytest.raises(ConfigError) as info:
        check_sumo_versions(_lookup({**AGREE, "libsumo": "1.27.1"}))
    text = str(info.value)
    assert info.value.exit_code == 2 and "\n" not in text
    for part in ("eclipse-sumo 1.28.0", "libsumo 1.27.1", "sumolib 1.28.0", "traci 1.28.0", "libsumo==1.28.0"):
        assert part in text


def test_a_missing_sumo_package_is_named():
    with pytest.raises(ConfigError, match="sumolib"):
        check_sumo_versions(_lookup({**AGREE, "sumolib": None}))


def test_the_installed_packages_agree():
    found = check_sumo_versions()
    assert set(found) == {"eclipse-sumo", "libsumo", "sumolib", "traci", "pyarrow"}


def test_libsumo_import_print_becomes_a_debug_log(monkeypatch, capsys, caplog):
    def fake_import(name):
        print("Warning! pyarrow is installed with version 26.0.1 which might be incompatible with libsumo")
        return "module"

    monkeypatch.setattr(versions.importlib, "import_module", fake_import)
    with caplog.at_level(logging.DEBUG, logger="sumo_attacks.sumo.versions"):
        assert versions.import_libsumo() == "module"
    assert capsys.readouterr().out == ""
    assert "pyarrow is installed with version 26.0.1" in caplog.text
