!!python/object/apply:collections.OrderedDict
- - - algo
    - tqc
  - - conf_file
    - agents/hyperparams/reach/tqc.yml
  - - device
    - cpu
  - - env
    - HRMAvoidGoal-v0
  - - env_kwargs
    - null
  - - eval_env_kwargs
    - link_length: 0.1
      link_width: 0.02
      max_episode_steps: 50
      n_links: 6
      n_obstacles: 0
      observe_command: true
      reward_type: sparse
      success_threshold: 0.05
      terminate_on_success: true
      w_success: 0.0
      w_time: 1.0
  - - eval_episodes
    - 50
  - - eval_freq
    - 5000
  - - gym_packages
    - - hrm_gym
  - - hyperparams
    - null
  - - log_folder
    - logs/her-reach
  - - log_interval
    - -1
  - - max_total_trials
    - null
  - - n_eval_envs
    - 1
  - - n_evaluations
    - null
  - - n_jobs
    - 1
  - - n_startup_trials
    - 10
  - - n_timesteps
    - -1
  - - n_trials
    - 500
  - - no_optim_plots
    - false
  - - num_threads
    - 1
  - - optimization_log_path
    - null
  - - optimize_hyperparameters
    - false
  - - progress
    - true
  - - pruner
    - median
  - - sampler
    - tpe
  - - save_freq
    - -1
  - - save_replay_buffer
    - false
  - - seed
    - 1
  - - storage
    - null
  - - study_name
    - null
  - - tensorboard_log
    - ''
  - - track
    - false
  - - trained_agent
    - ''
  - - trial_id
    - null
  - - truncate_last_trajectory
    - true
  - - uuid
    - false
  - - vec_env
    - dummy
  - - verbose
    - 1
  - - wandb_entity
    - null
  - - wandb_group
    - null
  - - wandb_project_name
    - sb3
  - - wandb_tags
    - []
