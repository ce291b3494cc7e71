# rl-zoo3 hyperparameters of TD3 on the six tasks of the HPR-CAPQL paper and 3-objective mo-hopper-v5.
# TD3 on the preference-conditioned task: a scalar critic Q(s, a, w) learnt on w.r, SB3's TD3 defaults
# (learning rate 1e-3) with rl-zoo3's MuJoCo exploration noise.
# MultiObjectiveReplayBuffer: HPR's buffer without relabelling, so the hpr_ variant differs by the relabelling only.
# Run with: python benchmarks/train.py --algo td3 --env mo-hopper-2obj-v5 --seed 0
# (benchmarks/train.py registers the algorithm and the sb3_morl/* env ids and uses this file by default).
# MOEvalCallback evaluates the deterministic policy on the training task's 32-weight grid every eval_freq steps
# (HV reference point -100 per objective), undiscounted as the paper, with the discounted (gamma 0.99) front of the
# same episodes beside it, and writes evaluations.npz into the run folder.
# rl-zoo3 evals the replay_buffer_class string in its own namespace, hence the __import__ form.

sb3_morl/mo-hopper-2obj-v5: &td3-defaults
  n_timesteps: 300000
  policy: 'MultiInputPolicy'
  learning_starts: 10000
  batch_size: 256
  policy_kwargs: "dict(optimizer_kwargs=dict(fused=True))"  # CAPQL's optimizer: Adam as one fused kernel
  noise_type: 'normal'
  noise_std: 0.1
  replay_buffer_class: "__import__('sb3_morl').MultiObjectiveReplayBuffer"
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_freq: 10000
        discounted_gamma: 0.99  # the discounted front too, as morl-baselines scores, from the same episodes

sb3_morl/mo-walker2d-v5: *td3-defaults
sb3_morl/mo-halfcheetah-v5: *td3-defaults
sb3_morl/mo-humanoid-v5: *td3-defaults
sb3_morl/mo-swimmer-v5: *td3-defaults
sb3_morl/mo-ant-2obj-v5: *td3-defaults
sb3_morl/mo-hopper-v5: *td3-defaults
