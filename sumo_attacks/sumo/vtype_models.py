"""Which car-following model a vehicle's vType has (part of sumo/own_model.py).

TraCI does not report a vType's carFollowModel. A run reads it from the configuration's files
(sumo/sumocfg.py, the session's `vtype_of`); attach reads the route and additional files SUMO loaded,
once, when first asked.
"""

from __future__ import annotations

DEFAULT_MODEL = "Krauss"  # SUMO's carFollowModel when a vType names none


class VTypeModels:
    """The vType questions of one session's OwnModel (composition: it owns one)."""

    def __init__(self, session):
        self._session = session
        self._loaded_vtypes: dict | None | bool = False  # attach: vType id -> VTypeInfo of the loaded files (False: not read yet)

    def model(self, vehicle_id: str) -> str | None:
        """The carFollowModel of the vehicle's vType as its files name it (SUMO's default Krauss when
        they name none); None when the files are not known (TraCI does not report it)."""
        type_id = self._session._api.vehicle.getTypeID(vehicle_id)
        if self._session.vtype_of is None and self._read_loaded_vtypes() is None:
            return None
        info = self.vtype(type_id)
        return info.car_follow_model if info is not None else DEFAULT_MODEL

    def vtype(self, type_id: str):
        """The VTypeInfo (sumo/sumocfg.py) of a vType of the input files, or None."""
        if self._session.vtype_of is not None:
            return self._session.vtype_of(type_id)
        loaded = self._read_loaded_vtypes()
        return loaded.get(type_id) if loaded is not None else None

    def _read_loaded_vtypes(self) -> dict | None:
        """attach: vType id -> VTypeInfo, from the route and additional files SUMO loaded (read once);
        None when unreadable."""
        if self._loaded_vtypes is not False:
            return self._loaded_vtypes
        self._loaded_vtypes = None
        from pathlib import Path

        from sumo_attacks.sumo.sumocfg import _read_demand

        try:
            files = [Path(f) for option in ("route-files", "additional-files")
                     for f in self._session._api.simulation.getOption(option).split(",") if f.strip()]
            self._loaded_vtypes = _read_demand(tuple(files))[0]
        except Exception:  # noqa: BLE001 - an older SUMO, a file gone or unreadable: the model stays unknown
            self._loaded_vtypes = None
        return self._loaded_vtypes
