# paper-lite: the paper suite's graph (every agent over three training seeds, the demonstrations, every grid,
# condition and held-out town, the Eq. 12 adaptation, the ablations over three seeds) at a budget one day of a
# 64-CPU Ray cluster runs (by its plan, with training jobs placed concurrently): 5 M env steps per online
# training job (a tenth of the paper's 50 M), 500
# demonstrations, and a fifth of paper's episodes (100 per method on the main comparison, 10 per grid cell).
# `urbanexp run-suite paper-lite --plan --cluster-cpus 64` prints what it costs; paper.yaml says where the
# protocol follows the paper and where it differs.
name: paper-lite
description: The paper suite's graph (six agents, three seeds each, demonstrations, grids, conditions, held-out towns, adaptation, ablations) at 5 M env steps per online job and a fifth of its episodes - about a day on a 64-CPU Ray cluster.
seed: 0
workers: 8
envs_per_worker: 4
scenario:
  name: town-grid
  params:
    duration: 80.0
jobs:
  - name: demos-astar
    kind: demos
    agent: {name: astar}
    episodes: 500
  - &train
    name: train-ppo-gnn-seed0
    kind: train
    agent: {name: ppo-gnn}
    scenario: {randomize: {enabled: true}}
    total_steps: 5000000
    rollout_steps: 256
    seed: 0
    validation: {towns: [town-grid-4x4, mixed-town], every: 500000, episodes: 20, patience: 5, min_delta: 0.01}
  - {<<: *train, name: train-ppo-gnn-seed1, seed: 1}
  - {<<: *train, name: train-ppo-gnn-seed2, seed: 2}
  - {<<: *train, name: train-hrl-seed0, agent: {name: hrl}}
  - {<<: *train, name: train-hrl-seed1, agent: {name: hrl}, seed: 1}
  - {<<: *train, name: train-hrl-seed2, agent: {name: hrl}, seed: 2}
  - {<<: *train, name: train-sota-drl-seed0, agent: {name: sota-drl}}
  - {<<: *train, name: train-sota-drl-seed1, agent: {name: sota-drl}, seed: 1}
  - {<<: *train, name: train-sota-drl-seed2, agent: {name: sota-drl}, seed: 2}
  - &clone
    name: train-bc-seed0
    kind: train
    agent: {name: bc, params: {max_epochs: 30, patience: 5}}
    demos_from: demos-astar
    seed: 0
  - {<<: *clone, name: train-bc-seed1, seed: 1}
  - {<<: *clone, name: train-bc-seed2, seed: 2}
  - {<<: *clone, name: train-resnet-sl-seed0, agent: {name: resnet-sl, params: {max_epochs: 30, patience: 5}}}
  - {<<: *clone, name: train-resnet-sl-seed1, agent: {name: resnet-sl, params: {max_epochs: 30, patience: 5}}, seed: 1}
  - {<<: *clone, name: train-resnet-sl-seed2, agent: {name: resnet-sl, params: {max_epochs: 30, patience: 5}}, seed: 2}
  # Figures 3 and 4(a, c): 100 shared episodes per method (and per training seed); a collision does not end the
  # episode.
  - &compare
    name: main
    kind: evaluate
    policy_from: &policies
      [train-ppo-gnn-seed0, train-ppo-gnn-seed1, train-ppo-gnn-seed2, train-hrl-seed0, train-hrl-seed1,
       train-hrl-seed2, train-sota-drl-seed0, train-sota-drl-seed1, train-sota-drl-seed2, train-bc-seed0,
       train-bc-seed1, train-bc-seed2, train-resnet-sl-seed0, train-resnet-sl-seed1, train-resnet-sl-seed2]
    agents: [{name: astar}, {name: random}]
    scenario: {collision_ends_episode: false, traffic_density: 3.0}
    episodes: 100
  - {<<: *compare, name: hazards, scenario: {}, grid: {hazard: [lead_brake, cut_in]}, episodes: 50}
  # Figure 7(a): 2 weather kinds x 8 severities x 8 noise levels.
  - {<<: *compare, name: weather-noise, scenario: {}, grid: {weather: [rain, fog], severity: 0..7, noise_level: 0..7}, episodes: 10}
  # Figures 4(b) and 7(b): 10 x 10 obstacle and traffic levels.
  - {<<: *compare, name: density, scenario: {}, grid: {obstacle_level: 0..9, traffic_level: 0..9}, episodes: 10}
  # Figure 7(c).
  - {<<: *compare, name: conditions, scenario: {}, grid: {condition: [sunny, rain, fog, night]}, episodes: 25}
  # Figure 5(a, b): 25 episodes on each of four held-out towns, 100 per method.
  - name: transfer
    kind: transfer
    policy_from: *policies
    agents: [{name: astar}, {name: random}]
    towns: [roundabout-town, bridge, skewed-crossing, five-way]
    episodes: 25
  # Eq. 12: each ppo-gnn seed taken to each held-out town, fine-tuned from prioritized replay once its success
  # drops; success before and after on 25 seeded episodes.
  - &adapt
    name: adapt-ppo-gnn-seed0
    kind: adapt
    policy_from: train-ppo-gnn-seed0
    towns: [roundabout-town, bridge, skewed-crossing, five-way]
    episodes: 25
  - {<<: *adapt, name: adapt-ppo-gnn-seed1, policy_from: train-ppo-gnn-seed1}
  - {<<: *adapt, name: adapt-ppo-gnn-seed2, policy_from: train-ppo-gnn-seed2}
  # Figure 6: every ablation of ppo-gnn over three training seeds, 100 episodes each.
  - name: ablation
    kind: ablation
    base: train-ppo-gnn-seed0
    seeds: [0, 1, 2]
    episodes: 100
