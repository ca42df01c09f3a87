"""Simulated laboratory tests on free-standing samples (self-weight, compression, shear, rate):
the physics.

* :mod:`.samples`: cylinders / blocks carved from a bulk packing, coated by alpha;
* :mod:`.walls`: the frictional floor and plates, and the dimensionless gravity G;
* :mod:`.simulation`: the driver on the frictional granular engine (:mod:`gelgrain.granular`:
  rotations, Coulomb friction, rolling resistance, the coated well, bond lifetimes), the
  parameters and the unit map;
* :mod:`.slump`, :mod:`.compress`, :mod:`.shear`, :mod:`.rate`: the tests (compress and slump
  checkpoint to GSD and resume bit for bit).

Running them as tasks of a study (mixtures, ``--fraction``, the bulk cache, sweeps), their
tables and figures: :mod:`gelgrain.studies.mechanical_tests`.
"""

from .compress import CompressResult, compress
from .rate import RateResult, rate_sweep
from .samples import Sample, carve, make_sample, sample_dimensions
from .shear import ShearResult, shear
from .simulation import MechanicsParams, Simulation
from .slump import SlumpResult, slump, verdict

__all__ = ["CompressResult", "MechanicsParams", "RateResult", "Sample", "ShearResult",
           "Simulation", "SlumpResult", "carve", "compress", "make_sample", "rate_sweep",
           "sample_dimensions", "shear", "slump", "verdict"]
