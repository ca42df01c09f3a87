"""The simulated laboratory tests (slump, compression, shear, loading rate) as a study.

* :mod:`.tasks`: one test of one sample as a task (mixtures, the ``--fraction`` conversion, the
  bulk-packing cache), run in process or through :func:`gelgrain.sweep.run`;
* :mod:`.tables`: the tables' headers, long curve tables and summaries;
* :mod:`.figures`: their figures.

The physics of the tests (samples, walls, the overdamped simulation, the tests themselves) is
:mod:`gelgrain.mechanics`.
"""

from .tasks import (
    PROTOCOL_KEYS,
    TESTS,
    alpha_columns,
    alpha_key,
    bulk_packing,
    coated_sample,
    run_points,
    run_task,
)

__all__ = ["PROTOCOL_KEYS", "TESTS", "alpha_columns", "alpha_key", "bulk_packing",
           "coated_sample", "run_points", "run_task"]
