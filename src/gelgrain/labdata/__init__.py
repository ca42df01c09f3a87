"""Lab data: recorded laboratory compression tests -> Young's moduli, E1/E2 and the transition
speed (``gelgrain labdata``; the simulated tests are :mod:`gelgrain.mechanics`).

Modules: :mod:`.reader` (CSV/text recordings), :mod:`.manifest` (which file is which sample,
mass <-> number fractions), :mod:`.analysis` (fits and aggregation), :mod:`.report` (output
files), :mod:`.plots` (figures like the paper's figure 2), :mod:`.synthetic` (example data).
The stress-strain fit (:mod:`gelgrain.analysis.stress_strain`) and the E1/E2 and v_t fits
(:mod:`gelgrain.analysis.loading_rate`) are shared with the simulated tests.
"""

from .analysis import LabParams, LabResult, analyze, analyze_file, fit_transition
from .manifest import (
    Geometry,
    Manifest,
    ManifestEntry,
    ManifestError,
    read_manifest,
)
from .reader import Recording, RecordingError, read_recording

__all__ = [
    "Geometry",
    "LabParams",
    "LabResult",
    "Manifest",
    "ManifestEntry",
    "ManifestError",
    "Recording",
    "RecordingError",
    "analyze",
    "analyze_file",
    "fit_transition",
    "read_manifest",
    "read_recording",
]
