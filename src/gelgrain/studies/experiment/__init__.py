"""``gelgrain experiment``: the paper's laboratory tests (slump, compression, shear, loading
rate) on its two-sand mixture in mass fraction, with the thresholds beside the paper's numbers
and the rigidity criteria.

* :mod:`.config`: options, defaults and the TOML file (``config.toml``, ``--config``);
* :mod:`.tasks`: the grid of tasks and the task function (resumable sweep store);
* :mod:`.hold`: the hold after the loading (creep);
* :mod:`.thresholds`: thresholds from the rows, their spread over seeds, the criterion each
  follows;
* :mod:`.units`: the reduced-to-laboratory unit map and the dimensionless groups;
* :mod:`.figures`, :mod:`.report`: the three figures and ``report.md``;
* :mod:`.study`: the driver (:func:`run_experiment`).
"""

from .config import DEFAULTS, ConfigError, read_config, resolve, to_toml, write_config
from .study import OUTPUTS, run_experiment

__all__ = ["DEFAULTS", "OUTPUTS", "ConfigError", "read_config", "resolve", "run_experiment",
           "to_toml", "write_config"]
