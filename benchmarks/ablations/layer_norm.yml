# Arms of the stability issue's confirmation (issue 25, part 3): the LayerNorm-critic zoo configs of both algorithms,
# run beside the paper-setting arms of benchmarks/results/paper-300k (suite.py --arms; arm names with hpr for HPR-CAPQL).
capql_layer_norm:
  algo: capql
  description: CAPQL, the paper's settings plus a LayerNorm critic (zoo_configs/capql_layer_norm.yml)
  args: ["-conf", "zoo_configs/capql_layer_norm.yml"]
hpr_capql_layer_norm:
  algo: hpr_capql
  description: HPR-CAPQL, the paper's settings plus a LayerNorm critic (zoo_configs/hpr_capql_layer_norm.yml)
  args: ["-conf", "zoo_configs/hpr_capql_layer_norm.yml"]
