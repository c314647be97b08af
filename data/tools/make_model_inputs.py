#!/usr/bin/env python3
"""Write the component map CSVs that the vehicle TOML files refer to.

Reads only the verified source tables copied under data/sources/ (see the two
PROVENANCE files there) and rewrites them with ptverify's column names (unit in
every name). No value is altered except where stated:
  * camry closed-throttle torque is linearly interpolated onto the WOT speeds.
Run from the repository root: python3 data/tools/make_model_inputs.py
"""
from pathlib import Path

from csv_tables import rows, write

SRC = Path("data/sources")
OUT = Path("data/vehicles")


def interp(x, xs, ys):
    if x <= xs[0]:
        return ys[0]
    for i in range(1, len(xs)):
        if x <= xs[i]:
            w = (x - xs[i - 1]) / (xs[i] - xs[i - 1])
            return ys[i - 1] + w * (ys[i] - ys[i - 1])
    return ys[-1]


# --- default P2.5 PHEV -------------------------------------------------------
c = SRC / "components"
write(OUT / "default/engine_fuel_map.csv", ["speed_rpm", "torque_nm", "fuel_rate_gps"],
      [[r["speed_rpm"], r["torque_Nm"], r["fuel_g_per_s"]] for r in rows(c / "engine_1p5T_fuel_map.csv")])
write(OUT / "default/engine_full_load.csv", ["speed_rpm", "torque_max_nm", "torque_motoring_nm"],
      [[r["speed_rpm"], r["torque_max_Nm"], r["torque_motoring_Nm"]] for r in rows(c / "engine_1p5T_full_load.csv")])
write(OUT / "default/machine_efficiency_map.csv", ["speed_rpm", "torque_nm", "efficiency"],
      [[r["speed_rpm"], r["torque_Nm"], r["efficiency"]] for r in rows(c / "motor_60kW_efficiency_map.csv")])
write(OUT / "default/machine_torque_limits.csv", ["speed_rpm", "torque_max_nm", "torque_min_nm"],
      [[r["speed_rpm"], r["torque_max_Nm"], r["torque_min_Nm"]] for r in rows(c / "motor_60kW_max_torque.csv")])
write(OUT / "default/battery_cell_ocv.csv", ["soc", "cell_ocv_v"],
      [[r["soc"], r["ocv_V"]] for r in rows(c / "battery_cell_ocv_LGM50_nmc811_chen2020.csv")])

# --- 2018 Toyota Camry (EPA ALPHA map) ---------------------------------------
k = SRC / "camry_2018"
write(OUT / "camry_2018/engine_fuel_map.csv", ["speed_rpm", "torque_nm", "fuel_rate_gps"],
      [[r["speed_rpm"], r["torque_nm"], r["fuel_gps"]] for r in rows(k / "engine_fuel_map_long.csv")])
ct = rows(k / "engine_closed_throttle_curve.csv")
ct_x = [float(r["speed_rpm"]) for r in ct]
ct_y = [float(r["torque_nm"]) for r in ct]
write(OUT / "camry_2018/engine_full_load.csv", ["speed_rpm", "torque_max_nm", "torque_motoring_nm"],
      [[r["speed_rpm"], r["torque_nm"], f"{interp(float(r['speed_rpm']), ct_x, ct_y):.4f}"]
       for r in rows(k / "engine_full_load_curve.csv")])
