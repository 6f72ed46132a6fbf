# Every stage at tiny budgets, so that the whole report is produced in a few minutes on 2 cores: the
# end-to-end test of suites and report. Numbers from it mean nothing; that it runs, resumes and fills every
# panel does. Baselines that other work adds (hrl, sota-drl) are optional: while they are not registered,
# their jobs are left out with a line saying so and are listed in the suite run's missing_jobs.json.
name: smoke
description: Every stage (train with early stopping, evaluate, grids, conditions, transfer, ablation) at tiny budgets, a few minutes on 2 cores.
seed: 0
workers: 1  # one rollout actor of 2 envs per train job: two train jobs fit on 2 CPUs at once
envs_per_worker: 2
scenario:
  name: town-grid
  params:
    duration: 10.0
optional_agents: [hrl, sota-drl, bc, resnet-sl]
jobs:
  - name: train-ppo-gnn
    kind: train
    agent: {name: ppo-gnn, params: {epochs: 2}}
    scenario: {randomize: {enabled: true}}  # training episodes come from the randomized sampler
    total_steps: 256
    rollout_steps: 64
    validation: {towns: [town-grid-4x4, mixed-town], every: 128, episodes: 1, patience: 2, scenario: {duration: 10.0}}
  - {name: train-hrl, kind: train, agent: {name: hrl}, total_steps: 256, rollout_steps: 64}
  - {name: train-sota-drl, kind: train, agent: {name: sota-drl}, total_steps: 256, rollout_steps: 64}
  # Figures 3 and 4(a, c): the main comparison; a collision does not end the episode, so collisions are a count.
  - name: main
    kind: evaluate
    policy_from: [train-ppo-gnn, train-hrl, train-sota-drl]
    agents: [{name: astar}, {name: random}]
    scenario: {collision_ends_episode: false}
    episodes: 3
  # Figure 4(c), emergency handling: a scripted hazard in every episode.
  - name: hazards
    kind: evaluate
    policy_from: [train-ppo-gnn]
    agents: [{name: astar}]
    grid: {hazard: [lead_brake, cut_in]}
    episodes: 1
  # Figure 7(a): weather severity x sensor noise, per weather kind.
  - name: weather-noise
    kind: evaluate
    policy_from: [train-ppo-gnn]
    agents: [{name: astar}]
    grid: {weather: [rain, fog], severity: [0, 7], noise_level: [0, 7]}
    episodes: 1
  # Figures 4(b) and 7(b): obstacle x traffic density levels.
  - name: density
    kind: evaluate
    policy_from: [train-ppo-gnn]
    agents: [{name: astar}]
    grid: {obstacle_level: [0, 9], traffic_level: [0, 9]}
    episodes: 1
  # Figure 7(c): environment conditions.
  - name: conditions
    kind: evaluate
    policy_from: [train-ppo-gnn]
    agents: [{name: astar}]
    grid: {condition: [sunny, rain, fog, night]}
    episodes: 2
  # Figure 5(a, b): held-out towns.
  - name: transfer
    kind: transfer
    policy_from: [train-ppo-gnn, train-hrl, train-sota-drl]
    agents: [{name: astar}]
    towns: [roundabout-town, bridge, skewed-crossing, five-way]
    episodes: 1
  # Figure 6: the ablations of train-ppo-gnn, each trained with its budget and evaluated.
  - name: ablation
    kind: ablation
    base: train-ppo-gnn
    episodes: 2
