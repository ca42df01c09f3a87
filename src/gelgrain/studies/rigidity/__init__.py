"""The rigidity study run inside ``gelgrain reproduce``: rigorous rigidity criteria (pebble
games) and elastic moduli against the coated fraction, beside the paper's proxy.

* :mod:`.measure`: the measures of one sample (:func:`rigidity_sample`) and its rows;
* :mod:`.table`: aggregation per alpha and the thresholds;
* :mod:`.report`: the ``report.md`` section; :mod:`.figure`: ``rigidity.png``.
"""

from ..thresholds import MODULUS_LEVEL, modulus_jump, modulus_onset
from .figure import rigidity_figure
from .measure import SAMPLE_COLUMNS, TAG, rigidity_rows, rigidity_sample, split_rows
from .report import report_lines
from .table import (
    CRITERIA,
    MODULI,
    QUANTITIES,
    TABLE_COLUMNS,
    aggregate_rigidity,
    rigidity_thresholds,
)

__all__ = ["CRITERIA", "MODULI", "MODULUS_LEVEL", "QUANTITIES", "SAMPLE_COLUMNS", "TABLE_COLUMNS",
           "TAG", "aggregate_rigidity", "modulus_jump", "modulus_onset", "report_lines",
           "rigidity_figure", "rigidity_rows", "rigidity_sample", "rigidity_thresholds",
           "split_rows"]
