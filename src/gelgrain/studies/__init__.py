"""Studies: the orchestration above the physics API (and the only layer besides the CLI that
uses :mod:`gelgrain.sweep`).

* :mod:`.percolation`: the paper's percolation study, ``gelgrain reproduce`` (figures 4, 5);
* :mod:`.rigidity`: the rigidity study run inside it (pebble games and elastic moduli beside
  the paper's proxy);
* :mod:`.mechanical_tests`: the simulated laboratory tests (slump, compression, shear, loading
  rate) as tasks, their tables and figures;
* :mod:`.thresholds`: where an order parameter or a modulus crosses a level;
* :mod:`.paper_values`: the paper's reference numbers;
* :mod:`.report`: formatting shared by the ``report.md`` writers;
* :mod:`.submit`: the one path from a study's tasks to :func:`gelgrain.sweep.run`;
* :mod:`.packing_cache`: packings cached as GSD files, reused only when made with every
  parameter of the run.
"""
