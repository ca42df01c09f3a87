"""The reference numbers of Fujio et al. that the studies compare with."""

from __future__ import annotations

#: the paper's numbers (Fujio et al., text and figures 4c, 5c)
PAPER = {
    "beta_c_jump_alpha": 0.3,
    "z_cluster_at_0.3": 2.77,
    "beta_r_at_0.5": 0.0,
    "beta_r_at_0.6": 0.3,
}
#: the paper's experimental thresholds, in coated mass fraction (Fujio et al.)
PAPER_EXPERIMENT = {"shape_kept_from": (0.3, 0.5), "youngs_modulus_jump": (0.5, 0.6)}

#: the paper's laboratory results on its two-sand mixture, in coated mass fraction unless
#: stated (H. Fujio, H. Yokota, M. Tani, R. Kurita, "Gel-like granular materials with high
#: durability and high deformability", arXiv:2302.09770: the experiments of its figures 1-3
#: and their text). Intervals (lo, hi): the threshold lies between the two measured fractions
#: (None: that side not measured).
PAPER_LAB = {
    # slump: a mound at alpha <= 0.25, the shape partly kept at 0.3-0.4, fully from 0.5
    "slump_partial_from": (0.25, 0.3),
    "slump_kept_from": (0.4, 0.5),
    "heap_angle_deg": (20.0, 25.0),
    # compression: collapse for alpha <= 0.3 (the next measured fraction, 0.4, stands)
    "compress_stands_from": (0.3, 0.4),
    # Young's modulus jumps between 0.5 and 0.6 and is flat above
    "E_jump": (0.5, 0.6),
    # E1 (alpha 0.4-0.5) and E2 (0.6-1.0) rise about 5x at the transition speed
    "rise_E1": 5.0,
    "rise_E2": 5.0,
    "v_t_mm_s": 0.2,
    "tau_s": 1.0,
    # from 0.6 the samples deform to strain 0.15 in compression and shear without cracking
    "one_piece_compress_from": (None, 0.6),
    "one_piece_shear_from": (None, 0.6),
    "max_strain": 0.15,
    # and then stand for at least an hour
    "stands_s": 3600.0,
}
