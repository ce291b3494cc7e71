# The zoo configs zoo_configs/*_layer_norm_utility_min.yml: LayerNorm critics with the twin critics compared on the
# utility w . Q (critic_min: utility) instead of per objective (issue 25). On the stability screen
# (benchmarks/results/stability-100k, walker2d seeds 2 and 4 at 100k) it was the best arm on every column (HV 1.60 /
# 1.15 against LayerNorm's 1.05 / 0.71, critic loss at most 7.6x its first tenth). Run at the paper's budget beside the
# paper-setting and LayerNorm arms of benchmarks/results/paper-300k (suite.py --arms; arm names with hpr for HPR-CAPQL).
capql_layer_norm_utility_min:
  algo: capql
  description: CAPQL with a LayerNorm critic and the twin critics compared on the utility
  args: ["-conf", "zoo_configs/capql_layer_norm_utility_min.yml"]
hpr_capql_layer_norm_utility_min:
  algo: hpr_capql
  description: HPR-CAPQL with a LayerNorm critic and the twin critics compared on the utility
  args: ["-conf", "zoo_configs/hpr_capql_layer_norm_utility_min.yml"]
