"""The steering engine: the rudder equation (5.7) driven by a steering gear, with failures, sec. 5.3.

Physics only (no files, no plots); the KCS cases, scenario files and their outputs are in
:mod:`rudderjax.app.steering_cases`. Modules, one per concept:

* :mod:`~rudderjax.steering.gear`: the gear's parameters, its available torque (5.4), (5.8), (5.9),
  the rate servo with a torque limit and a hydraulic lock, the damping settings and the torques on the
  stock (the right-hand side of (5.7)).
* :mod:`~rudderjax.steering.equipment`: a ship's gear from its ship file's ``[steering]`` section (or the
  Froude-scaled KCS gear, said so), and the record of every parameter a run uses.
* :mod:`~rudderjax.steering.inputs`: what drives a run: the ship motion, the rudder order, the failures
  of sec. 5.3.2.
* :mod:`~rudderjax.steering.dynamics`: (5.7) integrated by RK4 in ``jax.lax.scan`` with inelastic rudder
  stops, crossing times, the resting angles of the free-running rudder (5.10).
* :mod:`~rudderjax.steering.imo`: the 35 -> 30 deg check at full speed and the least passing torque.

Radians and SI inside; the ``*_deg`` arguments are the edges.
"""

from .dynamics import SteeringRun as SteeringRun
from .dynamics import crossing_time as crossing_time
from .dynamics import simulate as simulate
from .dynamics import torque_free_angles as torque_free_angles
from .equipment import gear_record as gear_record
from .equipment import gear_source as gear_source
from .equipment import ship_gear as ship_gear
from .gear import DAMPING_MODELS as DAMPING_MODELS
from .gear import GEAR_TYPES as GEAR_TYPES
from .gear import GearTorques as GearTorques
from .gear import SteeringGear as SteeringGear
from .gear import default_gear as default_gear
from .gear import gear_torques as gear_torques
from .imo import IMOResult as IMOResult
from .imo import MinTorque as MinTorque
from .imo import full_speed_condition as full_speed_condition
from .imo import imo_check as imo_check
from .imo import min_passing_torque as min_passing_torque
from .inputs import Failure as Failure
from .inputs import RudderOrder as RudderOrder
from .inputs import ShipMotion as ShipMotion
from .inputs import failure as failure
from .inputs import frozen as frozen
from .inputs import half_pistons as half_pistons
from .inputs import no_failure as no_failure
from .inputs import oil_loss as oil_loss
from .inputs import step_order as step_order
from .inputs import table_order as table_order
from .inputs import zigzag_order as zigzag_order

__all__ = [
    "GEAR_TYPES",
    "DAMPING_MODELS",
    "SteeringGear",
    "default_gear",
    "ship_gear",
    "gear_source",
    "gear_record",
    "ShipMotion",
    "RudderOrder",
    "step_order",
    "table_order",
    "zigzag_order",
    "Failure",
    "failure",
    "no_failure",
    "frozen",
    "half_pistons",
    "oil_loss",
    "GearTorques",
    "SteeringRun",
    "gear_torques",
    "simulate",
    "crossing_time",
    "torque_free_angles",
    "full_speed_condition",
    "IMOResult",
    "imo_check",
    "MinTorque",
    "min_passing_torque",
]
