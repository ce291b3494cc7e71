# Mutants that cannot change behaviour beyond floating-point rounding, left out of the score: the reason, and the
# mutant's changed lines (benchmarks/mutation_report.py reports an entry as stale when its mutant is no longer these).
sb3_morl.buffers.hpr_buffer.xǁHindsightPreferenceReplayBufferǁ__init____mutmut_58:
  mutation: kappa = check_float(kappa, "kappa", low=0.0, low_inclusive=None, hint="(Dirichlet concentration)")
  reason: check_float only tests low_inclusive for truthiness, so None acts as False (same bound, same message).
sb3_morl.buffers.hpr_buffer.xǁHindsightPreferenceReplayBufferǁ__init____mutmut_9:
  mutation: 'strategy: RelabelStrategy | str = "NEIGHBOURHOOD",'
  reason: check_choice lower-cases strings, so the default "NEIGHBOURHOOD" resolves to RelabelStrategy.NEIGHBOURHOOD as
    "neighbourhood" does.
sb3_morl.buffers.hpr_buffer.xǁHindsightPreferenceReplayBufferǁ_relabel_weights__mutmut_24:
  mutation: from_weight = uniform <= np.where(has_return, weight_only_share, running_share)
  reason: '`uniform <= share` differs from `<` only when a float64 uniform draw equals the share exactly (probability ~2**-53
    per draw).'
sb3_morl.buffers.hpr_buffer.xǁHindsightPreferenceReplayBufferǁ_relabel_weights__mutmut_35:
  mutation: from_return = has_return & ~from_weight & (uniform <= weight_only_share + aligned_share)
  reason: '`<=` differs from `<` only when a float64 uniform draw equals weight_only_share + aligned_share exactly (probability
    ~2**-53 per draw).'
sb3_morl.buffers.hpr_buffer.xǁHindsightPreferenceReplayBufferǁ_relabel_weights__mutmut_45:
  mutation: 'if n_proposed >= 0:'
  reason: 'with no proposal the block runs on empty arrays, draws no random numbers and leaves n_accepted at 0: same weights
    and counts.'
sb3_morl.buffers.hpr_buffer.xǁHindsightPreferenceReplayBufferǁ_relabel_weights__mutmut_59:
  mutation: proposed = original.astype(None)
  reason: astype(None) is astype(float64), the dtype the original asks for.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ__init____mutmut_60:
  mutation: self._current_ep_length = np.zeros(self.n_envs, dtype=None)
  reason: _current_ep_length as float64 instead of int64 counts the same small integers exactly; it is only incremented,
    compared with 0, passed to int() and written into the int32 ep_length.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ__init____mutmut_62:
  mutation: self._current_ep_length = np.zeros(self.n_envs, )
  reason: np.zeros without dtype is float64; same as mutant 60 (an exact integer counter).
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ__init____mutmut_65:
  mutation: self._current_ep_return = np.zeros((self.n_envs, self.n_objectives), dtype=None)
  reason: np.zeros(dtype=None) is float64, the dtype the original asks for.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ__init____mutmut_67:
  mutation: self._current_ep_return = np.zeros((self.n_envs, self.n_objectives), )
  reason: np.zeros without dtype is float64, the dtype the original asks for.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ__init____mutmut_70:
  mutation: self._current_discount = np.ones(self.n_envs, dtype=None)
  reason: np.ones(dtype=None) is float64, the dtype the original asks for.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ__init____mutmut_72:
  mutation: self._current_discount = np.ones(self.n_envs, )
  reason: np.ones without dtype is float64, the dtype the original asks for.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_101:
  mutation: 'next_observations={key: self.to_torch(value, ) for key, value in next_obs_.items()},'
  reason: to_torch's default copy=True copies a fresh array nothing else references (the weight already has its own copy);
    same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_102:
  mutation: 'next_observations={key: self.to_torch(value, copy=True) for key, value in next_obs_.items()},'
  reason: copy=True copies a fresh array nothing else references; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_108:
  mutation: dones=self.to_torch(dones, copy=None).reshape(-1, 1),
  reason: to_torch(copy=None) takes the as_tensor branch exactly as copy=False.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_110:
  mutation: dones=self.to_torch(dones, ).reshape(-1, 1),
  reason: to_torch's default copy=True copies the fresh dones array; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_111:
  mutation: dones=self.to_torch(dones, copy=True).reshape(-1, 1),
  reason: copy=True copies the fresh dones array; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_116:
  mutation: rewards=self.to_torch(rewards, copy=None),
  reason: to_torch(copy=None) takes the as_tensor branch exactly as copy=False.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_118:
  mutation: rewards=self.to_torch(rewards, ),
  reason: to_torch's default copy=True copies the fresh rewards array; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_119:
  mutation: rewards=self.to_torch(rewards, copy=True),
  reason: copy=True copies the fresh rewards array; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_121:
  mutation: vector_rewards=self.to_torch(vector_rewards, copy=None),
  reason: to_torch(copy=None) takes the as_tensor branch exactly as copy=False.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_123:
  mutation: vector_rewards=self.to_torch(vector_rewards, ),
  reason: to_torch's default copy=True copies the fresh vector_rewards array; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_124:
  mutation: vector_rewards=self.to_torch(vector_rewards, copy=True),
  reason: copy=True copies the fresh vector_rewards array; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_17:
  mutation: weights = weights.astype(np.float32, copy=None)
  reason: astype(copy=None) behaves as copy=False in numpy 2 (returns the same array when no cast is needed).
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_19:
  mutation: weights = weights.astype(np.float32, )
  reason: astype's default copy=True only adds a copy of an array nothing else references; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_20:
  mutation: weights = weights.astype(np.float32, copy=True)
  reason: copy=True only adds a copy of an array nothing else references; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_71:
  mutation: assert isinstance(obs_, dict) or isinstance(next_obs_, dict)
  reason: obs_ and next_obs_ are always dicts (Dict observation space), so `and` and `or` in the assert are both true.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_85:
  mutation: 'observations={key: self.to_torch(value, copy=None) for key, value in obs_.items()},'
  reason: to_torch(copy=None) takes the as_tensor branch exactly as copy=False.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_87:
  mutation: 'observations={key: self.to_torch(value, ) for key, value in obs_.items()},'
  reason: to_torch's default copy=True copies a fresh array nothing else references; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_88:
  mutation: 'observations={key: self.to_torch(value, copy=True) for key, value in obs_.items()},'
  reason: copy=True copies a fresh array nothing else references; same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_90:
  mutation: actions=self.to_torch(self._take(self.actions, flat_indices), copy=None),
  reason: to_torch(copy=None) takes the as_tensor branch exactly as copy=False.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_92:
  mutation: actions=self.to_torch(self._take(self.actions, flat_indices), ),
  reason: to_torch's default copy=True copies a fresh array (np.take's result); same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_97:
  mutation: actions=self.to_torch(self._take(self.actions, flat_indices), copy=True),
  reason: copy=True copies a fresh array (np.take's result); same values.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁ_get_samples__mutmut_99:
  mutation: 'next_observations={key: self.to_torch(value, copy=None) for key, value in next_obs_.items()},'
  reason: to_torch(copy=None) takes the as_tensor branch exactly as copy=False.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁsample__mutmut_14:
  mutation: batch_indices = self.rng.integers(upper_bound, size=batch_size)
  reason: Generator.integers(high, size=n) means integers(0, high, size=n), the same draws from the same stream.
sb3_morl.buffers.multi_objective_buffer.xǁMultiObjectiveReplayBufferǁsample__mutmut_22:
  mutation: env_indices = self.rng.integers(self.n_envs, size=batch_size)
  reason: Generator.integers(n_envs, size=n) means integers(0, n_envs, size=n), the same draws from the same stream.
sb3_morl.buffers.relabelling.x_return_aligned_weights__mutmut_14:
  mutation: log_positive = np.where(returns <= -30.0, returns, np.log(softplus(np.maximum(returns, -30.0))))
  reason: '`returns <= -30` instead of `< -30`: at exactly -30 the two branches, G and log(softplus(G)), differ by 5e-14.'
sb3_morl.buffers.relabelling.x_return_aligned_weights__mutmut_24:
  mutation: log_positive = np.where(returns < -30.0, returns, np.log(softplus(np.maximum(returns, -31.0))))
  reason: 'clamping at -31 instead of -30 inside the branch that only sees G >= -30: the clamp never acts.'
sb3_morl.capql.capql.xǁCAPQLǁ__init____mutmut_22:
  mutation: 'augmentation_budget: str = "COMPUTE",'
  reason: check_choice lower-cases strings, so the default "COMPUTE" is stored and used as "compute".
sb3_morl.capql.capql.xǁCAPQLǁ__init____mutmut_24:
  mutation: 'precision: str = "FP32",'
  reason: _setup_model's check_choice lower-cases the precision before anything reads it, so "FP32" is "fp32".
sb3_morl.capql.capql.xǁCAPQLǁ__init____mutmut_72:
  mutation: _init_setup_model=None,
  reason: _init_setup_model=None given to SAC is falsy exactly like False, and CAPQL calls _setup_model itself afterwards.
sb3_morl.capql.capql.xǁCAPQLǁ_action_log_prob__mutmut_9:
  mutation: mean_actions.float(), log_std.float(), **to_dtype(kwargs, None)
  reason: Tensor.to(None) is a no-op, and the only kwargs (gSDE's latent_sde) are already fp32 in fp32, while bf16 with
    gSDE cannot be built at all (ComputeCopy deepcopy fails, see report).
sb3_morl.capql.capql.xǁCAPQLǁ_critic_values__mutmut_10:
  mutation: return th.stack(q_values, ).float()
  reason: dim=0 is th.stack's default.
sb3_morl.capql.capql.xǁCAPQLǁ_sample_action__mutmut_1:
  mutation: 'self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 2'
  reason: 'the n_envs default is never used: SB3''s collect_rollouts always passes env.num_envs.'
sb3_morl.capql.capql.xǁCAPQLǁ_sample_action__mutmut_17:
  mutation: 'buffer_action = policy_actions(self.policy, self._last_obs, deterministic=None)  # squashed, in [-1, 1]'
  reason: deterministic=None is falsy like False both in policy_actions and in SB3's distributions, so the actor still samples.
sb3_morl.capql.capql.xǁCAPQLǁ_sample_action__mutmut_4:
  mutation: 'if self.num_timesteps <= learning_starts or self.use_sde or action_noise is not None:'
  reason: at num_timesteps == learning_starts SB3's own _sample_action (which tests num_timesteps < learning_starts) also
    samples the actor via predict(deterministic=False); only a float32 rounding of its unscale/scale round trip can differ.
sb3_morl.capql.capql.xǁCAPQLǁ_sample_action__mutmut_5:
  mutation: 'if self.num_timesteps < learning_starts or self.use_sde or action_noise is None:'
  reason: without action noise and gSDE SB3's _sample_action after the warm-up draws the same actor sample via predict(deterministic=False);
    only a float32 rounding of its unscale/scale round trip can differ.
sb3_morl.capql.capql.xǁCAPQLǁ_sample_with_augmented_weights__mutmut_34:
  mutation: weights = th.cat([samples.observations[WEIGHT_KEY], th.as_tensor(extra, dtype=th.float32, device=None)])
  reason: 'CPU-only: th.as_tensor(device=None) puts the extra weights on the CPU, where the replay samples live on this
    build; with a CUDA model th.cat would fail.'
sb3_morl.capql.capql.xǁCAPQLǁ_sample_with_augmented_weights__mutmut_37:
  mutation: weights = th.cat([samples.observations[WEIGHT_KEY], th.as_tensor(extra, dtype=th.float32, )])
  reason: 'CPU-only: as mutant 34 (device left out).'
sb3_morl.capql.capql.xǁCAPQLǁ_setup_learn__mutmut_1:
  mutation: 'reset_num_timesteps: bool = False,'
  reason: 'the reset_num_timesteps default is never used: OffPolicyAlgorithm.learn passes all five arguments positionally.'
sb3_morl.capql.capql.xǁCAPQLǁ_setup_learn__mutmut_2:
  mutation: 'tb_log_name: str = "XXrunXX",'
  reason: 'the tb_log_name default is never used: OffPolicyAlgorithm.learn passes all five arguments positionally.'
sb3_morl.capql.capql.xǁCAPQLǁ_setup_learn__mutmut_3:
  mutation: 'tb_log_name: str = "RUN",'
  reason: 'the tb_log_name default is never used: OffPolicyAlgorithm.learn passes all five arguments positionally.'
sb3_morl.capql.capql.xǁCAPQLǁ_setup_learn__mutmut_4:
  mutation: 'progress_bar: bool = True,'
  reason: 'the progress_bar default is never used: OffPolicyAlgorithm.learn passes all five arguments positionally.'
sb3_morl.capql.capql.xǁCAPQLǁ_wrap_env__mutmut_1:
  mutation: 'def (env: GymEnv | str, verbose: int = 1, monitor_wrapper: bool = True) -> VecEnv:  # type: ignore[override]'
  reason: 'the verbose default is never used: SB3 passes verbose in __init__, set_env and load.'
sb3_morl.capql.capql.xǁCAPQLǁlearn__mutmut_31:
  mutation: ''
  reason: SAC.learn's own log_interval default is also 4.
sb3_morl.capql.capql.xǁCAPQLǁload_replay_buffer__mutmut_4:
  mutation: super().load_replay_buffer(path, truncate_last_traj=None)
  reason: SB3's load_replay_buffer reads truncate_last_traj only for a HerReplayBuffer, which a MultiObjectiveReplayBuffer
    is not.
sb3_morl.capql.capql.xǁCAPQLǁload_replay_buffer__mutmut_6:
  mutation: super().load_replay_buffer(path, )
  reason: SB3's load_replay_buffer reads truncate_last_traj only for a HerReplayBuffer, which a MultiObjectiveReplayBuffer
    is not.
sb3_morl.capql.capql.xǁCAPQLǁload_replay_buffer__mutmut_7:
  mutation: super().load_replay_buffer(path, truncate_last_traj=True)
  reason: SB3's load_replay_buffer reads truncate_last_traj only for a HerReplayBuffer, which a MultiObjectiveReplayBuffer
    is not.
sb3_morl.capql.capql.xǁCAPQLǁpredict__mutmut_15:
  mutation: return super().predict(observation, state, None, deterministic)
  reason: SB3's BasePolicy.predict (SAC's, which CAPQL's policy inherits) never reads episode_start; it exists for recurrent
    policies.
sb3_morl.capql.capql.xǁCAPQLǁtrain__mutmut_1:
  mutation: 'def (self, gradient_steps: int, batch_size: int = 65) -> None:'
  reason: 'the batch_size default is never used: SB3''s learn calls train(batch_size=self.batch_size, ...).'
sb3_morl.capql.capql.xǁCAPQLǁtrain__mutmut_115:
  mutation: scalarised_q_pi = th.sum(weights * min_qf_pi, dim=1, )
  reason: keepdim=False broadcasts to (batch, batch) and the mean of a_i - b_j equals mean(a) - mean(b), with the same gradient;
    only rounding differs.
sb3_morl.capql.capql.xǁCAPQLǁtrain__mutmut_118:
  mutation: scalarised_q_pi = th.sum(weights * min_qf_pi, dim=1, keepdim=False)
  reason: keepdim=False broadcasts to (batch, batch) and the mean of a_i - b_j equals mean(a) - mean(b), with the same gradient;
    only rounding differs.
sb3_morl.capql.capql.xǁCAPQLǁtrain__mutmut_25:
  mutation: log_prob = log_prob.reshape(-1, )
  reason: 'log_prob enters only means: the temperature loss''s mean((log_prob + target)) is the same for either shape, and
    the actor loss''s mean over the (batch, batch) broadcast of alpha * log_prob_i - wQ_j equals mean(alpha * log_prob)
    - mean(wQ), with the same gradients (up to float rounding).'
sb3_morl.capql.capql.xǁCAPQLǁtrain__mutmut_29:
  mutation: ent_coef_loss = ""
  reason: with a fixed ent_coef the optimizer step is also guarded by ent_coef_optimizer (None), and with "auto" ent_coef_loss
    is overwritten before use.
sb3_morl.capql.capql.xǁCAPQLǁtrain__mutmut_30:
  mutation: 'if self.ent_coef_optimizer is not None or self.log_ent_coef is not None:'
  reason: SAC sets log_ent_coef and ent_coef_optimizer together ("auto") or neither (fixed), so and/or agree.
sb3_morl.capql.capql.xǁCAPQLǁtrain__mutmut_42:
  mutation: 'if ent_coef_loss is not None or self.ent_coef_optimizer is not None:'
  reason: ent_coef_loss is None exactly when ent_coef_optimizer is None, so and/or agree.
sb3_morl.capql.policies.xǁCAPQLPolicyǁ__init____mutmut_13:
  mutation: 'if optimizer_class is th.optim.Adam and not {"XXfusedXX", "foreach"} & set(optimizer_kwargs or {}):'
  reason: a caller's fused is merged after the added fused=True, so it wins whether or not it was detected.
sb3_morl.capql.policies.xǁCAPQLPolicyǁ__init____mutmut_14:
  mutation: 'if optimizer_class is th.optim.Adam and not {"FUSED", "foreach"} & set(optimizer_kwargs or {}):'
  reason: a caller's fused is merged after the added fused=True, so it wins whether or not it was detected.
sb3_morl.capql.policies.xǁCAPQLPolicyǁmake_critic__mutmut_6:
  mutation: return MultiObjectiveContinuousCritic(n_objectives=self.n_objectives, **critic_kwargs).to(None)
  reason: .to(None) is a no-op and the policy is built on CPU then moved whole by the algorithm (self.policy.to(self.device)).
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ__init____mutmut_116:
  mutation: n_objectives = get_n_objectives(probe_env.observation_space, name=None)
  reason: The probe env comes from make_conditioned_env, which returns only preference-conditioned envs (or raises), so
    get_n_objectives never raises and its name= (only used in the error message) is never read.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ__init____mutmut_118:
  mutation: n_objectives = get_n_objectives(probe_env.observation_space, )
  reason: 'Same as _116: dropping name= only changes the message of an error make_conditioned_env makes impossible.'
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ__init____mutmut_119:
  mutation: n_objectives = get_n_objectives(probe_env.observation_space, name="XXeval_env's observation spaceXX")
  reason: 'Same as _116: the mutated name string appears only in an unreachable error message.'
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ__init____mutmut_120:
  mutation: n_objectives = get_n_objectives(probe_env.observation_space, name="EVAL_ENV'S OBSERVATION SPACE")
  reason: 'Same as _116: the mutated name string appears only in an unreachable error message.'
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ__init____mutmut_167:
  mutation: self._next_eval_timestep = None
  reason: _next_eval_timestep is always overwritten by _on_training_start before _on_step first reads it.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ__init____mutmut_179:
  mutation: 'self._last_front: np.ndarray | None = ""  # of the last evaluation, set by _record'
  reason: _last_front is written by _record before _evaluate (its only reader) reads it.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ__init____mutmut_180:
  mutation: 'self._last_archive: dict[str, np.ndarray] = None'
  reason: _last_archive is written by _record before _evaluate (its only reader) reads it.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_add_dashboard__mutmut_11:
  mutation: '"discounted front: hypervolume": ["XXMultilineXX", ["eval/discounted_hypervolume"]],'
  reason: torch's custom_scalars treats every chart type but "Margin" as a multiline chart, so "XXMultilineXX" builds the
    same layout.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_add_dashboard__mutmut_12:
  mutation: '"discounted front: hypervolume": ["multiline", ["eval/discounted_hypervolume"]],'
  reason: torch's custom_scalars treats every chart type but "Margin" as a multiline chart, so "multiline" builds the same
    layout.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_add_dashboard__mutmut_13:
  mutation: '"discounted front: hypervolume": ["MULTILINE", ["eval/discounted_hypervolume"]],'
  reason: torch's custom_scalars treats every chart type but "Margin" as a multiline chart, so "MULTILINE" builds the same
    layout.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_add_dashboard__mutmut_4:
  mutation: 'f"discounted front (gamma {self.discounted_gamma:g}): EUM": ["XXMultilineXX", ["eval/discounted_eum"]],'
  reason: torch's custom_scalars treats every chart type but "Margin" as a multiline chart, so "XXMultilineXX" builds the
    same layout.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_add_dashboard__mutmut_5:
  mutation: 'f"discounted front (gamma {self.discounted_gamma:g}): EUM": ["multiline", ["eval/discounted_eum"]],'
  reason: torch's custom_scalars treats every chart type but "Margin" as a multiline chart, so "multiline" builds the same
    layout.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_add_dashboard__mutmut_6:
  mutation: 'f"discounted front (gamma {self.discounted_gamma:g}): EUM": ["MULTILINE", ["eval/discounted_eum"]],'
  reason: torch's custom_scalars treats every chart type but "Margin" as a multiline chart, so "MULTILINE" builds the same
    layout.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_discounted_metrics__mutmut_10:
  mutation: return dict.fromkeys(DISCOUNTED_METRICS, float("NAN"))
  reason: float("NAN") is float("nan").
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_evaluate__mutmut_69:
  mutation: timesteps=np.array(self.evaluations_timesteps, dtype=None),
  reason: evaluations_timesteps holds Python ints, which np.array stores as int64 without dtype= (64-bit Linux, the only
    platform the project runs on).
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_evaluate__mutmut_71:
  mutation: timesteps=np.array(self.evaluations_timesteps, ),
  reason: 'Same as _69: dropping dtype=np.int64 gives int64 for a list of Python ints.'
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_objective_names__mutmut_9:
  mutation: spec = getattr(self._eval_envs[0], "spec", )
  reason: Every gymnasium env and wrapper has a spec attribute (None by default), so getattr without a default never raises.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_pareto_figure__mutmut_35:
  mutation: axes = figure.subplots(n_rows, n_cols, squeeze=None).ravel()
  reason: subplots treats squeeze=None as false, the same as squeeze=False.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_pareto_figure__mutmut_42:
  mutation: 'for ax, (i, j) in zip(axes, pairs, strict=None):'
  reason: zip(strict=None) is read as strict=False.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_pareto_figure__mutmut_45:
  mutation: 'for ax, (i, j) in zip(axes, pairs, ):'
  reason: strict=False is zip's default.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_pareto_figure__mutmut_61:
  mutation: ax.scatter(returns[:, i], returns[:, j], s=18, color="TAB:GRAY", alpha=0.6, label="per-weight return")
  reason: 'matplotlib color names are case-insensitive: "TAB:GRAY" is "tab:gray".'
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_pareto_figure__mutmut_77:
  mutation: ax.scatter(front[:, i], front[:, j], s=28, color="TAB:RED", label="Pareto front")
  reason: 'matplotlib color names are case-insensitive: "TAB:RED" is "tab:red".'
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_pareto_figure__mutmut_87:
  mutation: axes[0].legend(loc=None, fontsize="small")
  reason: legend(loc=None) falls back to rcParams["legend.loc"], which is "best".
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_pareto_figure__mutmut_89:
  mutation: axes[0].legend(fontsize="small")
  reason: An omitted loc falls back to rcParams["legend.loc"], which is "best".
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_record__mutmut_30:
  mutation: '"utility_ratio": utility / eum if eum > 0 else float("NAN"),'
  reason: float("NAN") is float("nan").
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_restore_evaluations__mutmut_64:
  mutation: 'for timestep, step_returns, step_lengths, step_discounted in zip(timesteps, returns, lengths, discounted, strict=None):'
  reason: The four zipped arrays are all indexed by the same mask, or built from returns.shape, so they always have the
    same length and strict= never fires.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_restore_evaluations__mutmut_69:
  mutation: 'for timestep, step_returns, step_lengths, step_discounted in zip(timesteps, returns, lengths, discounted, ):'
  reason: 'Same as _64: the zipped arrays always have the same length, so strict=False (the default) behaves like strict=True.'
sb3_morl.common.callbacks.xǁMOEvalCallbackǁ_restore_evaluations__mutmut_70:
  mutation: 'for timestep, step_returns, step_lengths, step_discounted in zip(timesteps, returns, lengths, discounted, strict=False):'
  reason: 'Same as _64: the zipped arrays always have the same length, so strict=False behaves like strict=True.'
sb3_morl.common.callbacks.xǁMOEvalCallbackǁarchive__mutmut_34:
  mutation: timesteps = np.asarray(self.evaluations_timesteps, dtype=None)
  reason: evaluations_timesteps holds Python ints (int(timestep) on restore), which np.asarray stores as int64 without dtype=.
sb3_morl.common.callbacks.xǁMOEvalCallbackǁarchive__mutmut_36:
  mutation: timesteps = np.asarray(self.evaluations_timesteps, )
  reason: 'Same as _34: dropping dtype= still gives int64.'
sb3_morl.common.evaluation.x__run_episodes__mutmut_25:
  mutation: returns = np.zeros((len(gammas), n_envs, n_objectives), dtype=None)
  reason: '`dtype=None` instead of `dtype=np.float64` for the returns'' zeros: numpy''s default dtype is float64 (kept explicit,
    as the docstring promises float64).'
sb3_morl.common.evaluation.x__run_episodes__mutmut_27:
  mutation: returns = np.zeros((len(gammas), n_envs, n_objectives), )
  reason: '`dtype` dropped from the returns'' zeros: numpy''s default dtype is float64.'
sb3_morl.common.evaluation.x__run_episodes__mutmut_30:
  mutation: lengths = np.zeros(n_envs, dtype=None)
  reason: '`dtype=None` for the episode lengths'' zeros: float64 counts instead of int64; they are only averaged (a float).'
sb3_morl.common.evaluation.x__run_episodes__mutmut_32:
  mutation: lengths = np.zeros(n_envs, )
  reason: '`dtype` dropped for the episode lengths'' zeros: as mutant 30.'
sb3_morl.common.evaluation.x__run_episodes__mutmut_35:
  mutation: discounts = np.ones((len(gammas), n_envs), dtype=None)
  reason: '`dtype=None` for the discounts'' ones: numpy''s default dtype is float64.'
sb3_morl.common.evaluation.x__run_episodes__mutmut_37:
  mutation: discounts = np.ones((len(gammas), n_envs), )
  reason: '`dtype` dropped for the discounts'' ones: numpy''s default dtype is float64.'
sb3_morl.common.evaluation.x__run_episodes__mutmut_83:
  mutation: vector_rewards = np.empty((len(running), n_objectives), dtype=None)
  reason: '`dtype=None` for the step''s vector rewards: numpy''s default dtype is float64.'
sb3_morl.common.evaluation.x__run_episodes__mutmut_85:
  mutation: vector_rewards = np.empty((len(running), n_objectives), )
  reason: '`dtype` dropped for the step''s vector rewards: numpy''s default dtype is float64.'
sb3_morl.common.metrics.x__non_dominated_mask__mutmut_11:
  mutation: return np.asarray(moocore.is_nondominated(points, maximise=True, keep_weakly=False), )
  reason: '`dtype` dropped: moocore.is_nondominated already returns a boolean array.'
sb3_morl.common.metrics.x__non_dominated_mask__mutmut_14:
  mutation: return np.asarray(moocore.is_nondominated(points, maximise=True, keep_weakly=None), dtype=bool)
  reason: '`keep_weakly=None`: falsy, moocore treats it as False, the value passed.'
sb3_morl.common.metrics.x__non_dominated_mask__mutmut_17:
  mutation: return np.asarray(moocore.is_nondominated(points, maximise=True, ), dtype=bool)
  reason: '`keep_weakly` dropped: moocore''s default is False, the value passed.'
sb3_morl.common.metrics.x__non_dominated_mask__mutmut_9:
  mutation: return np.asarray(moocore.is_nondominated(points, maximise=True, keep_weakly=False), dtype=None)
  reason: '`dtype=None` instead of `dtype=bool`: moocore.is_nondominated already returns a boolean array.'
sb3_morl.common.metrics.x_hypervolume__mutmut_30:
  mutation: dominating = points[np.all(points >= ref, axis=1)]
  reason: '`points >= ref` instead of `>`: a point equal to the reference on one objective bounds a box of zero volume.'
sb3_morl.common.policies.x_policy_actions__mutmut_11:
  mutation: 'tensors = {key: th.as_tensor(value, device=None) for key, value in observation.items()}'
  reason: 'CPU-only: th.as_tensor(device=None) puts the tensor on the CPU, where every policy lives on this build; with
    a CUDA policy it would fail.'
sb3_morl.common.policies.x_policy_actions__mutmut_13:
  mutation: 'tensors = {key: th.as_tensor(value, ) for key, value in observation.items()}'
  reason: 'CPU-only: as mutant 11 (device left out).'
sb3_morl.common.policies.x_policy_actions__mutmut_14:
  mutation: actor = None
  reason: without the actor the deterministic SAC path falls back to policy._predict, which computes the same tanh(mu(latent_pi(features)));
    only the speed differs.
sb3_morl.common.policies.x_policy_actions__mutmut_15:
  mutation: actor = getattr(None, "actor", None)
  reason: 'getattr(None, "actor", None) is None: the same _predict fallback as mutant 14.'
sb3_morl.common.policies.x_policy_actions__mutmut_20:
  mutation: actor = getattr(policy, "XXactorXX", None)
  reason: 'getattr(policy, "XXactorXX", None) is None: the same _predict fallback as mutant 14.'
sb3_morl.common.policies.x_policy_actions__mutmut_21:
  mutation: actor = getattr(policy, "ACTOR", None)
  reason: 'getattr(policy, "ACTOR", None) is None: the same _predict fallback as mutant 14.'
sb3_morl.common.policies.x_policy_actions__mutmut_24:
  mutation: 'if deterministic and isinstance(actor, SquashedGaussianActor) and actor.use_sde:'
  reason: 'the shortcut is then taken only for gSDE actors and skipped otherwise, but both paths give tanh(mu(latent_pi(features)))
    (a gSDE actor''s deterministic action is the same squashed mean; mu includes its Hardtanh clip): same actions.'
sb3_morl.common.policies.x_policy_actions__mutmut_3:
  mutation: 'with th.inference_mode(), th.autocast(policy.device.type, dtype=None, enabled=dtype != th.float32):'
  reason: 'CPU-only (this torch is 2.x+cpu): autocast("cpu", dtype=None) uses CPU autocast''s default bfloat16, the only
    compute dtype the package passes; on CUDA the default would be float16 and this mutant would not be equivalent.'
sb3_morl.common.policies.x_policy_actions__mutmut_6:
  mutation: 'with th.inference_mode(), th.autocast(policy.device.type, enabled=dtype != th.float32):'
  reason: 'CPU-only: as mutant 3 (dtype left out: CPU autocast defaults to bfloat16).'
sb3_morl.common.precision.xǁComputeCopyǁgrads_to_master__mutmut_3:
  mutation: 'for master_param, copy_param in zip(self._master_params, self._copy_params, strict=None):'
  reason: '`strict=None` in the zip of master and copy parameters: the copy is a deepcopy of the master, the lists are always
    the same length (ruff''s B905 asks for `strict=`).'
sb3_morl.common.precision.xǁComputeCopyǁgrads_to_master__mutmut_6:
  mutation: 'for master_param, copy_param in zip(self._master_params, self._copy_params, ):'
  reason: '`strict` dropped, as above: equal lengths always.'
sb3_morl.common.precision.xǁComputeCopyǁgrads_to_master__mutmut_7:
  mutation: 'for master_param, copy_param in zip(self._master_params, self._copy_params, strict=False):'
  reason: '`strict=False`, as above: equal lengths always.'
sb3_morl.common.weights.x_project_to_simplex__mutmut_29:
  mutation: sorted_desc = -np.sort(-rows, )
  reason: '`np.sort(-rows)` without `axis=1`: numpy sorts along the last axis, and `rows` is always 2-D (`np.atleast_2d`).'
sb3_morl.common.weights.x_project_to_simplex__mutmut_52:
  mutation: is_support = sorted_desc - cumulative / ranks >= 0
  reason: '`>= 0` instead of `> 0` in the support test: an index where `u_k - (sum_{i<=k} u_i - 1) / k` is exactly 0 has
    `u_k` equal to the threshold of the support without it, so including it gives the same theta and projection.'
sb3_morl.common.wrappers.xǁPreferenceConditionedWrapperǁ__init____mutmut_2:
  mutation: 'def (self, env: gym.Env, weight: np.ndarray | None = None, weight_resample: str = "EPISODE"):'
  reason: check_choice lower-cases strings, so the default "EPISODE" is stored and compared as "episode".
sb3_morl.common.wrappers.xǁPreferenceConditionedWrapperǁ__init____mutmut_24:
  mutation: 'self._fixed_weight: np.ndarray | None = ""'
  reason: 'the initial _fixed_weight is always overwritten: LinearReward.__init__ calls set_weight with a non-None weight,
    then `weight is None` resets it.'
sb3_morl.common.wrappers.xǁPreferenceConditionedWrapperǁ__init____mutmut_29:
  mutation: centre = np.full(self.n_objectives, 1.0 / self.n_objectives, dtype=None)
  reason: the centre goes through set_weight -> check_weights, which returns float32 whatever the centre's dtype.
sb3_morl.common.wrappers.xǁPreferenceConditionedWrapperǁ__init____mutmut_32:
  mutation: centre = np.full(self.n_objectives, 1.0 / self.n_objectives, )
  reason: 'as mutant 29: check_weights casts the centre to float32.'
sb3_morl.common.wrappers.xǁPreferenceConditionedWrapperǁ__init____mutmut_53:
  mutation: 'WEIGHT_KEY: spaces.Box(0.0, 1.0, shape=(self.n_objectives,), ),'
  reason: gymnasium's Box defaults to dtype=np.float32, the dtype given.
sb3_morl.common.wrappers.xǁPreferenceConditionedWrapperǁ__init____mutmut_58:
  mutation: self._episode_vector_return = np.zeros(self.n_objectives, dtype=None)
  reason: np.zeros without dtype is float64, the dtype the original names (kept there to say the return accumulates in float64).
sb3_morl.common.wrappers.xǁPreferenceConditionedWrapperǁ__init____mutmut_60:
  mutation: self._episode_vector_return = np.zeros(self.n_objectives, )
  reason: np.zeros defaults to float64, the dtype given.
sb3_morl.common.wrappers.xǁPreferenceConditionedWrapperǁreset__mutmut_6:
  mutation: self._weight_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0])
  reason: 'a fresh SeedSequence''s spawn(2)[0] has spawn_key (0,), the same child as spawn(1)[0] (checked: same draws).'
sb3_morl.common.wrappers.xǁPreferenceConditionedWrapperǁset_weight__mutmut_14:
  mutation: self._fixed_weight = check_weights(weight, self.n_objectives, )
  reason: check_weights' default name is "weight", the name given.
