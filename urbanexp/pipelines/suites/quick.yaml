# The default suite: the smoke suite's shape with budgets sized to finish in under 20 minutes on 2 cores.
name: quick
description: PPO CNN+GNN trained briefly on the randomized sampler over the training towns, then ppo-gnn and astar on 40 seeded town-grid episodes each.
seed: 0
workers: 2
envs_per_worker: 2
scenario:
  name: town-grid
  params:
    duration: 60.0
jobs:
  - name: train-ppo-gnn
    kind: train
    agent: {name: ppo-gnn}
    scenario: {randomize: {enabled: true}}  # training episodes come from the randomized sampler
    total_steps: 40960
    rollout_steps: 128
  - name: eval-ppo-gnn
    kind: evaluate
    policy_from: train-ppo-gnn
    scenario: {traffic_density: 1.5}  # training draws its traffic; evaluation fixes it
    episodes: 40
  - name: eval-astar
    kind: evaluate
    agent: {name: astar}
    scenario: {traffic_density: 1.5}
    episodes: 40
