"""Unit conversions of the parameter files (degrees, percent, mg, deg/h in files; SI inside)."""

from __future__ import annotations

import math

D2R = math.pi / 180.0
STANDARD_GRAVITY_MPS2 = 9.80665  # the "g" of mg and of g-sensitivities (CGPM 1901)
MG = STANDARD_GRAVITY_MPS2 * 1e-3  # 1 mg in m/s^2
DPH = D2R / 3600.0  # 1 deg/h in rad/s
AXES = ("x", "y", "z")
