"""The records FIRE's kernels pass around (named tuples, which numba passes as structs of
their fields: grouping costs nothing in the loops).

Records of arrays are views: a record is rebuilt, never changed, when the driver replaces an
array (a list rebuild renumbers the grains and allocates new lists).
"""

from __future__ import annotations

from collections import namedtuple

# the update pass's arrays: positions and radii ``xd`` (N + G, 4) and flat views (``x`` of
# xd, ``v`` velocities, ``f`` forces, ``ref`` reference positions of the list), the ghosts'
# sources and shifts (pair.update_ghosts)
Moves = namedtuple("Moves", "xd x v f ref gsrc gshift")

# the update of a step (passes._update_chunk): time step, 1 / mass, velocity mixing
# v <- a v + b f, half step back (FIRE 2.0), mode (rules.MODE_*)
Kick = namedtuple("Kick", "dt inv_m a b halfback mode")

# the dot pass's arrays: flat views ``v``, ``f`` of the velocities and forces, ``f3`` the
# forces (N + G, 3), the chunk buffers flat (``fb``) and not (``fbuf``), chunk 1's flat buffer
# ``ga`` and its reach of real rows ``alo..ahi``, the ghosts' sources, the buffers' reach
Folds = namedtuple("Folds", "v f f3 fb fbuf ga alo ahi gsrc reach")

# the pair interaction: species (N + G,), the matrices of potentials.Harmonic, the well
# shift, the number of species, the pair table (pair._pair_table), the uniform repulsion
# (pair.uniform_repulsion)
Pot = namedtuple("Pot", "species kmat kamat rcmat shift ns tab ku")

# the grains, renumbered together at each rebuild: positions and radii ``xd`` (N + G, 4),
# image counts (N, 3), species (N + G,), velocities (or the external forces) (N, 3), the
# original index of each place (N,)
Grains = namedtuple("Grains", "xd images species v perm")

# the outer list (built from the cells; lists._outer) and its layout: CSR ``start``, the half
# list (rows, nbr), the ghosts' sources and shifts, the cells' starts (``cstart``), the force
# chunks' row ``bounds``, their ``heads``, the first pair past each head ``hs``, the buffers'
# ``reach`` (pair.chunk_layout), the wavefront's ``need`` and ``ext`` (wavefront.block_needs)
Outer = namedtuple("Outer", "start rows nbr gsrc gshift cstart bounds heads hs reach need ext")

# the list the forces run over (the outer one or the inner one filtered from it): its half
# list (rows, nbr), its row blocks' first pairs ``bp`` and each chunk's first pair past its
# head ``hs`` (lists._list_blocks)
Lst = namedtuple("Lst", "rows nbr bp hs")

# the list events' constants: the box ``h``, its cells ``nc``, the cutoff factor, the outer
# and inner skins, the force chunks, the two-level list (``two``), whether the run may sweep
# (wavefront), whether particles may escape, the escape thresholds (squared: since the outer
# list's build, since the last filtering), the cells' width left over the cutoff, the shifts
# of the image codes (cells.shift_table)
Conf = namedtuple("Conf", "h nc factor skin inner nchunk two may_sweep esc_on th_o2 th_f2 "
                          "slack tshift")

# the escaped particles (module escape): ``elist[:ne]`` escaped at positions ``xs``, their
# side list (sa, sb, ssh)[:nsp], its extra width ``w_side`` and skin ``sigma``
Side = namedtuple("Side", "elist ne xs w_side sigma sa sb ssh nsp")

# what the plain steps run under: FIRE's constants, the variant, the list's bound (u_1 +
# u_2)^2 <= lim2, the stop tests (ftol^2, etol, the step cap and the steps of earlier calls),
# the wavefront mode (_config.wave_mode)
Run = namedtuple("Run", "params variant lim2 ftol2 etol max_steps done wave_mode")

# the team's per-chunk sums: the update pass's two largest displacements, the dot pass's
# sums, the force chunks' energies (and the side list's), each member's sweep displacements,
# the dot pass's blocks (team._dots_split)
Parts = namedtuple("Parts", "upart dpart ech wpart dsplit")
