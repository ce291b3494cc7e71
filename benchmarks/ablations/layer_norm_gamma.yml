# The LayerNorm zoo configs with gamma 0.998 (horizon ~500 steps) instead of the paper's 0.99 (issue 25): at gamma
# 0.99 the walker2d grid's middle weights that fall after ~250 steps score above standing in discounted utility
# (benchmarks/results/paper-300k/RUN.md, "Why the middle falls"), and at 100k gamma 0.998 lengthened those episodes
# (benchmarks/results/stability-100k, arm layer_norm_gamma998). Run at the paper's budget beside the paper-setting and
# LayerNorm arms of benchmarks/results/paper-300k (suite.py --arms; arm names with hpr for HPR-CAPQL).
capql_layer_norm_gamma998:
  algo: capql
  description: CAPQL with a LayerNorm critic and gamma 0.998
  args: ["-conf", "zoo_configs/capql_layer_norm.yml", "-params", "gamma:0.998"]
hpr_capql_layer_norm_gamma998:
  algo: hpr_capql
  description: HPR-CAPQL with a LayerNorm critic and gamma 0.998 (the buffer's episode return G follows gamma)
  args: ["-conf", "zoo_configs/hpr_capql_layer_norm.yml", "-params", "gamma:0.998"]
