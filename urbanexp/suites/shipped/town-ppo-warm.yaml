# town-ppo with a warm start: the same three training seeds, budget and settings as town-ppo, each
# first fitted to 120 A* demonstrations on town-grid's distribution (their own episode seeds, never the
# evaluation's; the 83 successful, collision-free ones clone the actor, all 120 fit the critic), then
# trained online by PPO for 102,400 env steps; each seed, astar and random are then judged on the
# same 100 seeded town-grid episodes as in town-ppo, seed 0 and astar also on the held-out 4x4 grid.
# A benchmark, not a test (docs/learning.md, "A warm start from A* demonstrations"): run end to end on
# 2026-12-17, the seeds reached 0.83, 0.85 and 0.80 (from scratch 0.86, 0.57, 0.81), astar 0.71, random 0.
# It took 5,428 s on 2 cores, 30 minutes of it beside a CI run; about 70 minutes alone that day (the
# demonstrations 170 s, each seed 92-127 s of warm start and about 1,100 s in all, the evaluations 660 s).
name: town-ppo-warm
description: ppo-gnn warm-started from 120 A* demonstrations, then trained on town-grid's distribution with three training seeds (102,400 steps each, the learning rate annealed linearly), then each seed, astar and random on town-ppo's 100 seeded town-grid episodes (about 70 minutes on 2 cores).
seed: 0
workers: 2
envs_per_worker: 2
scenario:
  name: town-grid
  params:
    duration: 60.0
    traffic_density: 1.5
jobs:
  - {name: demos-astar, kind: demos, agent: {name: astar}, episodes: 120, seed: 7}
  - {name: train-ppo-gnn-seed0, kind: train, agent: {name: ppo-gnn, params: {use_aux: false, normalize_returns: false, learning_rate_schedule: linear}}, total_steps: 102400, rollout_steps: 256, seed: 0, demos_from: demos-astar}
  - {name: train-ppo-gnn-seed1, kind: train, agent: {name: ppo-gnn, params: {use_aux: false, normalize_returns: false, learning_rate_schedule: linear}}, total_steps: 102400, rollout_steps: 256, seed: 1, demos_from: demos-astar}
  - {name: train-ppo-gnn-seed2, kind: train, agent: {name: ppo-gnn, params: {use_aux: false, normalize_returns: false, learning_rate_schedule: linear}}, total_steps: 102400, rollout_steps: 256, seed: 2, demos_from: demos-astar}
  - {name: eval-ppo-gnn-seed0, kind: evaluate, policy_from: train-ppo-gnn-seed0, episodes: 100}
  - {name: eval-ppo-gnn-seed1, kind: evaluate, policy_from: train-ppo-gnn-seed1, episodes: 100}
  - {name: eval-ppo-gnn-seed2, kind: evaluate, policy_from: train-ppo-gnn-seed2, episodes: 100}
  - {name: eval-astar, kind: evaluate, agent: {name: astar}, episodes: 100}
  - {name: eval-random, kind: evaluate, agent: {name: random}, episodes: 100}
  - {name: eval-ppo-gnn-seed0-grid4x4, kind: evaluate, policy_from: train-ppo-gnn-seed0, episodes: 50,
     scenario: {town: {rows: 4, cols: 4}, duration: 120.0}}
  - {name: eval-astar-grid4x4, kind: evaluate, agent: {name: astar}, episodes: 50,
     scenario: {town: {rows: 4, cols: 4}, duration: 120.0}}
