"""rudderjax: the four-quadrant rudder force and torque model of Delefortrie et al. as pure JAX functions.

Data flows one way: ship + coefficients + operating points -> kinematics -> inflow -> forces and
torque -> consumers (sweeps and studies, sensitivity, steering; calibration and discovery to come).
"""

from importlib.metadata import PackageNotFoundError, version

from . import coefficients as coefficients
from . import forces as forces
from . import inflow as inflow
from . import kinematics as kinematics
from . import openwater as openwater
from . import propeller as propeller
from . import sensitivity as sensitivity
from . import steering as steering
from . import studies as studies
from . import sweep as sweep
from . import tables as tables
from . import torque as torque
from .coefficients import Coefficients as Coefficients
from .coefficients import CoefficientsByUKC as CoefficientsByUKC
from .coefficients import InflowCoefficients as InflowCoefficients
from .coefficients import TorqueCoefficients as TorqueCoefficients
from .coefficients import default_coefficients as default_coefficients
from .coefficients import load_coefficients as load_coefficients
from .coefficients import mirror_coefficients as mirror_coefficients
from .coefficients import null_coefficients as null_coefficients
from .coefficients import save_coefficients as save_coefficients
from .io import InputError as InputError
from .model import RudderForces as RudderForces
from .model import TwinForces as TwinForces
from .model import evaluate as evaluate
from .model import evaluate_grid as evaluate_grid
from .model import evaluate_staged as evaluate_staged
from .model import rudder_forces as rudder_forces
from .model import twin_rudder_forces as twin_rudder_forces
from .ship import Ship as Ship
from .ship import load_ship as load_ship
from .ship import mirror_ship as mirror_ship
from .tables import Table as Table

try:
    __version__ = version("rudderjax")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
