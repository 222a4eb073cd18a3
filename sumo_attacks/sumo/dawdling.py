"""A commanded vehicle's dawdling, as SUMO would dawdle it (part of sumo/own_model.py).

SUMO does not dawdle a vehicle it is given a speed to, so the command of a vehicle whose own model
dawdles (Krauss, sigma > 0: core/dawdle.py) is dawdled here, from a random stream of its own seeded by
SUMO's --seed and its id.
"""

from __future__ import annotations

import random

from sumo_attacks.core.dawdle import DAWDLING_MODELS, dawdled_speed_mps


class Dawdling:
    """The dawdling questions of one session's OwnModel (composition: it owns one)."""

    def __init__(self, session, model, vtype, accel, decel):
        self._session = session
        self._model = model  # vehicle id -> its carFollowModel (sumo/vtype_models.py)
        self._vtype = vtype  # vType id -> its VTypeInfo, or None
        self._accel = accel  # vehicle id -> its accel (OwnModel's, cached)
        self._decel = decel  # vehicle id -> its decel (OwnModel's, cached)
        self._of: dict[str, tuple | None] = {}  # vehicle id -> (model, sigma, accel, decel, its random stream), None: none
        self._seed: str | None = None  # SUMO's --seed, which seeds the streams

    def forget(self, vehicle_id: str) -> None:
        self._of.pop(vehicle_id, None)

    def dawdle(self, vehicle_id: str, speed_mps: float, planned_mps: float, dt_s: float, u: float | None = None) -> float:
        """planned_mps dawdled as SUMO would dawdle it (or for the draw u, 1.0: the lowest speed dawdling
        gives; the stream is then not drawn); planned_mps unchanged for a vehicle that does not dawdle."""
        got = self._dawdler(vehicle_id, dt_s)
        if got is None:
            return planned_mps
        model, sigma, accel, decel, stream = got
        return dawdled_speed_mps(model, speed_mps, planned_mps, sigma, accel, decel, dt_s, stream.random() if u is None else u)

    def _dawdler(self, vehicle_id: str, dt_s: float) -> tuple | None:
        got = self._of.get(vehicle_id, False)
        if got is not False:
            return got
        got = self._of[vehicle_id] = self._read(vehicle_id, dt_s)
        return got

    def _read(self, vehicle_id: str, dt_s: float) -> tuple | None:
        model = self._model(vehicle_id)
        if model not in DAWDLING_MODELS:
            return None
        v = self._session._api.vehicle
        sigma = v.getImperfection(vehicle_id)
        info = self._vtype(v.getTypeID(vehicle_id))
        sigma_step = (info.attributes.get("sigmaStep") if info is not None else None) or None
        if sigma <= 0.0 or (sigma_step is not None and abs(float(sigma_step) - dt_s) > 1e-9):
            return None  # no dawdling, or a sigmaStep other than the step (not modelled)
        if self._seed is None:
            self._seed = self._session._api.simulation.getOption("seed")
        return model, sigma, self._accel(vehicle_id), self._decel(vehicle_id), random.Random(f"dawdle:{self._seed}:{vehicle_id}")
