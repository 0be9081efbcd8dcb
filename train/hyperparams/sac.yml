# SAC hyperparameters, keyed by env id (rl-baselines3-zoo layout).
# Keys starting with "_" hold anchors only. Merge shared defaults with `<<: *name`.
# Read with yaml.safe_load: no value is eval-ed (see magbots/training/config.py).
# env_kwargs.coil_limit_mT: the paper profile's peak (the same field limit as the baseline);
# the other env_kwargs as in ppo.yml (see its comments).

_defaults: &defaults
  policy: MlpPolicy
  n_envs: 1
  vec_env: auto
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu

_crawler: &crawler
  <<: *defaults
  # Gait guard (training only): random fields flip the crawler end over end, which gains
  # ground but is not crawling; the paper profile keeps the pitch within -3..34 deg.
  max_pitch_deg: 60.0
  n_timesteps: 30000

_swimmer: &swimmer
  <<: *defaults
  n_timesteps: 60000

magbots/Crawler-v0:
  <<: *crawler
  env_kwargs: {coil_limit_mT: 28.0, cycle_period_s: 0.2}

magbots/DualCrawler-v0:
  <<: *crawler
  env_kwargs: {coil_limit_mT: 30.0}

magbots/FrogSwimmer-v0:
  <<: *swimmer
  env_kwargs: {coil_limit_mT: 190.0, field_slew_mT_per_s: 10000.0, preset: balanced}

magbots/FrogSwimmerControl-v0:
  <<: *swimmer
  env_kwargs: {coil_limit_mT: 190.0, field_slew_mT_per_s: 10000.0, preset: balanced}
