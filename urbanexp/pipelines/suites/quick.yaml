# The default suite, sized to finish in under 20 minutes on 2 cores. Training and evaluation share one
# distribution (town-grid, traffic 1.5 vehicles per km of lane, 60 s episodes), so the evaluation judges
# what the training saw; the randomized sampler over the training towns is exercised by `smoke`.
name: quick
description: ppo-gnn trained briefly on town-grid's distribution, then ppo-gnn, astar and random on the same 40 seeded town-grid episodes.
seed: 0
workers: 2
envs_per_worker: 2
scenario:
  name: town-grid
  params:
    duration: 60.0
    traffic_density: 1.5
jobs:
  - name: train-ppo-gnn
    kind: train
    agent: {name: ppo-gnn}
    total_steps: 61440
    rollout_steps: 256
  - name: eval-ppo-gnn
    kind: evaluate
    policy_from: train-ppo-gnn
    episodes: 40
  - name: eval-astar
    kind: evaluate
    agent: {name: astar}
    episodes: 40
  - name: eval-random
    kind: evaluate
    agent: {name: random}
    episodes: 40
