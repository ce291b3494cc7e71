# The LayerNorm zoo configs plus weight augmentation 4 (issue 25): every sampled transition is also trained under 3
# uniform weights, which lengthened the walker2d grid's middle episodes at 100k (benchmarks/results/stability-100k,
# arm layer_norm_augment4). Run at the paper's budget beside the paper-setting and LayerNorm arms of
# benchmarks/results/paper-300k (suite.py --arms; arm names with hpr for HPR-CAPQL).
capql_layer_norm_augment4:
  algo: capql
  description: CAPQL with a LayerNorm critic, each sampled transition also trained under 3 uniform weights
  args: ["-conf", "zoo_configs/capql_layer_norm.yml", "-params", "weight_augmentation:4"]
hpr_capql_layer_norm_augment4:
  algo: hpr_capql
  description: HPR-CAPQL with a LayerNorm critic, each sampled (possibly relabelled) transition also trained under 3 uniform weights
  args: ["-conf", "zoo_configs/hpr_capql_layer_norm.yml", "-params", "weight_augmentation:4"]
