# Arms of the stability screen (suite.py --arms, issue 25): each candidate alone on top of the paper's settings
# (zoo_configs/paper/), beside them. Each is one difference from morl-baselines' CAPQL, whose critic stays bounded on
# mo-walker2d-v5, or a remedy from the literature. -params replaces a whole entry (policy_kwargs included).
capql:
  algo: capql
  description: CAPQL with the paper's settings
  args: ["-conf", "zoo_configs/paper/capql.yml"]
min_weight:
  algo: capql
  description: behaviour weights w_1 ~ U[0.29, 0.71] (morl-baselines' 22.5-degree cone), per episode
  args: ["-conf", "zoo_configs/paper/capql.yml", "--env-kwargs", "min_weight:0.29"]
layer_norm:
  algo: capql
  description: LayerNorm after each hidden Linear layer of the critics (RLPD, BRO, SimBa)
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "policy_kwargs:dict(critic_layer_norm=True)"]
deterministic_rollouts:
  algo: capql
  description: act with tanh(mean) after the warm-up (morl-baselines' CAPQL)
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "deterministic_rollouts:True"]
ortho_init:
  algo: capql
  description: orthogonal initialisation (gain 1), zero biases (morl-baselines' CAPQL)
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "policy_kwargs:dict(ortho_init=True)"]
max_grad_norm:
  algo: capql
  description: critic and actor gradients clipped to L2 norm 10
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "max_grad_norm:10.0"]
batch_128:
  algo: capql
  description: batch 128 and 1000 warm-up steps (morl-baselines' CAPQL)
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "batch_size:128", "learning_starts:1000"]
critic_lr:
  algo: capql
  description: critic learning rate 1e-4 (the actor's stays 3e-4)
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "critic_learning_rate:1e-4"]
min_weight_augment4:
  algo: capql
  description: act with w_1 in [0.29, 0.71] but train every transition under 3 more uniform weights (corners included), so acting and training at the corners are told apart
  args: ["-conf", "zoo_configs/paper/capql.yml", "--env-kwargs", "min_weight:0.29", "-params", "weight_augmentation:4"]
utility_min:
  algo: capql
  description: the twin critics compared on the utility w . Q (TD target and actor take the whole vector of the lower critic) instead of per objective, since the per-objective min leaves an objective the weight ignores a downward bias nothing opposes (at the velocity end the LayerNorm critic's energy Q(s0) is -204 against a return of -51; paper-300k/RUN.md)
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "critic_min:'utility'"]
layer_norm_utility_min:
  algo: capql
  description: the LayerNorm critic with the twin critics compared on the utility (utility_min on top of layer_norm)
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "policy_kwargs:dict(critic_layer_norm=True)", "critic_min:'utility'"]
layer_norm_gamma998:
  algo: capql
  description: the LayerNorm critic with gamma 0.998 (horizon ~500 steps) instead of 0.99, since at gamma 0.99 the grid's middle weights that fall after ~250 steps score above standing in discounted utility (paper-300k/RUN.md)
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "policy_kwargs:dict(critic_layer_norm=True)", "gamma:0.998"]
layer_norm_gamma995:
  algo: capql
  description: the LayerNorm critic with gamma 0.995 (horizon ~200 steps), between the paper's 0.99 and layer_norm_gamma998
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "policy_kwargs:dict(critic_layer_norm=True)", "gamma:0.995"]
hpr_capql:
  algo: hpr_capql
  description: HPR-CAPQL with the paper's settings
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml"]
hpr_layer_norm:
  algo: hpr_capql
  description: HPR-CAPQL with LayerNorm after each hidden Linear layer of the critics
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml", "-params", "policy_kwargs:dict(critic_layer_norm=True)"]
hpr_layer_norm_augment4:
  algo: hpr_capql
  description: HPR-CAPQL with the LayerNorm critic, every sampled (possibly relabelled) transition also trained under 3 uniform weights (layer_norm_augment4's HPR twin)
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml", "-params", "policy_kwargs:dict(critic_layer_norm=True)", "weight_augmentation:4"]
hpr_layer_norm_gamma998:
  algo: hpr_capql
  description: HPR-CAPQL with the LayerNorm critic and gamma 0.998 (layer_norm_gamma998's HPR-CAPQL twin; the buffer's return G follows gamma)
  args: ["-conf", "zoo_configs/paper/hpr_capql.yml", "-params", "policy_kwargs:dict(critic_layer_norm=True)", "gamma:0.998"]
peer_recipe:
  algo: capql
  description: every listed difference from morl-baselines' CAPQL at once (per-step weights from its cone, tanh(mean) rollouts, orthogonal init, batch 128, 1000 warm-up steps), to tell whether they explain its bounded critic before they are bisected
  args: ["-conf", "zoo_configs/paper/capql.yml", "--env-kwargs", "min_weight:0.29", "weight_resample:'step'", "-params", "policy_kwargs:dict(ortho_init=True)", "deterministic_rollouts:True", "batch_size:128", "learning_starts:1000"]
layer_norm_augment4:
  algo: capql
  description: the LayerNorm critic, every sampled transition also trained under 3 uniform weights (Envelope's augmentation), to tell whether the grid's middle, which falls on every LayerNorm run, is under-trained
  args: ["-conf", "zoo_configs/paper/capql.yml", "-params", "policy_kwargs:dict(critic_layer_norm=True)", "weight_augmentation:4"]
