# PPO hyperparameters, keyed by env id (rl-baselines3-zoo layout).
# Keys starting with "_" hold anchors only. Merge shared defaults with `<<: *name`.
# Read with yaml.safe_load: no value is eval-ed (see magbots/training/config.py).
# Actions are rescaled to [-1, 1] (units of the coil limit) by magbots.training.
# env_kwargs.coil_limit_mT is set to the paper profile's peak: the policy may use no
# more field than the hand-made profile it is compared with ("at the same field limit").
# Swimmers: preset "balanced" (the scenes' default is "accurate", 12 segments per cell:
# ~10x the cost per step, too slow to train on 2 cores; the baseline is then measured on
# "balanced" as well, i.e. `magbots swim frog-swimmer --cycles 7 --preset balanced`).
# Swimmers: field_slew_mT_per_s = 10000 lets the coils follow the paper's stroke (it ramps
# 190 mT in 21 ms, 9000 mT/s; the env's default 2000 mT/s would not).

# =========================================================================================
# THE CRAWL-KEEPING OPTION: the one place to edit when branch dyn12 is merged.
# The crawl-keeping variant (`--variant crawl` of train/train.py and train/optimize_baseline.py,
# the "+crawl" rows of the re-run) takes its env kwargs from here; `optimizer.max_com_height_mm`
# is the optimized profile's version of the same check (candidates whose centre of mass rises
# higher are rejected; the paper gait's centre of mass reaches 7.2 / 7.8 mm).
_crawl_keeping: &crawl_keeping
  # The crawler envs' crawl-keeping option (magbots/gym/crawler.py, docs/dynamics.md): an episode
  # ends once the body's lowest point is 2 mm above the floor. The paper profile's own gait
  # lifts its lowest point at most 0.011 mm (crawler, 28 mT) / 0.019 mm (dual, 30 mT) over 3 s
  # at balanced (measured with the env's info['flight_height_mm']); the former PPO gait bounded 19 mm.
  # A termination alone pays a policy to end the episode: at 23470fc PPO learned to lunge and
  # leave the floor (dual crawler: 131 mm/s for 0.1 s, then terminated; crawler: ended at
  # 3.1 of 5 s). healthy_reward (per step, as Gymnasium's Hopper) makes leaving forfeit the
  # steps not run: 0.5 = the progress reward of 0.5 body lengths/s, about the paper's best
  # crawl (0.56 BL/s); over the discount horizon 1/(1 - gamma) = 100 steps that is 50,
  # against ~17 for that lunge (sum of progress 1.7 BL/s over 10 steps).
  env_kwargs: {max_flight_height_mm: 2.0, healthy_reward: 0.5}
  # The optimized profile gets the env's own flight check (its lowest point, 2 mm): the
  # centre-of-mass check alone (10 mm) passed 3.8-4.8 Hz gaits that leave the floor (b82c32d).
  optimizer: {max_com_height_mm: 10.0, max_flight_height_mm: 2.0}
# =========================================================================================

_defaults: &defaults
  policy: MlpPolicy
  n_envs: 4
  vec_env: auto
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  learning_rate: 3.0e-4
  n_steps: 512          # x 4 envs = 2048 steps per update
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -0.5
    ortho_init: true

_crawler: &crawler
  <<: *defaults
  # Gait guard (training only): random fields flip the crawler end over end, which gains
  # ground but is not crawling; the paper profile keeps the pitch within -3..34 deg.
  max_pitch_deg: 60.0
  n_timesteps: 100000
  # Gentler exploration (std 0.22 of the coil limit): with the default 0.6 the unit-noise
  # field flips the body within ~20 steps and the guard ends nearly every episode.
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -1.5
    ortho_init: true

_swimmer: &swimmer
  <<: *defaults
  # The reported swimmer policy: these 180k steps (37 mm/s, below the paper's 40), then
  # `--init-from` that run with `--timesteps 80000` (57 mm/s); see train/README.md.
  n_timesteps: 180000

magbots/Crawler-v0:
  <<: *crawler
  # cycle_period_s: the observation's phase clock at 5 Hz, the frequency the optimized
  # baseline prefers (train/optimize_baseline.py); physics and baseline are unaffected.
  env_kwargs: {coil_limit_mT: 28.0, cycle_period_s: 0.2}
  variants: {crawl: *crawl_keeping}

magbots/DualCrawler-v0:
  <<: *crawler
  # 30 mT: the paper's switching field (SPEC 2.4). forward_direction (+1: reward +x, -1: -x)
  # is not observed, so each direction is its own run (`--env-kwargs forward_direction=-1`);
  # its paper profile is the cycle's sign that crawls that way (evaluate.switching_choice).
  env_kwargs: {coil_limit_mT: 30.0}
  variants: {crawl: *crawl_keeping}

magbots/FrogSwimmer-v0:
  <<: *swimmer
  env_kwargs: {coil_limit_mT: 190.0, field_slew_mT_per_s: 10000.0, preset: balanced}

magbots/FrogSwimmerControl-v0:
  <<: *swimmer
  env_kwargs: {coil_limit_mT: 190.0, field_slew_mT_per_s: 10000.0, preset: balanced}
