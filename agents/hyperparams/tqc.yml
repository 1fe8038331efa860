# TQC (sb3-contrib) on HRMAvoid (rl-zoo3 format); HER on the goal env. compute_reward reads the goal-free
# terms and the previous achieved goal from info, so HER needs copy_info_dict=True; agents.her's
# LeanHerReplayBuffer keeps only those of each info, so that copying them is cheap.
HRMAvoid-v0: &tqc-defaults
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  tau: 0.02
  train_freq: 8
  gradient_steps: 8
  policy_kwargs: "dict(net_arch=[256, 256], n_critics=2)"
  env_kwargs:
    n_links: 6
    link_length: 0.1
    link_width: 0.02
  monitor_kwargs: "dict(info_keywords=('is_success', 'contacts'))"
  callback: agents.callbacks.ContactRateCallback

# gamma 0.95 (rl-baselines3-zoo's for FetchReach and PandaReach): with 0.99 TQC + HER stayed near 0
# after 30,000 steps on the random scenes, with 0.95 it passes TQC alone (docs/results/her/runs.json).
# The goal env does not end an episode on success (a relabelled goal must not inherit the end of
# the stored one); evaluate by episode with --eval-env-kwargs terminate_on_success:True.
HRMAvoidGoal-v0:
  <<: *tqc-defaults
  policy: 'MultiInputPolicy'
  gamma: 0.95
  replay_buffer_class: "__import__('agents.her').her.LeanHerReplayBuffer"
  replay_buffer_kwargs: "dict(goal_selection_strategy='future', n_sampled_goal=4, copy_info_dict=True)"
