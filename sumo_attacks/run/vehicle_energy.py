"""One vehicle's energy over one phase, as the SUMO devices' outputs give it (pure data)."""

from __future__ import annotations

import math
from dataclasses import dataclass

PETROL_DENSITY_G_PER_L = 745.0  # [g/l] EN 228 petrol, 720..775 kg/m^3


@dataclass
class VehicleEnergy:
    phase: str
    vehicle_id: str
    vehicle_type: str
    electric: bool
    distance_m: float = 0.0
    electricity_wh: float = 0.0  # net: consumed minus recuperated
    regenerated_wh: float = 0.0
    fuel_mg: float = 0.0

    @property
    def fuel_l(self) -> float:
        return self.fuel_mg / 1000.0 / PETROL_DENSITY_G_PER_L

    def row(self) -> dict:
        km = self.distance_m / 1000.0
        return {
            "phase": self.phase,
            "vehicle_id": self.vehicle_id,
            "vehicle_type": self.vehicle_type,
            "distance_m": self.distance_m,
            "electricity_kwh": self.electricity_wh / 1000.0,
            "regenerated_kwh": self.regenerated_wh / 1000.0,
            "fuel_l": self.fuel_l,
            "kwh_per_100km": self.electricity_wh / 1000.0 / km * 100.0 if self.electric and km > 0 else math.nan,
            "l_per_100km": self.fuel_l / km * 100.0 if not self.electric and km > 0 else math.nan,
        }


def vehicle_key(vid: str) -> tuple:
    return (0, int(vid), "") if vid.isdigit() else (1, 0, vid)
