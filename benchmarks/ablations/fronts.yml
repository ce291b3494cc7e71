# Arms of the fronts ablation (suite.py --arms): each remedy alone on top of HPR-CAPQL's paper settings, beside the
# two baselines. -params replaces the whole replay_buffer_kwargs of the zoo entry, so an arm restates K.
capql:
  algo: capql
  description: CAPQL with the paper's settings (no relabelling)
  args: ["-conf", "zoo_configs/paper/capql.yml"]
hpr_capql:
  algo: hpr_capql
  description: HPR-CAPQL with the paper's settings (neighbourhood, K = 2, kappa = 20)
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml"]
uniform:
  algo: hpr_capql
  description: relabel with Dir(1) over the whole simplex, the same relabelled share (K = 2, rho = 2/3)
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml", "-params", "replay_buffer_kwargs:dict(strategy='uniform', n_sampled_preference=2)"]
step_weights:
  algo: hpr_capql
  description: a new behaviour weight every step (both CAPQL reference implementations)
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml", "--env-kwargs", "weight_resample:'step'"]
augment4:
  algo: hpr_capql
  description: every sampled transition trained under its weight and 3 uniform ones (Envelope's N = 4), same rows per step
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml", "-params", "weight_augmentation:4"]
ent_auto:
  algo: hpr_capql
  description: a learnt entropy coefficient (SAC's target entropy) instead of alpha = 0.2
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml", "-params", "ent_coef:'auto'"]
ent_0.1:
  algo: hpr_capql
  description: alpha = 0.1
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml", "-params", "ent_coef:0.1"]
uniform_ent_auto:
  algo: hpr_capql
  description: the two best remedies of seed 0 together, Dir(1) relabels (rho 2/3) and a learnt entropy coefficient
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml", "-params", "replay_buffer_kwargs:dict(strategy='uniform', n_sampled_preference=2)", "ent_coef:'auto'"]
