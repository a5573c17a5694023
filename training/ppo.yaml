# PPO hyperparameters and environment settings, keyed by manoeuvre.
# "default" applies to every manoeuvre; a manoeuvre's entries override it
# key by key (one level deep: env, ppo, policy, run).
default:
  env:                      # keyword arguments of gym.make("Ollie-v0", ...)
    action_mode: pd
    feedforward: true
    reference_state_init: true
    early_termination: true
    init_noise: 0.75        # m/s horizontal push of the rider at reset (std)
    obs_noise: 0.0
    # the PD loop's hinge damping [N m s/rad], held over each 10 ms control
    # step: at the environment's default 30 the zero action loses every
    # pushed episode of the midpoint references, rigid or compliant; at 10
    # it lands most of them
    # (docs/training.md, "Retrained on the compliant references")
    gains: {hinge_kd: 10.0}
  eval_env:                 # overrides of env for evaluation: from the first node
    reference_state_init: false
  ppo:                      # stable_baselines3.PPO arguments
    learning_rate: 3.0e-4
    n_steps: 512            # per environment
    batch_size: 256
    n_epochs: 10
    gamma: 0.95
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
  policy:                   # policy_kwargs
    net_arch: [128, 128]
    log_std_init: -1.5
  run:
    n_envs: 4               # SubprocVecEnv workers
    timesteps: 2000000
    eval_freq: 50000        # total env steps between evaluations
    eval_episodes: 100      # enough to tell 80 % from 90 % (binomial s.e. 3-4 %)
    checkpoint_freq: 100000 # total env steps between checkpoints
    norm_reward: true
SO: {}
RO: {}
OD: {}
OU: {}
# variants (python -m training.train_ppo --manoeuvre SO --variant riders):
# merged over default and the manoeuvre's section
SO-riders:                  # one policy for riders of 55-95 kg
  env:
    reference: training/references/so_riders   # SO solved for 55, 60, ... 95 kg
    param_bounds: {rider_mass: [55.0, 95.0]}   # the observation's rider-mass feature
    landing_bonus: 10.0       # without it: 32-58 % success over 600k steps
OD-landing-bonus:           # a bonus for ending landed, on the board, upright
  env: {landing_bonus: 10.0}
SO-landing-bonus:
  env: {landing_bonus: 10.0}
OU-landing-bonus:
  env: {landing_bonus: 10.0}
SO-no-feedforward:          # DeepMimic's setting: PD targets only
  env: {feedforward: false}
RO-no-feedforward:
  env: {feedforward: false}
SO-no-feedforward-decay:    # PD targets only; larger rollouts, the learning rate falling to 0
  env: {feedforward: false}
  ppo: {learning_rate: {linear: [3.0e-4, 0.0]}, n_steps: 1024, batch_size: 512}
SO-no-feedforward-reach:    # PD targets only, +-1 spanning the effort bounds (pd_range: effort)
  env: {feedforward: false, pd_range: effort}
  policy: {log_std_init: -2.5}
SO-no-feedforward-reach-bonus:  # the same, with the landing bonus (the shipped so_noff)
  env: {feedforward: false, pd_range: effort, landing_bonus: 10.0}
  policy: {log_std_init: -2.5}
RO-no-feedforward-reach-bonus:
  env: {feedforward: false, pd_range: effort, landing_bonus: 10.0}
  policy: {log_std_init: -2.5}
SO-no-feedforward-bonus:    # PD targets only, with the landing bonus (0 % to 700k steps)
  env: {feedforward: false, landing_bonus: 10.0}

