"""Captive-test planning: choose the tests that teach the model most, by its own Fisher information.

The modules, in the order the data flow through them:

- :mod:`rudderjax.programme`: the candidate tests (the paper's test families, parameterised);
- :mod:`.information`: each test's information block from the calibration's Jacobian at a prior set;
- :mod:`.criteria`: the design criteria as strategy objects (:class:`V`, :class:`ARel`, :class:`D`, :class:`Ds`);
- :mod:`.design`: greedy selection with block updates, exchange passes,
  repeats, test costs, the robust criterion, and the relaxed design that certifies how near the optimum
  a plan is;
- :mod:`.plan`: :func:`plan_tests` (a plan and its report) and the plan file.
"""

from .criteria import CRITERIA as CRITERIA
from .criteria import ARel as ARel
from .criteria import Criterion as Criterion
from .criteria import D as D
from .criteria import Ds as Ds
from .criteria import V as V
from .criteria import criterion_named as criterion_named
from .criteria import reference_identifiable as reference_identifiable
from .design import evaluate_design as evaluate_design
from .design import relaxed as relaxed
from .design import select_tests as select_tests
from .information import Information as Information
from .information import candidate_information as candidate_information
from .information import default_noise as default_noise
from .information import prior_draws as prior_draws
from .plan import PlanResult as PlanResult
from .plan import plan_tests as plan_tests
from .plan import read_plan as read_plan
from .plan import write_plan as write_plan
