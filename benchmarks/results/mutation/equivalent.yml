# Mutants that cannot change behaviour beyond floating-point rounding, left out of the score (mutant name: reason).
sb3_morl.buffers.relabelling.x_return_aligned_weights__mutmut_14: >-
  `returns <= -30` instead of `< -30`: at exactly -30 the two branches, G and log(softplus(G)), differ by 5e-14.
sb3_morl.buffers.relabelling.x_return_aligned_weights__mutmut_24: >-
  clamping at -31 instead of -30 inside the branch that only sees G >= -30: the clamp never acts.
sb3_morl.common.metrics.x__non_dominated_mask__mutmut_9: >-
  `dtype=None` instead of `dtype=bool`: moocore.is_nondominated already returns a boolean array.
sb3_morl.common.metrics.x__non_dominated_mask__mutmut_11: >-
  `dtype` dropped: moocore.is_nondominated already returns a boolean array.
sb3_morl.common.metrics.x__non_dominated_mask__mutmut_14: >-
  `keep_weakly=None`: falsy, moocore treats it as False, the value passed.
sb3_morl.common.metrics.x__non_dominated_mask__mutmut_17: >-
  `keep_weakly` dropped: moocore's default is False, the value passed.
sb3_morl.common.metrics.x_hypervolume__mutmut_30: >-
  `points >= ref` instead of `>`: a point equal to the reference on one objective bounds a box of zero volume.
sb3_morl.common.weights.x_project_to_simplex__mutmut_29: >-
  `np.sort(-rows)` without `axis=1`: numpy sorts along the last axis, and `rows` is always 2-D (`np.atleast_2d`).
sb3_morl.common.weights.x_project_to_simplex__mutmut_52: >-
  `>= 0` instead of `> 0` in the support test: an index where `u_k - (sum_{i<=k} u_i - 1) / k` is exactly 0 has
  `u_k` equal to the threshold of the support without it, so including it gives the same theta and projection.
sb3_morl.common.precision.xǁComputeCopyǁgrads_to_master__mutmut_3: >-
  `strict=None` in the zip of master and copy parameters: the copy is a deepcopy of the master, the lists are
  always the same length (ruff's B905 asks for `strict=`).
sb3_morl.common.precision.xǁComputeCopyǁgrads_to_master__mutmut_6: >-
  `strict` dropped, as above: equal lengths always.
sb3_morl.common.precision.xǁComputeCopyǁgrads_to_master__mutmut_7: >-
  `strict=False`, as above: equal lengths always.
sb3_morl.common.evaluation.x__run_episodes__mutmut_25: >-
  `dtype=None` instead of `dtype=np.float64` for the returns' zeros: numpy's default dtype is float64 (kept explicit,
  as the docstring promises float64).
sb3_morl.common.evaluation.x__run_episodes__mutmut_27: >-
  `dtype` dropped from the returns' zeros: numpy's default dtype is float64.
sb3_morl.common.evaluation.x__run_episodes__mutmut_30: >-
  `dtype=None` for the episode lengths' zeros: float64 counts instead of int64; they are only averaged (a float).
sb3_morl.common.evaluation.x__run_episodes__mutmut_32: >-
  `dtype` dropped for the episode lengths' zeros: as mutant 30.
sb3_morl.common.evaluation.x__run_episodes__mutmut_35: >-
  `dtype=None` for the discounts' ones: numpy's default dtype is float64.
sb3_morl.common.evaluation.x__run_episodes__mutmut_37: >-
  `dtype` dropped for the discounts' ones: numpy's default dtype is float64.
sb3_morl.common.evaluation.x__run_episodes__mutmut_83: >-
  `dtype=None` for the step's vector rewards: numpy's default dtype is float64.
sb3_morl.common.evaluation.x__run_episodes__mutmut_85: >-
  `dtype` dropped for the step's vector rewards: numpy's default dtype is float64.
