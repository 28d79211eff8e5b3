# TD3 hyper-parameters, rl-baselines3-zoo style: keyed by Gymnasium id, then by profile name.
# Read by auvlab.rl.config (TrainConfig.profile); fields are auvlab.rl.config.TD3Hyperparams.
# Counts are per learner (one TD3 per AUV with independent learners).
#
# paper: the authors' demo values (FACTS.md, RL section): actor 3 x 128 (the paper's
#   "three-layer MLP"), twin critics 2 x 128, lr 1e-3, gamma 0.97, tau 0.001, batch 64,
#   buffer 20 000, policy delay 2, target noise 0.1, learning starts 1280, one update per
#   environment step. The demo had no exploration noise (a bug: a deterministic actor then
#   only explores through its initial weights). We add Gaussian noise sigma = 0.1 on the
#   [-1, 1] action, the value of the TD3 paper (Fujimoto et al. 2018, Sec. 6.1: N(0, 0.1) on a
#   unit action range) and of SB3's zoo: on Eq. (6) it is +-3 deg of pitch reference,
#   +-1.5 deg/s of yaw rate and +-76 rpm per 1 s step: small next to the reference ranges,
#   so it explores around the actor's choice without saturating the references.
# fast: sized for a 2-core CPU: the same networks and discount, a shorter warm-up, bigger
#   steps (tau 0.005, SB3's default, lr 1e-3), a larger buffer and 0.5 updates per step
#   (SB3 TD3 does ~230 updates/s on one thread, FACTS.md, so the update ratio sets the
#   wall time), and sigma 0.2 for broader early exploration on short budgets.

.paper: &paper
  learning_rate: 1.0e-3
  gamma: 0.97
  tau: 0.001
  batch_size: 64
  buffer_size: 20000
  learning_starts: 1280
  policy_delay: 2
  target_policy_noise: 0.1
  target_noise_clip: 0.5
  action_noise_sigma: 0.1
  updates_per_step: 1.0
  net_arch: [128, 128, 128]
  critic_arch: [128, 128]

.fast: &fast
  <<: *paper
  tau: 0.005
  buffer_size: 100000
  learning_starts: 1000
  action_noise_sigma: 0.2
  updates_per_step: 0.5

# demo: fast plus learning from a scripted warm-up (TrainConfig.warmup = "scripted", what the
#   shipped policies use). Plain TD3 from uniform warm-up did not learn data collection in a
#   30 min budget (best eval SSN 1.4); seeded with 16 000 steps of scripted-guidance
#   demonstrations (auvlab.rl.scripted, ~8 s of simulation) it still lost a cloned policy
#   within ten actor updates (the critics extrapolate off the narrow demonstration data), so:
#   3000 behaviour-cloning steps of the actor and 3000 critic-only updates at learning_starts
#   (Learners.pretrain), then TD3 with the TD3+BC actor regulariser (Fujimoto & Gu 2021)
#   bc_alpha = 0.5 (their 2.5 lost the cloned policy here; a smaller alpha keeps the actor
#   nearer the replay data).
.demo: &demo
  <<: *fast
  learning_starts: 16000
  bc_steps: 3000
  critic_pretrain_steps: 3000
  bc_alpha: 0.5

auvlab/DataCollection-v0:
  paper: *paper
  fast: *fast
  demo: *demo

auvlab/TargetTracking-v0:
  paper: *paper
  fast: *fast
  demo: *demo

# Small Gymnasium control tasks the tests and benchmarks use to check the learner itself.
Pendulum-v1:
  paper: *paper
  fast:
    <<: *paper
    gamma: 0.98
    tau: 0.005
    buffer_size: 50000
    learning_starts: 500
    batch_size: 128
    updates_per_step: 1.0
    net_arch: [64, 64]
    critic_arch: [64, 64]

default:
  paper: *paper
  fast: *fast
  demo: *demo
