"""Calibration: fit every coefficient table and scalar to a captive-test campaign.

The modules, in the order the data flow through them:

- :mod:`.statistics`: held-out splits by test, the paper's regression statistics;
- :mod:`.wake`: w_T(eps*) from the measured thrust (4.1);
- :mod:`.arrays`: a campaign's samples as padded arrays;
- :mod:`.residuals`, :mod:`.problem`: the compiled residuals of a ship, layout and loss;
- :mod:`.probes`: the sparse Jacobian from probes of the looked-up values;
- :mod:`.solver`: Levenberg-Marquardt on those Jacobians;
- :mod:`.schedule`: the stages of a full-table fit;
- :mod:`.crossval`, :mod:`.score`, :mod:`.growth`, :mod:`.starts`: cross-validation by test, score tests,
  the model growth (:class:`Grower`, :func:`grow`) and its starts;
- :mod:`.uncertainty`: Gauss-Newton standard errors and identifiability;
- :mod:`.fit`: :func:`fit_ukc` and :func:`fit_campaign`, with a schedule of :mod:`.schedule`:
  :class:`Growth` (default) or :class:`Staged` (every table value); their results, :mod:`.results`.

Constraints by reparameterisation (:mod:`rudderjax.parameters`): K_m and eta in (0, 1) by a sigmoid;
zeta, k_Hv, k_Hr and the uplift > 0 by a softplus; w_T < 1 as 1 - softplus; delta0, the torque tables
and the swirl free. Residuals are (model - measured) / sd(measured) per component; a smoothness penalty on second
differences of every periodic table, and an optional Huber loss against outliers.
"""

from .arrays import bucket as bucket
from .arrays import campaign_arrays as campaign_arrays
from .arrays import component_scales as component_scales
from .crossval import CVSummary as CVSummary
from .crossval import fold_ids as fold_ids
from .fit import fit_campaign as fit_campaign
from .fit import fit_ukc as fit_ukc
from .fit import start_coefficients as start_coefficients
from .grower import Grower as Grower
from .growth import GrownModel as GrownModel
from .growth import Selection as Selection
from .growth import grow as grow
from .probes import ProbePattern as ProbePattern
from .problem import Problem as Problem
from .results import CampaignFit as CampaignFit
from .results import FitResult as FitResult
from .results import GrowthSummary as GrowthSummary
from .schedule import GROWTH as GROWTH
from .schedule import SCHEDULES as SCHEDULES
from .schedule import Growth as Growth
from .schedule import Stage as Stage
from .schedule import Staged as Staged
from .schedule import torque_tables_used as torque_tables_used
from .score import directions_matrix as directions_matrix
from .score import score_tests as score_tests
from .solver import levenberg_marquardt as levenberg_marquardt
from .solver import stage_directions as stage_directions
from .statistics import component_statistics as component_statistics
from .statistics import heldout_mask as heldout_mask
from .statistics import regression_stats as regression_stats
from .wake import wake_from_thrust as wake_from_thrust
