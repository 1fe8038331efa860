!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 256
  - - buffer_size
    - 300000
  - - callback
    - - agents.callbacks.ContactRateCallback
      - agents.callbacks.SuccessThresholdSchedule:
          end: 0.02
          start: 0.05
          steps: 120000
  - - env_kwargs
    - observe_approach: true
  - - gamma
    - 0.99
  - - gradient_steps
    - 4
  - - learning_rate
    - 0.001
  - - learning_starts
    - 1000
  - - monitor_kwargs
    - dict(info_keywords=('is_success', 'contacts'))
  - - n_timesteps
    - 300000.0
  - - policy
    - MlpPolicy
  - - policy_kwargs
    - dict(net_arch=[256, 256], n_critics=2)
  - - tau
    - 0.02
  - - train_freq
    - 8
