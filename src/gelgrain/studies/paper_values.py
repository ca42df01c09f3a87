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
