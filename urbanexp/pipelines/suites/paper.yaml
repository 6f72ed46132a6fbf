# The paper's protocol (Experimental Evaluation): 500 evaluation episodes per method, full grids (8 weather
# severities x 8 noise levels per weather kind; 10 x 10 obstacle and traffic levels), four environment
# conditions, the held-out towns, and the five ablations over three training seeds. Training runs until
# early stopping on held-out validation towns (town-grid-4x4, mixed-town; the transfer towns stay unseen),
# with a budget of 2 million env steps per job. Far beyond 2 cores: `urbanexp run-suite paper --plan`
# prints the job graph and what it costs; run it on a Ray cluster (--address).
#
# Baselines from other work are optional: hrl and sota-drl train here as soon as they are registered (until
# then their jobs are left out and listed in the suite run's missing_jobs.json). bc and resnet-sl learn from
# demonstrations; add their `demos` and train jobs here when those job kinds land, and name them in
# `policy_from` of the evaluation jobs below.
name: paper
description: The paper's protocol - 500 episodes per method, full weather x noise and density grids, conditions, held-out towns, five ablations over three training seeds; for a Ray cluster.
seed: 0
workers: 8
envs_per_worker: 4
scenario:
  name: town-grid
  params:
    duration: 80.0
optional_agents: [hrl, sota-drl, bc, resnet-sl]
jobs:
  - &train
    name: train-ppo-gnn-seed0
    kind: train
    agent: {name: ppo-gnn}
    scenario: {randomize: {enabled: true}}
    total_steps: 2000000
    rollout_steps: 256
    seed: 0
    validation: {towns: [town-grid-4x4, mixed-town], every: 50000, episodes: 20, patience: 5, min_delta: 0.01}
  - {<<: *train, name: train-ppo-gnn-seed1, seed: 1}
  - {<<: *train, name: train-ppo-gnn-seed2, seed: 2}
  - {<<: *train, name: train-hrl, agent: {name: hrl}}
  - {<<: *train, name: train-sota-drl, agent: {name: sota-drl}}
  # Figures 3 and 4(a, c): 500 shared episodes per method; a collision does not end the episode.
  - &compare
    name: main
    kind: evaluate
    policy_from: [train-ppo-gnn-seed0, train-ppo-gnn-seed1, train-ppo-gnn-seed2, train-hrl, train-sota-drl]
    agents: [{name: astar}, {name: random}]
    scenario: {collision_ends_episode: false, traffic_density: 3.0}
    episodes: 500
  - {<<: *compare, name: hazards, scenario: {}, grid: {hazard: [lead_brake, cut_in]}, episodes: 250}
  # Figure 7(a): 2 weather kinds x 8 severities x 8 noise levels.
  - {<<: *compare, name: weather-noise, scenario: {}, grid: {weather: [rain, fog], severity: 0..7, noise_level: 0..7}, episodes: 50}
  # Figures 4(b) and 7(b): 10 x 10 obstacle and traffic levels.
  - {<<: *compare, name: density, scenario: {}, grid: {obstacle_level: 0..9, traffic_level: 0..9}, episodes: 50}
  # Figure 7(c).
  - {<<: *compare, name: conditions, scenario: {}, grid: {condition: [sunny, rain, fog, night]}, episodes: 125}
  # Figure 5(a, b): 125 episodes on each of four held-out towns, 500 per method.
  - name: transfer
    kind: transfer
    policy_from: [train-ppo-gnn-seed0, train-ppo-gnn-seed1, train-ppo-gnn-seed2, train-hrl, train-sota-drl]
    agents: [{name: astar}, {name: random}]
    towns: [roundabout-town, bridge, skewed-crossing, five-way]
    episodes: 125
  # Figure 6: every ablation of ppo-gnn over three training seeds, 500 episodes each.
  - name: ablation
    kind: ablation
    base: train-ppo-gnn-seed0
    seeds: [0, 1, 2]
    episodes: 500
