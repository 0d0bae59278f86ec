"""Bearing systems: one LeafSystem per bearing kind, sharing drakeiso.bearings.base."""
from drakeiso.bearings.base import BaseKinematics, BearingBank
from drakeiso.bearings.friction import FrictionBearings, friction_params
from drakeiso.bearings.hysteretic import (BoucWenBearings, HystereticBearings, bouc_wen_params,
                                          hysteretic_params)
from drakeiso.bearings.viscous import ViscousBearings
from drakeiso.bearings.fps import FPSBearings, fps_base_dofs, fps_params
