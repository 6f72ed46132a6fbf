# ppo-gnn's learning result on the town it is judged on, with three training seeds (about 50 minutes on
# 2 cores: 3,032 s measured on 2026-12-17, on a machine that ran this job at 110-135 steps/s): each seed
# trains 102,400 env steps on town-grid's distribution (traffic 1.5 vehicles per km of lane, 60 s episodes)
# with the learning rate annealed linearly to zero, and is evaluated on the same 100 seeded episodes as
# astar and random; seed 0 and astar also on 50 episodes of the held-out 4x4 grid (a larger town training
# never saw). A benchmark, not a test. With a constant learning rate the three seeds reached 0.26, 0.27 and
# 0.89 (two failing by leaving the route); annealed, 0.86, 0.57 and 0.81; with the right of way observed and
# judged (2026-12-22, 4,472 s on a shared AMD EPYC), 0.73, 0.00 and 0.77, seed 1 stuck where the policy
# leaves the route (docs/learning.md); with every layer initialised orthogonally and the first action std 1.0
# (2026-12-24, docs/learning.md "Seed 1's plateau"), 0.71, 0.74 and 0.73, no seed on that plateau.
# ppo-gnn without the auxiliary heads and return normalization, as in quick (docs/learning.md), with
# `orthogonal_init` and `init_log_std: 0.0` (quick keeps torch's initialisation and std 0.61: not measured there).
# town-ppo-warm runs the same seeds warm-started from A* demonstrations (0.83, 0.85, 0.80).
name: town-ppo
description: ppo-gnn trained on town-grid's distribution with three training seeds (102,400 steps each, the learning rate annealed linearly), then each seed, astar and random on the same 100 seeded town-grid episodes (about 50 minutes on 2 cores).
seed: 0
workers: 2
envs_per_worker: 2
scenario:
  name: town-grid
  params:
    duration: 60.0
    traffic_density: 1.5
jobs:
  - {name: train-ppo-gnn-seed0, kind: train, agent: {name: ppo-gnn, params: {use_aux: false, normalize_returns: false, learning_rate_schedule: linear, orthogonal_init: true, init_log_std: 0.0}}, total_steps: 102400, rollout_steps: 256, seed: 0}
  - {name: train-ppo-gnn-seed1, kind: train, agent: {name: ppo-gnn, params: {use_aux: false, normalize_returns: false, learning_rate_schedule: linear, orthogonal_init: true, init_log_std: 0.0}}, total_steps: 102400, rollout_steps: 256, seed: 1}
  - {name: train-ppo-gnn-seed2, kind: train, agent: {name: ppo-gnn, params: {use_aux: false, normalize_returns: false, learning_rate_schedule: linear, orthogonal_init: true, init_log_std: 0.0}}, total_steps: 102400, rollout_steps: 256, seed: 2}
  - {name: eval-ppo-gnn-seed0, kind: evaluate, policy_from: train-ppo-gnn-seed0, episodes: 100}
  - {name: eval-ppo-gnn-seed1, kind: evaluate, policy_from: train-ppo-gnn-seed1, episodes: 100}
  - {name: eval-ppo-gnn-seed2, kind: evaluate, policy_from: train-ppo-gnn-seed2, episodes: 100}
  - {name: eval-astar, kind: evaluate, agent: {name: astar}, episodes: 100}
  - {name: eval-random, kind: evaluate, agent: {name: random}, episodes: 100}
  # Held out: the 4x4 grid (the town-grid-4x4 scenario's layout and time limit), never trained on.
  - {name: eval-ppo-gnn-seed0-grid4x4, kind: evaluate, policy_from: train-ppo-gnn-seed0, episodes: 50,
     scenario: {town: {rows: 4, cols: 4}, duration: 120.0}}
  - {name: eval-astar-grid4x4, kind: evaluate, agent: {name: astar}, episodes: 50,
     scenario: {town: {rows: 4, cols: 4}, duration: 120.0}}
