# TQC + HER on plain reaching (rl-zoo3 format): HRMAvoidGoal-v0 with no circle, Fetch's and
# panda-gym's sparse reward (-1 a step until the end effector is within 5 cm of the goal, 0 after)
# and 50-step episodes (panda-gym's), with the end effector of the servo targets in the observation
# (observe_command: the arm lags its commands, so that is where it is going). Train with
#   python -m agents.train --algo tqc --env HRMAvoidGoal-v0 -conf agents/hyperparams/reach/tqc.yml
# gamma 0.95 is rl-baselines3-zoo's for FetchReach and PandaReach; with the benchmark's 150 steps
# or gamma 0.99 HER learns far slower here (the runs are in docs/agents.md).
HRMAvoidGoal-v0:
  n_timesteps: 30000
  policy: 'MultiInputPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.95
  tau: 0.02
  train_freq: 8
  gradient_steps: 8
  policy_kwargs: "dict(net_arch=[256, 256], n_critics=2)"
  replay_buffer_class: "__import__('agents.her').her.LeanHerReplayBuffer"
  replay_buffer_kwargs: "dict(goal_selection_strategy='future', n_sampled_goal=4, copy_info_dict=True)"
  env_kwargs:
    n_links: 6
    link_length: 0.1
    link_width: 0.02
    n_obstacles: 0
    reward_type: 'sparse'
    w_time: 1.0
    w_success: 0.0
    success_threshold: 0.05
    max_episode_steps: 50
    observe_command: True
  monitor_kwargs: "dict(info_keywords=('is_success', 'contacts'))"
  callback: agents.callbacks.ContactRateCallback
