# The imitation baselines beside the expert they copy, on town-grid with traffic (1.5 vehicles per km of lane,
# 60 s episodes): A* demonstrations (their own seeds, never the evaluation's), bc and resnet-sl trained on the
# successful, collision-free ones, then every agent on the same 40 seeded episodes. resnet-sl is shrunk
# (width 16, one block per stage) so that it trains in minutes on 2 cores; its default is ResNet-18's size.
# The online baselines (ppo-gnn, hrl, sota-drl) join this suite from their own branches.
name: baselines
description: A* demonstrations on town-grid, bc and resnet-sl trained on them, then astar, bc, resnet-sl and random on the same 40 seeded episodes.
seed: 0
workers: 2
envs_per_worker: 2
scenario:
  name: town-grid
  params:
    duration: 60.0
    traffic_density: 1.5
jobs:
  - name: demos-astar
    kind: demos
    agent: {name: astar}
    episodes: 60
  - name: train-bc
    kind: train
    agent: {name: bc, params: {max_epochs: 30, patience: 5}}
    demos_from: demos-astar
  - name: train-resnet-sl
    kind: train
    agent: {name: resnet-sl, params: {width: 16, blocks: [1, 1, 1, 1], max_epochs: 12, patience: 3}}
    demos_from: demos-astar
  - name: eval-astar
    kind: evaluate
    agent: {name: astar}
    episodes: 40
  - name: eval-bc
    kind: evaluate
    policy_from: train-bc
    episodes: 40
  - name: eval-resnet-sl
    kind: evaluate
    policy_from: train-resnet-sl
    episodes: 40
  - name: eval-random
    kind: evaluate
    agent: {name: random}
    episodes: 40
