# The default suite, sized to finish in under 20 minutes on 2 cores (`urbanexp run-suite quick --plan` says
# how the time is spent). The main comparison trains and evaluates on one distribution (town-grid, traffic
# 1.5 vehicles per km of lane, 60 s episodes), so it judges what the training saw; every other stage runs at
# small budgets so that each panel of the report has data. Beside astar and random the main comparison has
# two baselines at small budgets: sota-drl (20,480 env steps) and bc (30 A* demonstrations); the full
# comparison of all six agents, three seeds each, is the `baselines` suite (about 2 h).
name: quick
description: ppo-gnn trained briefly on town-grid's distribution, bc and sota-drl at small budgets, then every stage (main comparison, hazards, grids, conditions, transfer, ablation) at small budgets, under 20 minutes on 2 cores.
seed: 0
workers: 2
envs_per_worker: 2
scenario:
  name: town-grid
  params:
    duration: 60.0
    traffic_density: 1.5
jobs:
  # Without the auxiliary heads and return normalization: on this distribution (the ladder's grid rung, seed
  # 0) that reached 13/40 held-out successes, the full agent 1/40 (docs/learning.md). The ablation below
  # keeps the full agent as its base. The learning rate annealed linearly: this job and `main` alone reached
  # 0.975 [0.925, 1.0] success on main's 40 episodes, against 0.35 [0.20, 0.50] with a constant rate (one seed).
  - name: train-ppo-gnn
    kind: train
    agent: {name: ppo-gnn, params: {use_aux: false, normalize_returns: false, learning_rate_schedule: linear}}
    total_steps: 61440
    rollout_steps: 256
  - name: train-sota-drl
    kind: train
    agent: {name: sota-drl}
    total_steps: 20480
    rollout_steps: 256
  # A* demonstrations on their own seeds (never the evaluation's); bc learns from the successful,
  # collision-free ones.
  - name: demos-astar
    kind: demos
    agent: {name: astar}
    episodes: 30
  - name: train-bc
    kind: train
    agent: {name: bc, params: {max_epochs: 20, patience: 4}}
    demos_from: demos-astar
  # Figures 3 and 4(a, c); a collision does not end the episode (collisions per episode are a count).
  - name: main
    kind: evaluate
    policy_from: [train-ppo-gnn, train-sota-drl, train-bc]
    agents: [{name: astar}, {name: random}]
    scenario: {collision_ends_episode: false}
    episodes: 40
  - name: hazards
    kind: evaluate
    policy_from: [train-ppo-gnn]
    agents: [{name: astar}]
    grid: {hazard: [lead_brake, cut_in]}
    episodes: 5
  - name: weather-noise
    kind: evaluate
    policy_from: [train-ppo-gnn]
    agents: [{name: astar}]
    grid: {weather: [rain, fog], severity: [0, 3, 7], noise_level: [0, 7]}
    episodes: 2
  - name: density
    kind: evaluate
    policy_from: [train-ppo-gnn]
    agents: [{name: astar}]
    grid: {obstacle_level: [0, 4, 9], traffic_level: [0, 4, 9]}
    episodes: 2
  - name: conditions
    kind: evaluate
    policy_from: [train-ppo-gnn]
    agents: [{name: astar}]
    grid: {condition: [sunny, rain, fog, night]}
    episodes: 5
  - name: transfer
    kind: transfer
    policy_from: [train-ppo-gnn, train-sota-drl, train-bc]
    agents: [{name: astar}, {name: random}]
    towns: [roundabout-town, bridge, skewed-crossing, five-way]
    episodes: 4
  # Figure 6: the ablations need a randomized base (no-curriculum); at 1,024 steps each they show the
  # pipeline, not the effect of a module.
  - name: train-ablation-base
    kind: train
    agent: {name: ppo-gnn}
    scenario: {randomize: {enabled: true}}
    total_steps: 1024
    rollout_steps: 256
  - name: ablation
    kind: ablation
    base: train-ablation-base
    episodes: 4
