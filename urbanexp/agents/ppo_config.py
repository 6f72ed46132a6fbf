"""ppo-gnn's configuration: every PPO, network and ablation setting, with what was measured for its default."""

from __future__ import annotations

from dataclasses import dataclass

from urbanexp.platform.config import require

LEARNING_RATE_SCHEDULES = ("constant", "linear")


@dataclass(frozen=True)
class PPOConfig:
    learning_rate: float = 3e-4
    learning_rate_schedule: str = "constant"
    """"constant", or "linear": from ``learning_rate`` down to zero over the training job's budget (CleanRL's
    default annealing; the training loop tells the agent its budget through ``Agent.plan_training``, and a
    caller of ``learn`` that never does gets the constant rate). Fine-tuning (adapt) uses the constant rate.
    Measured in town-ppo (three seeds of 102,400 steps on town-grid with traffic, 100 episodes each): constant
    0.26, 0.27 and 0.89, linear 0.86, 0.57 and 0.81, with off-route ends down from 106 of 300 to 3
    (docs/learning.md); quick's job (one seed) 0.35 constant, 0.975 linear. town-ppo and quick train with
    "linear"; the default stays constant until the other suites are measured with it."""
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    epochs: int = 10
    """Passes over each rollout. Measured on the ladder's empty town-grid rung at 20k steps: 10 epochs of 64
    reached 5/20 held-out successes at 135 steps/s, 4 epochs of 256 (rollouts of 256) 0/20 at 212 steps/s;
    the learner takes about 4 ms per sample at 10 x 64 (5.5 with the auxiliary heads) and 1.5 at 4 x 256. On
    town-grid with traffic at equal wall time (three seeds, both with ``entropy_coef`` 0.01, docs/learning.md):
    5 epochs of 128 (92,160 steps, learner 1.5 s per update against 4 s) reached 0.38 pooled success, 10 of 64
    (61,440 steps) 0.55."""
    minibatch_size: int = 64  # samples per gradient step (see ``epochs``)
    target_kl: float | None = None
    """Early stopping of an update (SB3's ``target_kl``): the epochs end at the first minibatch whose approximate
    KL divergence from the rollout's policy exceeds 1.5 x ``target_kl``, before its gradient step. None (the
    default) always runs every epoch. ``losses/epochs_run`` logs how many epochs each update ran. Measured on
    town-ppo's settings (seed 0, 10 epochs of 64, docs/learning.md): 0.02 stopped most updates within half an
    epoch (at the full rate each minibatch step adds about 0.004 of KL) and starved the critic; 0.05 cut one
    update in five, and the seed's training success over its last 30 iterations was 0.03 against 0.71 without."""
    value_coef: float = 1.0
    """Weight of the critic's loss, ½ MSE (CleanRL's form): 1.0 weighs it as SB3's default (0.5 x MSE) does.
    Measured on the ladder's grid rung (61k steps, seed 0, without the auxiliary heads and return
    normalization): 0.5 reached 5/40 held-out successes, 1.0 9/40 (docs/learning.md)."""
    entropy_coef: float = 0.0
    """Weight of the entropy bonus (estimated as -log π of a fresh sample, so it is the squashed policy's with
    ``squash``). On town-grid with traffic (three seeds, 61,440 steps) 0.01 kept the action std near 0.55
    where it decays to 0.35 without, and reached 0.60, 0.26 and 0.80: the same spread as 0 (docs/learning.md)."""
    max_grad_norm: float = 0.5
    init_log_std: float = -0.5
    """Initial log of the (state-independent) action std: -0.5 is a std of 0.61. -1.2 (std 0.30) left seed 0
    on town-grid with traffic at zero training successes over 61,440 steps (docs/learning.md)."""
    actor_output_gain: float = 0.0
    """Orthogonal-init gain of the actor's output layer (CleanRL uses 0.01: every initial mean near 0); 0 keeps
    torch's default initialisation, as SB3 PPO with ``ortho_init=False`` does. Measured on the grid rung (as
    ``value_coef``, with value_coef 1.0): gain 0.01 reached 9/40, torch's default 19/40, as SB3 PPO with this
    network (21/40; 0/40 with training seed 1, so read single seeds with care)."""
    orthogonal_init: bool = False
    """CleanRL's ``layer_init`` for every weight layer of the actor-critic (encoders, heads): orthogonal with gain
    √2 and zero biases, the actor's output at ``actor_output_gain`` (0.01 where that is 0), the critic's at 1.
    False keeps torch's defaults, under which the last hidden layer varies across town-grid's observations by
    about 0.001 at initialisation (√2 orthogonal: 0.07): the first policy is one constant action, and what it
    learns first is that action, not what the observation says. On the ladder's one-turn rung (three seeds, 20k
    steps) with ``init_log_std`` 0: 0.85 pooled against 0.18 with neither (docs/learning.md "Seed 1's plateau")."""
    head_sizes: tuple[int, ...] = (256, 128, 64)
    use_graph: bool = True  # ablation: False drops the GNN pathway g_t ("no GNN")
    use_camera: bool = True  # ablation: False drops the camera CNN
    use_lidar: bool = True  # ablation: False drops the LiDAR encoder (with use_camera False: "no multimodal")
    use_aux: bool = True
    """The paper's auxiliary objectives (agents/auxiliary.py): predict a collision within ``aux_horizon`` steps
    and the nearest vehicles' next positions, from the shared encoder; False is the "no aux" ablation. On the
    ladder's grid rung (seed 0) the agent with both these heads and ``normalize_returns`` reached 1/40, without
    both 13/40; return normalization alone was later measured to cost. With town-ppo's settings and three seeds
    (100 episodes each) the heads alone gave 0.74, 0.81 and 0.74 against 0.86, 0.57 and 0.81 without: the same
    pooled success (0.76 against 0.75), a narrower spread, a third more learner time per sample. quick and
    town-ppo train without them (docs/learning.md)."""
    aux_coef: float = 0.1  # weight of each auxiliary loss in the total loss
    aux_horizon: int = 10  # [policy steps] of the collision prediction (2 s at 5 Hz)
    normalize_returns: bool = True
    """Scale rewards by a running standard deviation of the discounted return (as SB3's VecNormalize and CleanRL
    do): returns here span -10 (a crash) to +100 (a long drive and the arrival bonus), and an unscaled critic's
    loss swamps the policy gradient through the shared encoder. That swamping also throttles the policy: with the
    gradient norm clipped to ``max_grad_norm``, a large critic loss leaves the actor a small share of each step.
    Measured on town-ppo's settings (seed 0, annealed rate, docs/learning.md): scaled, the approximate KL per
    update rose from 0.016 to 0.041 and the clip fraction from 0.17 to 0.32, the action std fell to 0.35, and
    training success over iterations 70-80 was 0.10 against 0.66 unscaled; quick and town-ppo train unscaled."""
    squash: bool = False
    """True: actions as tanh of a Gaussian (an exact log-probability inside [-1, 1]). False (the default): a
    Gaussian whose samples are clipped to [-1, 1] (Stable-Baselines3's default), its log-probability the
    unclipped one. Measured on the ladder's first failing rung (empty town-grid, 20k steps, 20 held-out
    episodes): squashed 0.00 success (with or without return normalization), clipped 0.25, as SB3 PPO with
    this network (0.20) and with its own (0.25); see bench/ladder.py."""
    separate_critic: bool = False
    """Give the critic its own encoder (twice the encoder parameters and update cost); shared by default."""
    warm_start_epochs: int = 10
    """Passes over the demonstrations of a warm start (agents/warm_start.py): only when the train job names
    demonstrations (``demos_from`` or ``demos_dir``); each pass fits the actor, then the critic. Measured with
    town-ppo's settings and 120 A* demonstrations (10 passes, three seeds, 100 episodes each): 0.83, 0.85 and
    0.80 against 0.86, 0.57 and 0.81 from scratch; the clone before PPO reached 0.16 (docs/learning.md)."""
    warm_start_learning_rate: float = 1e-3  # Adam's rate of the warm start (bc's rate)
    warm_start_batch_size: int = 128  # samples per gradient step of the warm start (bc's)
    demo_loss_coef: float = 0.0
    """Weight of a behaviour-cloning term on the warm start's demonstrations during PPO (DAPG's augmented
    loss, Rajeswaran et al. 2018): each PPO minibatch step also fits the actor's mean to the expert's action
    (mean squared error, as the warm start) on ``demo_minibatch_size`` kept demonstration samples, weighted
    ``demo_loss_coef * demo_loss_decay ** k`` at the k-th update; below 1e-3 the term is no longer computed.
    0 (the default) turns it off; above 0 the train job must name demonstrations (``demos_from`` or
    ``demos_dir``). Measured in docs/learning.md ("Keeping the demonstrations in the loss")."""
    demo_loss_decay: float = 0.97  # per update, in (0, 1]: DAPG's λ1 (its paper uses 0.95-0.99)
    demo_minibatch_size: int = 32  # demonstration samples per PPO minibatch step of the term above
    device: str = "auto"  # "auto" takes a GPU where one is visible, else the CPU
    lean_rollouts: bool = False
    """Rollout workers (and the training job's validation) act through onnxruntime too (agents/onnx_acting.py;
    evaluation tasks always do): 1.16-1.29x a worker's env steps/s at 2 envs on 2026-12-21, with the same actions
    to 1e-5. Off by default because those 1e-8 differences, grown over a training run, give another draw of the
    same seed: quick with it on gave ppo-gnn 0.425 and sota-drl 0.25, where its torch rollouts had given 0.975
    and 0.525 (astar, bc and random unchanged; docs/simulation.md), and quick trains one seed."""

    def validate(self, where: str) -> None:
        require(0 < self.learning_rate <= 1, where, f"learning_rate must be in (0, 1], got {self.learning_rate:g}")
        require(
            0 < self.gamma <= 1 and 0 <= self.gae_lambda <= 1, where, "gamma must be in (0, 1], gae_lambda in [0, 1]"
        )
        require(
            self.learning_rate_schedule in LEARNING_RATE_SCHEDULES,
            where,
            f"learning_rate_schedule must be one of {', '.join(LEARNING_RATE_SCHEDULES)}, "
            f"got {self.learning_rate_schedule!r}",
        )
        require(self.epochs >= 1 and self.minibatch_size >= 1, where, "epochs and minibatch_size must be >= 1")
        require(
            self.target_kl is None or self.target_kl > 0,
            where,
            f"target_kl must be positive (or null: no early stopping), got {self.target_kl}",
        )
        require(
            self.warm_start_epochs >= 1 and self.warm_start_batch_size >= 1 and self.warm_start_learning_rate > 0,
            where,
            "warm_start_epochs and warm_start_batch_size must be >= 1, warm_start_learning_rate positive",
        )
        require(
            self.demo_loss_coef >= 0 and 0 < self.demo_loss_decay <= 1 and self.demo_minibatch_size >= 1,
            where,
            f"demo_loss_coef must be >= 0 (got {self.demo_loss_coef:g}), demo_loss_decay in (0, 1] "
            f"(got {self.demo_loss_decay:g}), demo_minibatch_size >= 1 (got {self.demo_minibatch_size})",
        )
        require(self.device in ("auto", "cpu", "cuda"), where, f"device must be auto, cpu or cuda, got {self.device!r}")
