"""rudderjax: the four-quadrant rudder force and torque model of Delefortrie et al. as pure JAX functions.

Data flows one way: ship + coefficients + operating points -> kinematics -> inflow -> forces and
torque (:func:`evaluate`) -> consumers: force maps (:func:`force_map`), sensitivity
(:func:`jacobian_map`), calibration (:func:`fit_campaign`), discovery (:func:`discover`), test
planning (:mod:`rudderjax.planning`), the steering engine (:mod:`rudderjax.steering`) and manoeuvres
(:mod:`rudderjax.manoeuvring`). The command line and the file writers live in :mod:`rudderjax.app`.

The public API is the ``from .MODULE import NAME as NAME`` list below, and only it (docs/api.md; tested
against it). The names are loaded on first use: ``import rudderjax`` imports none of the packages, so
that the command line pays only for what a command needs. The lazy table is read from that list, so
there is one list.
"""

from __future__ import annotations

import ast
import importlib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the public API (what type checkers and editors see; read by _public_names at run time)
    from . import calibration as calibration
    from . import coefficients as coefficients
    from . import discovery as discovery
    from . import forcemap as forcemap
    from . import forces as forces
    from . import inflow as inflow
    from . import kinematics as kinematics
    from . import manoeuvring as manoeuvring
    from . import openwater as openwater
    from . import parameters as parameters
    from . import planning as planning
    from . import programme as programme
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
    from .coefficients import plain_coefficients as plain_coefficients
    from .discovery import EFFECTS as EFFECTS
    from .discovery import DiscoveryReport as DiscoveryReport
    from .discovery import discover as discover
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


def _public_names() -> dict[str, str]:
    """NAME -> the submodule that defines it ("" for a submodule), from the ``if TYPE_CHECKING:`` list above."""
    tree = ast.parse(Path(__file__).read_text(encoding="utf-8"))
    block = next(node for node in tree.body if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING")
    return {alias.asname: node.module or "" for node in block.body for alias in node.names}


_PUBLIC = _public_names()
__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    """``rudderjax.NAME``: import the submodule that defines NAME (or the submodule NAME) on first use."""
    module = _PUBLIC.get(name)
    if module is None:
        try:
            value = importlib.import_module(f"{__name__}.{name}")  # any other submodule, as ``rudderjax.MODULE``
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    elif module:
        value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    else:
        value = importlib.import_module(f"{__name__}.{name}")
    globals()[name] = value  # later look-ups are plain attribute reads
    return value


def __dir__():
    return sorted({*globals(), *_PUBLIC})


try:
    __version__ = version("rudderjax")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
