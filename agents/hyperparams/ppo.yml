# PPO on HRMAvoid (rl-zoo3 format). Arm sizes go in env_kwargs, here or on the command line:
#   python -m agents.train --algo ppo --env-kwargs n_links:12 link_length:0.05 link_width:0.012
HRMAvoid-v0: &ppo-defaults
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  # 1e-4 from `python -m agents.sweep --grid learning_rate=3e-4,1e-4 target_kl=None,0.03 -n 1000000`:
  # success 0.50 against 0.10 at 3e-4 after 1M steps (50 evaluation episodes).
  learning_rate: !!float 1e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_kwargs:
    n_links: 6
    link_length: 0.1
    link_width: 0.02
  monitor_kwargs: "dict(info_keywords=('is_success', 'contacts'))"
  callback: agents.callbacks.ContactRateCallback

HRMAvoidGoal-v0:
  <<: *ppo-defaults
  policy: 'MultiInputPolicy'
  env_kwargs:
    n_links: 6
    link_length: 0.1
    link_width: 0.02
    terminate_on_success: true
