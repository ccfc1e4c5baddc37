"""Manoeuvres end to end: a 3-DOF MMG ship model (Yasukawa & Yoshimura 2015) whose rudder is this
package's four-quadrant rudder (the MMG standard rudder is a selectable reference), with the steering
gear of :mod:`rudderjax.steering` in the loop; zigzags, turning circles, crash stops and replays;
identification of coefficients from trajectories with optax.

Physics only (no files, no plots); the command line and figures are
:mod:`rudderjax.app.manoeuvre_cases`. Modules, one per concept:

* :mod:`~rudderjax.manoeuvring.hull`: hull forces, MMG standard (v'-r') and drift-angle forms.
* :mod:`~rudderjax.manoeuvring.propeller`: the propeller-hull values and wake w_P(beta_P); the thrust model
  as an object, :class:`FourQuadrantThrust` (4.1) or :class:`MMGThrust` (the MMG polynomial).
* :mod:`~rudderjax.manoeuvring.rudder`: the rudder-hull interaction values both rudders use; the rudder as
  an object, :class:`FourQuadrantRudder` (this package's) or :class:`MMGRudder` (the MMG standard rudder,
  with its own values); the sign conversion.
* :mod:`~rudderjax.manoeuvring.ships`: :class:`ManoeuvringShip`, the MMG data files, built-in ships.
* :mod:`~rudderjax.manoeuvring.equations`: the equations of motion and the assembly of the forces.
* :mod:`~rudderjax.manoeuvring.control`: orders, zigzag reversals, the servo and the steering gear coupling.
* :mod:`~rudderjax.manoeuvring.integrate`: RK4 in ``lax.scan`` (:func:`simulate`).
* :mod:`~rudderjax.manoeuvring.manoeuvres`: zigzag, turning circle, crash stop, replay, and their figures.
* :mod:`~rudderjax.manoeuvring.identify`: fitting coefficients to trajectories.

Radians and SI inside (this package's rudder sign: delta > 0 trailing edge to port); degrees and
"port"/"starboard" at the edges.
"""

from .control import N_REVERSALS as N_REVERSALS
from .control import Manoeuvre as Manoeuvre
from .control import gear_rates as gear_rates
from .control import side_sign as side_sign
from .equations import Forces as Forces
from .equations import accelerations as accelerations
from .equations import ship_forces as ship_forces
from .hull import Hull as Hull
from .hull import HullBetaR as HullBetaR
from .identify import IdentificationResult as IdentificationResult
from .identify import identify as identify
from .identify import trajectory_loss as trajectory_loss
from .integrate import Trajectory as Trajectory
from .integrate import simulate as simulate
from .manoeuvres import ManoeuvreResult as ManoeuvreResult
from .manoeuvres import approach_rate as approach_rate
from .manoeuvres import crash_stop as crash_stop
from .manoeuvres import default_dt as default_dt
from .manoeuvres import replay as replay
from .manoeuvres import stopping_metrics as stopping_metrics
from .manoeuvres import turning_circle as turning_circle
from .manoeuvres import turning_metrics as turning_metrics
from .manoeuvres import zigzag as zigzag
from .manoeuvres import zigzag_metrics as zigzag_metrics
from .propeller import FourQuadrantThrust as FourQuadrantThrust
from .propeller import MMGThrust as MMGThrust
from .propeller import PropellerInteraction as PropellerInteraction
from .rudder import FourQuadrantRudder as FourQuadrantRudder
from .rudder import MMGRudder as MMGRudder
from .rudder import RudderInteraction as RudderInteraction
from .rudder import mmg_angle as mmg_angle
from .ships import ManoeuvringShip as ManoeuvringShip
from .ships import MassProperties as MassProperties
from .ships import builtin_manoeuvring_ships as builtin_manoeuvring_ships
from .ships import load_manoeuvring_ship as load_manoeuvring_ship
from .ships import mmg_open_water as mmg_open_water

__all__ = [
    "ManoeuvringShip",
    "MassProperties",
    "Hull",
    "HullBetaR",
    "PropellerInteraction",
    "RudderInteraction",
    "FourQuadrantRudder",
    "MMGRudder",
    "FourQuadrantThrust",
    "MMGThrust",
    "load_manoeuvring_ship",
    "builtin_manoeuvring_ships",
    "mmg_open_water",
    "mmg_angle",
    "Forces",
    "ship_forces",
    "accelerations",
    "Manoeuvre",
    "N_REVERSALS",
    "side_sign",
    "gear_rates",
    "Trajectory",
    "simulate",
    "ManoeuvreResult",
    "approach_rate",
    "default_dt",
    "zigzag",
    "turning_circle",
    "crash_stop",
    "replay",
    "zigzag_metrics",
    "turning_metrics",
    "stopping_metrics",
    "IdentificationResult",
    "identify",
    "trajectory_loss",
]
