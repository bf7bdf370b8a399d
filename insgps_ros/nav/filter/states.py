"""Indices of the error state (see :mod:`insgps_ros.nav.filter` for definitions and units)."""

from __future__ import annotations

POS = slice(0, 3)
VEL = slice(3, 6)
ATT = slice(6, 9)
GYRO = slice(9, 12)
ACCEL = slice(12, 15)
CLOCK = 15
CLOCK_DRIFT = 16
N_INS = 15
N_STATES = 17

NAMES = (
    "dr_x",
    "dr_y",
    "dr_z",
    "dv_x",
    "dv_y",
    "dv_z",
    "psi_x",
    "psi_y",
    "psi_z",
    "d_x",
    "d_y",
    "d_z",
    "b_x",
    "b_y",
    "b_z",
    "cdt",
    "cdt_dot",
)
