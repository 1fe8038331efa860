!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 256
  - - buffer_size
    - 300000
  - - callback
    - agents.callbacks.ContactRateCallback
  - - env_kwargs
    - link_length: 0.1
      link_width: 0.02
      max_episode_steps: 50
      n_links: 6
      n_obstacles: 0
      observe_command: true
      reward_type: sparse
      success_threshold: 0.05
      w_success: 0.0
      w_time: 1.0
  - - gamma
    - 0.95
  - - gradient_steps
    - 8
  - - learning_rate
    - 0.001
  - - learning_starts
    - 1000
  - - monitor_kwargs
    - dict(info_keywords=('is_success', 'contacts'))
  - - n_timesteps
    - 30000
  - - policy
    - MultiInputPolicy
  - - policy_kwargs
    - dict(net_arch=[256, 256], n_critics=2)
  - - replay_buffer_class
    - __import__('agents.her').her.LeanHerReplayBuffer
  - - replay_buffer_kwargs
    - dict(goal_selection_strategy='future', n_sampled_goal=4, copy_info_dict=True)
  - - tau
    - 0.02
  - - train_freq
    - 8
