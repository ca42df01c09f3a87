"""Laboratory compression tests: recordings -> Young's moduli, E1/E2 and the transition speed.

Modules: :mod:`.reader` (CSV/text recordings), :mod:`.manifest` (which file is which sample,
mass <-> number fractions), :mod:`.analysis` (fits and aggregation), :mod:`.report` (output
files), :mod:`.plots` (figures like the paper's figure 2), :mod:`.synthetic` (example data).
The stress-strain fitting itself is :mod:`gelgrain.analysis.stress_strain`, shared with the
simulated compression tests.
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
