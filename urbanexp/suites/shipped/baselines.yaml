# The paper's comparison: ppo-gnn and its five baselines (astar, bc, resnet-sl, hrl, sota-drl) with random as
# the floor, all under one protocol (1,881 s measured on 2 cores; `urbanexp run-suite baselines --plan`).
# - Training distribution = judging distribution: town-grid with traffic (1.5 vehicles per km of lane, 60 s
#   episodes). The online agents (ppo-gnn, hrl, sota-drl) train 61,440 env steps each, seed 0; bc and
#   resnet-sl learn from 100 A* demonstrations (their own seeds, never the evaluation's), keeping the
#   successful, collision-free ones.
# - main: every agent on the same 100 seeded town-grid episodes.
# - transfer: every agent on four held-out towns, 10 episodes each (the towns' own layouts; never trained on).
# - adapt-ppo-gnn: the trained ppo-gnn taken to the held-out roundabout town and fine-tuned there from a
#   prioritized replay buffer (Eq. 12), success before and after on 40 seeded episodes.
# resnet-sl is shrunk (width 16, one block per stage) so that it trains in minutes on 2 cores; its default is
# ResNet-18's size. ppo-gnn runs without the auxiliary heads and return normalization, as in quick and
# town-ppo (docs/learning.md). bench/baselines.py runs this suite and prints its table.
name: baselines
description: ppo-gnn and the five baselines (astar, bc, resnet-sl, hrl, sota-drl) plus random on the same 100 seeded town-grid episodes and four held-out towns, and ppo-gnn adapted to a held-out town (about 30 minutes on 2 cores).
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
    episodes: 100
  - name: train-bc
    kind: train
    agent: {name: bc, params: {max_epochs: 30, patience: 5}}
    demos_from: demos-astar
  - name: train-resnet-sl
    kind: train
    agent: {name: resnet-sl, params: {width: 16, blocks: [1, 1, 1, 1], max_epochs: 12, patience: 3}}
    demos_from: demos-astar
  - name: train-ppo-gnn
    kind: train
    agent: {name: ppo-gnn, params: {use_aux: false, normalize_returns: false}}
    total_steps: 61440
    rollout_steps: 256
  - name: train-hrl
    kind: train
    agent: {name: hrl}
    total_steps: 61440
    rollout_steps: 256
  - name: train-sota-drl
    kind: train
    agent: {name: sota-drl}
    total_steps: 61440
    rollout_steps: 256
  - name: main
    kind: evaluate
    policy_from: [train-ppo-gnn, train-hrl, train-sota-drl, train-bc, train-resnet-sl]
    agents: [{name: astar}, {name: random}]
    episodes: 100
  - name: transfer
    kind: transfer
    policy_from: [train-ppo-gnn, train-hrl, train-sota-drl, train-bc, train-resnet-sl]
    agents: [{name: astar}, {name: random}]
    towns: [roundabout-town, bridge, skewed-crossing, five-way]
    episodes: 10
  - name: adapt-ppo-gnn
    kind: adapt
    policy_from: train-ppo-gnn
    towns: [roundabout-town]
    episodes: 40
