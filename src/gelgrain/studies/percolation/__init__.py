"""The paper's percolation study, ``gelgrain reproduce`` (Fujio et al., figures 4 and 5).

* :mod:`.params`: :class:`StudyParams` and the study's mixture;
* :mod:`.packings`: seeds, the packing cache, packings with species drawn before packing;
* :mod:`.measure`: the observables of every draw and the unit of work :func:`run_config`;
* :mod:`.tables`: columns, aggregation per alpha, thresholds;
* :mod:`.snapshots`: GSD snapshots and 3D views; :mod:`.figures`: the order-parameter figures;
* :mod:`.report`: ``report.md``; :mod:`.study`: :func:`reproduce`, the driver.
"""

from .measure import analyze_packing, run_config, run_drawn_config, sweep_task
from .packings import (
    drawn_packing,
    expected_protocol_parameters,
    get_packing,
    packing_path,
    packing_seed,
    replacement_seed,
)
from .params import DEFAULT_N, PEBBLE_KINDS, PLACEMENTS, StudyParams, study_mixture
from .snapshots import write_snapshots
from .study import reproduce
from .tables import (
    CSV_COLUMNS,
    FRACTION_SAMPLE_COLUMNS,
    SAMPLE_COLUMNS,
    aggregate,
    aggregate_study,
    sample_columns,
    table_columns,
    thresholds,
)

__all__ = ["CSV_COLUMNS", "DEFAULT_N", "FRACTION_SAMPLE_COLUMNS", "PEBBLE_KINDS", "PLACEMENTS",
           "SAMPLE_COLUMNS", "StudyParams", "aggregate", "aggregate_study", "analyze_packing",
           "drawn_packing", "expected_protocol_parameters", "get_packing", "packing_path",
           "packing_seed", "replacement_seed", "reproduce", "run_config", "run_drawn_config",
           "sample_columns", "study_mixture", "sweep_task", "table_columns", "thresholds",
           "write_snapshots"]
