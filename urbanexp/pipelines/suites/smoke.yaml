# The smallest end-to-end run: a short PPO training, then ppo-gnn and astar on seeded episodes.
name: smoke
description: Walking skeleton with tiny budgets, trained on the randomized sampler and evaluated on town-grid (a minute or two on 2 cores).
seed: 0
workers: 2
envs_per_worker: 1
scenario:
  name: town-grid
  params:
    duration: 50.0
jobs:
  - name: train-ppo-gnn
    kind: train
    agent: {name: ppo-gnn, params: {epochs: 2}}
    scenario: {randomize: {enabled: true}}  # training episodes come from the randomized sampler
    total_steps: 256
    rollout_steps: 64
  - name: eval-ppo-gnn
    kind: evaluate
    policy_from: train-ppo-gnn
    scenario: {traffic_density: 1.0}  # training draws its traffic; evaluation fixes it
    episodes: 2
  - name: eval-astar
    kind: evaluate
    agent: {name: astar}
    scenario: {traffic_density: 1.0}
    episodes: 2
