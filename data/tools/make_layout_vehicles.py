#!/usr/bin/env python3
"""Write the component CSVs of the shipped layout hybrids (hev_p25, hev_p2,
mhev_p0) under data/vehicles/hybrids/ from the verified source tables in
data/sources/components (see data/sources/PROVENANCE_layouts.md).

  * battery_cell_ocv_saft6ah.csv: the Saft 6 Ah Li-ion cell's OCV at 25 degC
    (ADVISOR ESS_LI7_temp), unchanged.
  * bsg_efficiency_map.csv / bsg_torque_limits.csv: the default vehicle's
    machine maps (ADVISOR PM58 shape) scaled to a 12 kW belt starter-generator:
    speed axis x SPEED_SCALE, torque axis x TORQUE_SCALE, efficiency values
    unchanged (loss-similarity scaling, an assumption), torque limits capped at
    the rated power P_RATED_W / omega.
Run from the repository root: python3 data/tools/make_layout_vehicles.py
"""
import math
from pathlib import Path

from csv_tables import rows, write

SRC = Path("data/sources/components")
DEF = Path("data/vehicles/default")
OUT = Path("data/vehicles/hybrids")

SPEED_SCALE = 1.7     # 10 401 rpm -> 17 682 rpm: belt ratio 2.7 x 6500 rpm engine
TORQUE_SCALE = 0.35   # 160 N m -> 56 N m peak
P_RATED_W = 12000.0   # 12 kW BSG rating


def g(x):
    return float(f"{x:.6g}")


cells = [r for r in rows(SRC / "battery_cell_saft6Ah_advisor.csv") if float(r["temperature_C"]) == 25.0]
write(OUT / "battery_cell_ocv_saft6ah.csv", ["soc", "cell_ocv_v"],
      [[r["soc"], r["cell_ocv_V"]] for r in cells])

eff = rows(DEF / "machine_efficiency_map.csv")
write(OUT / "bsg_efficiency_map.csv", ["speed_rpm", "torque_nm", "efficiency"],
      [[g(float(r["speed_rpm"]) * SPEED_SCALE), g(float(r["torque_nm"]) * TORQUE_SCALE), r["efficiency"]] for r in eff])

lim = rows(DEF / "machine_torque_limits.csv")
out = []
for r in lim:
    n = float(r["speed_rpm"]) * SPEED_SCALE
    w = n * math.pi / 30.0
    cap = P_RATED_W / w if w > 0 else float("inf")
    t_max = min(float(r["torque_max_nm"]) * TORQUE_SCALE, cap)
    t_min = max(float(r["torque_min_nm"]) * TORQUE_SCALE, -cap)
    out.append([g(n), g(t_max), g(t_min) if t_min != 0 else -0.0])
write(OUT / "bsg_torque_limits.csv", ["speed_rpm", "torque_max_nm", "torque_min_nm"], out)
