"""Discovery: find what the model is missing where it disagrees with measurements.

- :mod:`rudderjax.effects` (re-exported here): the effect library, each effect as parameter
  directions with a null (shared with the calibration's model growth);
- :mod:`.localise`: the held-out gap, the noise level, residuals by bin;
- :func:`score_tests` (from :mod:`rudderjax.calibration.score`): score tests of candidate effects at the base fit;
- :mod:`.workflow`: :func:`discover`, the loop of fit, localise, rank, confirm;
- :mod:`.report`: :class:`DiscoveryReport`;
- :mod:`.terms`: :func:`search_terms`, the term search for what the library lacks.
"""

from ..calibration import directions_matrix as directions_matrix
from ..calibration import score_tests as score_tests
from ..coefficients import plain_coefficients as plain_coefficients
from ..effects import EFFECTS as EFFECTS
from ..effects import Effect as Effect
from ..effects import Shapes as Shapes
from ..effects import base_directions as base_directions
from ..effects import effect_directions as effect_directions
from ..effects import effect_names as effect_names
from ..effects import register as register
from ..effects import with_effect as with_effect
from .localise import gap as gap
from .localise import localise as localise
from .localise import noise_gap as noise_gap
from .localise import regions as regions
from .localise import unexplained as unexplained
from .report import DiscoveryCV as DiscoveryCV
from .report import DiscoveryReport as DiscoveryReport
from .report import DiscoveryStep as DiscoveryStep
from .report import DiscoveryTrial as DiscoveryTrial
from .terms import search_terms as search_terms
from .workflow import discover as discover
