# The paper's protocol (Experimental Evaluation) with every agent it compares: ppo-gnn and its five baselines
# (astar, bc, resnet-sl, hrl, sota-drl), each learning agent over three training seeds; 500 evaluation episodes
# per method; the full grids (8 weather severities x 8 noise levels per weather kind; 10 x 10 obstacle and
# traffic levels); four environment conditions; the held-out towns; the Eq. 12 adaptation of each ppo-gnn seed
# to each held-out town; the five ablations over three training seeds. For a Ray cluster: `urbanexp run-suite
# paper --plan --cluster-cpus N` prints the job graph and what it costs; `paper-lite` is the same graph at a
# budget one day of a 64-CPU cluster runs.
#
# Where it follows the paper: up to 50 M env steps per online training job (ppo-gnn, hrl, sota-drl), stopped
# early on held-out validation towns (town-grid-4x4, mixed-town; the transfer towns stay unseen);
# 8,192-transition updates (8 workers x 4 envs x 256 steps); 500 episodes per method; the grids and conditions
# of Figs. 4-7.
# Where it differs, and why:
# - The paper does not say how bc and resnet-sl were trained or on what; here they clone 2,000 A* episodes
#   (demos-astar, their own episode seeds, never the evaluation's), keeping the successful, collision-free ones,
#   up to 30 epochs with early stopping on held-out demonstrations. astar is the expert because it is the only
#   one of the paper's agents that drives without training.
# - The training distribution is randomized over the training towns, traffic, weather and noise (the paper's
#   "diverse scenarios"), and the main comparison runs on town-grid with 3 vehicles per km of lane.
# - hrl and sota-drl are this project's readings of "hierarchical RL" and "SOTA DRL" (docs/agents.md).
name: paper
description: The paper's protocol - ppo-gnn, hrl, sota-drl, bc and resnet-sl over three training seeds each and astar, 500 episodes per method, full weather x noise and density grids, conditions, held-out towns, Eq. 12 adaptation, five ablations over three seeds; up to 50 M env steps per online job; for a Ray cluster.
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
    episodes: 2000
  - &train
    name: train-ppo-gnn-seed0
    kind: train
    agent: {name: ppo-gnn}
    scenario: {randomize: {enabled: true}}
    total_steps: 50000000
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
  # Figures 3 and 4(a, c): 500 shared episodes per method (and per training seed); a collision does not end the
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
    policy_from: *policies
    agents: [{name: astar}, {name: random}]
    towns: [roundabout-town, bridge, skewed-crossing, five-way]
    episodes: 125
  # Eq. 12: each ppo-gnn seed taken to each held-out town, fine-tuned from prioritized replay once its success
  # drops; success before and after on 125 seeded episodes.
  - &adapt
    name: adapt-ppo-gnn-seed0
    kind: adapt
    policy_from: train-ppo-gnn-seed0
    towns: [roundabout-town, bridge, skewed-crossing, five-way]
    episodes: 125
  - {<<: *adapt, name: adapt-ppo-gnn-seed1, policy_from: train-ppo-gnn-seed1}
  - {<<: *adapt, name: adapt-ppo-gnn-seed2, policy_from: train-ppo-gnn-seed2}
  # Figure 6: every ablation of ppo-gnn over three training seeds, 500 episodes each.
  - name: ablation
    kind: ablation
    base: train-ppo-gnn-seed0
    seeds: [0, 1, 2]
    episodes: 500
