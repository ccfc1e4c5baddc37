"""rudderjax: the four-quadrant rudder force and torque model of Delefortrie et al. as pure JAX functions.

Data flows one way: ship + coefficients + operating points -> kinematics -> inflow -> forces and
torque (:func:`evaluate`) -> consumers: force maps (:func:`force_map`), sensitivity
(:func:`jacobian_map`), calibration (:func:`fit_campaign`), discovery (:func:`discover`) and the
steering engine (:mod:`rudderjax.steering`). The command line and the file writers live in
:mod:`rudderjax.app`.

The names below are loaded on first use (``import rudderjax`` imports none of the packages: the
command line then pays only for what a command needs); ``rudderjax.NAME`` and ``from rudderjax import
NAME`` work as before, and any submodule is reachable as ``rudderjax.MODULE``.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

# name -> the submodule that defines it (a name equal to its module is the submodule itself)
_LAZY = {
    "calibration": "calibration",
    "coefficients": "coefficients",
    "discovery": "discovery",
    "forcemap": "forcemap",
    "forces": "forces",
    "inflow": "inflow",
    "kinematics": "kinematics",
    "openwater": "openwater",
    "parameters": "parameters",
    "propeller": "propeller",
    "sensitivity": "sensitivity",
    "steering": "steering",
    "planning": "planning",
    "programme": "programme",
    "studies": "studies",
    "tables": "tables",
    "torque": "torque",
    "CampaignFit": "calibration",
    "FitResult": "calibration",
    "fit_campaign": "calibration",
    "fit_ukc": "calibration",
    "heldout_mask": "calibration",
    "regression_stats": "calibration",
    "wake_from_thrust": "calibration",
    "Campaign": "campaign",
    "load_campaign": "campaign",
    "write_campaign": "campaign",
    "Coefficients": "coefficients",
    "CoefficientsByUKC": "coefficients",
    "InflowCoefficients": "coefficients",
    "TorqueCoefficients": "coefficients",
    "default_coefficients": "coefficients",
    "load_coefficients": "coefficient_files",
    "mirror_coefficients": "coefficients",
    "null_coefficients": "coefficients",
    "save_coefficients": "coefficient_files",
    "EFFECTS": "discovery",
    "DiscoveryReport": "discovery",
    "discover": "discovery",
    "plain_coefficients": "discovery",
    "with_effect": "discovery",
    "force_map": "forcemap",
    "InputError": "io",
    "RudderForces": "model",
    "TwinForces": "model",
    "evaluate": "model",
    "evaluate_grid": "model",
    "evaluate_staged": "model",
    "rudder_forces": "model",
    "select_coefficients": "model",
    "twin_rudder_forces": "model",
    "jacobian_map": "sensitivity",
    "Ship": "ship",
    "load_ship": "ship",
    "mirror_ship": "ship",
    "SteeringGear": "steering",
    "default_gear": "steering",
    "imo_check": "steering",
    "min_passing_torque": "steering",
    "simulate": "steering",
    "generate_campaign": "synthetic",
    "Table": "tables",
}
__all__ = list(_LAZY)  # ``from rudderjax import *`` loads them all, as before

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from . import calibration as calibration
    from . import coefficients as coefficients
    from . import discovery as discovery
    from . import forcemap as forcemap
    from . import forces as forces
    from . import inflow as inflow
    from . import kinematics as kinematics
    from . import openwater as openwater
    from . import parameters as parameters
    from . import propeller as propeller
    from . import sensitivity as sensitivity
    from . import steering as steering
    from . import studies as studies
    from . import tables as tables
    from . import torque as torque
    from .calibration import CampaignFit as CampaignFit
    from .calibration import FitResult as FitResult
    from .calibration import fit_campaign as fit_campaign
    from .calibration import fit_ukc as fit_ukc
    from .calibration import heldout_mask as heldout_mask
    from .calibration import regression_stats as regression_stats
    from .calibration import wake_from_thrust as wake_from_thrust
    from .campaign import Campaign as Campaign
    from .campaign import load_campaign as load_campaign
    from .campaign import write_campaign as write_campaign
    from .coefficient_files import load_coefficients as load_coefficients
    from .coefficient_files import save_coefficients as save_coefficients
    from .coefficients import Coefficients as Coefficients
    from .coefficients import CoefficientsByUKC as CoefficientsByUKC
    from .coefficients import InflowCoefficients as InflowCoefficients
    from .coefficients import TorqueCoefficients as TorqueCoefficients
    from .coefficients import default_coefficients as default_coefficients
    from .coefficients import mirror_coefficients as mirror_coefficients
    from .coefficients import null_coefficients as null_coefficients
    from .discovery import EFFECTS as EFFECTS
    from .discovery import DiscoveryReport as DiscoveryReport
    from .discovery import discover as discover
    from .discovery import plain_coefficients as plain_coefficients
    from .discovery import with_effect as with_effect
    from .forcemap import force_map as force_map
    from .io import InputError as InputError
    from .model import RudderForces as RudderForces
    from .model import TwinForces as TwinForces
    from .model import evaluate as evaluate
    from .model import evaluate_grid as evaluate_grid
    from .model import evaluate_staged as evaluate_staged
    from .model import rudder_forces as rudder_forces
    from .model import select_coefficients as select_coefficients
    from .model import twin_rudder_forces as twin_rudder_forces
    from .sensitivity import jacobian_map as jacobian_map
    from .ship import Ship as Ship
    from .ship import load_ship as load_ship
    from .ship import mirror_ship as mirror_ship
    from .steering import SteeringGear as SteeringGear
    from .steering import default_gear as default_gear
    from .steering import imo_check as imo_check
    from .steering import min_passing_torque as min_passing_torque
    from .steering import simulate as simulate
    from .synthetic import generate_campaign as generate_campaign
    from .tables import Table as Table


def __getattr__(name: str):
    """``rudderjax.NAME``: import the submodule that defines NAME (or the submodule NAME) on first use."""
    module = _LAZY.get(name)
    if module is None:
        try:
            value = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    else:
        value = importlib.import_module(f"{__name__}.{module}")
        if module != name:
            value = getattr(value, name)
    globals()[name] = value  # later look-ups are plain attribute reads
    return value


def __dir__():
    return sorted({*globals(), *_LAZY})


try:
    __version__ = version("rudderjax")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
