env:
  action_mode: pd
  feedforward: true
  reference_state_init: true
  early_termination: true
  init_noise: 0.75
  obs_noise: 0.0
  gains:
    hinge_kd: 10.0
  landing_bonus: 10.0
eval_env:
  reference_state_init: false
ppo:
  learning_rate: 0.0003
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
policy:
  net_arch:
  - 128
  - 128
  log_std_init: -1.5
run:
  n_envs: 2
  timesteps: 1000000
  eval_freq: 50000
  eval_episodes: 100
  checkpoint_freq: 100000
  norm_reward: true
  seed: 0
manoeuvre: OU
variant: landing-bonus
