# The paper's comparison: ppo-gnn and its five baselines (astar, bc, resnet-sl, hrl, sota-drl) with random as
# the floor, all under one protocol, every learning agent over three training seeds (one seed is a draw:
# quick's ppo-gnn has gone from 0.975 to 0.20 with nothing a user would call a change). About 2 h on
# 2 cores by `urbanexp run-suite baselines --plan` (the whole suite not yet measured; its one-seed version
# took 1,881 s).
# - Training distribution = judging distribution: town-grid with traffic (1.5 vehicles per km of lane, 60 s
#   episodes). The online agents (ppo-gnn, hrl, sota-drl) train 61,440 env steps each, seeds 0, 1 and 2; bc
#   and resnet-sl learn from one set of 100 A* demonstrations (their own seeds, never the evaluation's),
#   driven with execution noise 0.3 and labelled with A*'s clean action (DART), keeping the successful,
#   collision-free ones; their seeds draw the initial weights, the minibatches and the training/validation
#   split of those demonstrations. sota-drl anneals its learning rate linearly, as ppo-gnn does (its sweep in
#   docs/agents.md: 0.42 [0.33, 0.51] over three seeds against 0.31 [0.26, 0.37] at a constant rate); hrl
#   keeps its constant rate (0.79 [0.73, 0.85], annealed 0.77 [0.71, 0.82]). bc trains 30 epochs and keeps
#   the last weights: the best setting of the sweep in docs/agents.md (0.65 [0.56, 0.72] over three seeds
#   against astar's 0.71 on 2026-12-22);
#   resnet-sl trains 12 epochs and keeps the last weights (0.55 [0.39, 0.73] on them; 0.22 on clean ones).
# - main: every agent and seed on the same 100 seeded town-grid episodes; the report pools an agent's seeds
#   with an interval over seeds and episodes, and the claims table says on how many seeds a verdict holds.
# - transfer: every agent's seed-0 policy on four held-out towns, 10 episodes each (the towns' own layouts;
#   never trained on): one seed, to keep the suite near two hours on 2 cores; paper-lite transfers all three.
# - adapt-ppo-gnn: the trained ppo-gnn (seed 0) taken to the held-out roundabout town and fine-tuned there
#   from a prioritized replay buffer (Eq. 12), success before and after on 40 seeded episodes.
# resnet-sl is shrunk (width 16, one block per stage) so that it trains in minutes on 2 cores; its default is
# ResNet-18's size. ppo-gnn runs without the auxiliary heads and return normalization and with the learning
# rate annealed linearly, as in quick and town-ppo (docs/learning.md; until 2026-12-22 this suite kept the
# constant rate): its seeds train exactly as quick's train-ppo-gnn at suite seeds 0, 1 and 2 (0.975, 0.07 and
# 1.00 on quick's main). bench/baselines.py runs this suite and prints its table.
name: baselines
description: ppo-gnn and the five baselines (astar, bc, resnet-sl, hrl, sota-drl) plus random on the same 100 seeded town-grid episodes and four held-out towns, and ppo-gnn adapted to a held-out town every learning agent over three training seeds (about 2 h on 2 cores).
seed: 0
workers: 2
envs_per_worker: 2
scenario:
  name: town-grid
  params:
    duration: 60.0
    traffic_density: 1.5
jobs:
  - {name: demos-astar, kind: demos, agent: {name: astar, params: {execution_noise: 0.3}}, episodes: 100}
  - &bc {name: train-bc-seed0, kind: train, agent: {name: bc, params: {max_epochs: 30, patience: 30, keep: last}}, demos_from: demos-astar, seed: 0}
  - {<<: *bc, name: train-bc-seed1, seed: 1}
  - {<<: *bc, name: train-bc-seed2, seed: 2}
  - &resnet
    name: train-resnet-sl-seed0
    kind: train
    agent: {name: resnet-sl, params: {width: 16, blocks: [1, 1, 1, 1], max_epochs: 12, patience: 12, keep: last}}
    demos_from: demos-astar
    seed: 0
  - {<<: *resnet, name: train-resnet-sl-seed1, seed: 1}
  - {<<: *resnet, name: train-resnet-sl-seed2, seed: 2}
  - &online
    name: train-ppo-gnn-seed0
    kind: train
    agent: {name: ppo-gnn, params: {use_aux: false, normalize_returns: false, learning_rate_schedule: linear}}
    total_steps: 61440
    rollout_steps: 256
    seed: 0
  - {<<: *online, name: train-ppo-gnn-seed1, seed: 1}
  - {<<: *online, name: train-ppo-gnn-seed2, seed: 2}
  - {<<: *online, name: train-hrl-seed0, agent: {name: hrl}}
  - {<<: *online, name: train-hrl-seed1, agent: {name: hrl}, seed: 1}
  - {<<: *online, name: train-hrl-seed2, agent: {name: hrl}, seed: 2}
  - &sota {<<: *online, name: train-sota-drl-seed0, agent: {name: sota-drl, params: {learning_rate_schedule: linear}}}
  - {<<: *sota, name: train-sota-drl-seed1, seed: 1}
  - {<<: *sota, name: train-sota-drl-seed2, seed: 2}
  - name: main
    kind: evaluate
    policy_from: [train-ppo-gnn-seed0, train-ppo-gnn-seed1, train-ppo-gnn-seed2, train-hrl-seed0, train-hrl-seed1,
                  train-hrl-seed2, train-sota-drl-seed0, train-sota-drl-seed1, train-sota-drl-seed2, train-bc-seed0,
                  train-bc-seed1, train-bc-seed2, train-resnet-sl-seed0, train-resnet-sl-seed1, train-resnet-sl-seed2]
    agents: [{name: astar}, {name: random}]
    episodes: 100
  - name: transfer
    kind: transfer
    policy_from: [train-ppo-gnn-seed0, train-hrl-seed0, train-sota-drl-seed0, train-bc-seed0, train-resnet-sl-seed0]
    agents: [{name: astar}, {name: random}]
    towns: [roundabout-town, bridge, skewed-crossing, five-way]
    episodes: 10
  - name: adapt-ppo-gnn
    kind: adapt
    policy_from: train-ppo-gnn-seed0
    towns: [roundabout-town]
    episodes: 40
