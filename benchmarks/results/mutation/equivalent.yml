# Mutants that cannot change behaviour beyond floating-point rounding, left out of the score (mutant name: reason).
sb3_morl.buffers.relabelling.x_return_aligned_weights__mutmut_14: >-
  `returns <= -30` instead of `< -30`: at exactly -30 the two branches, G and log(softplus(G)), differ by 5e-14.
sb3_morl.buffers.relabelling.x_return_aligned_weights__mutmut_24: >-
  clamping at -31 instead of -30 inside the branch that only sees G >= -30: the clamp never acts.
