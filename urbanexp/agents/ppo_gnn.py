"""``ppo-gnn``: PPO actor-critic over CNN + GNN features (the paper's Eq. 1–6).

A Gaussian policy whose samples are clipped to [-1, 1] (or, with ``squash``, tanh-squashed with an exact
log-probability); advantages come from GAE; the actor follows the clipped surrogate (Eq. 6). Timeouts
bootstrap from the value of the final observation, so a time limit is not mistaken for a terminal state.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
import torch
from torch import nn

from urbanexp.agents import onnx_acting
from urbanexp.agents.auxiliary import INFO_KEYS, AuxiliaryHeads, auxiliary_losses, collision_within, next_positions
from urbanexp.agents.base import ActResult, Agent, Rollout, index_observations, stack_observations
from urbanexp.agents.export import nest, observation_keys
from urbanexp.agents.networks import MultimodalEncoder, adam, load_adam_state, mlp, to_tensors, torch_device
from urbanexp.agents.ppo_config import PPOConfig
from urbanexp.agents.registry import register_agent
from urbanexp.agents.returns import ReturnScaler, bootstrap_timeouts, gae
from urbanexp.agents.warm_start import attach_demos, warm_start
from urbanexp.platform.config import require

DEMO_LOSS_FLOOR = 1e-3  # below this weight the behaviour-cloning term (``demo_loss_coef``) is not computed


class ActorCritic(nn.Module):
    def __init__(self, observation_space, action_dim: int, config: PPOConfig, make_encoder=None) -> None:
        """``make_encoder``: a no-argument factory of the encoder (a module with ``out_features``) that
        replaces the multimodal one (agents built on ppo-gnn's learner, e.g. sota-drl)."""
        super().__init__()

        def encoder() -> nn.Module:
            if make_encoder is not None:
                return make_encoder()
            return MultimodalEncoder(
                observation_space, use_graph=config.use_graph, use_camera=config.use_camera, use_lidar=config.use_lidar
            )

        self.encoder = encoder()
        self.critic_encoder = encoder() if config.separate_critic else None
        slots = observation_space.spaces["graph"]["nodes"].shape[0] - 1  # every node but the ego (EGO_NODE)
        self.aux = AuxiliaryHeads(self.encoder.out_features, slots) if config.use_aux else None
        sizes = [self.encoder.out_features, *config.head_sizes]
        self.actor = nn.Sequential(mlp(sizes), nn.Linear(sizes[-1], action_dim))
        self.critic = nn.Sequential(mlp(sizes), nn.Linear(sizes[-1], 1))
        self.log_std = nn.Parameter(torch.full((action_dim,), config.init_log_std))
        if config.orthogonal_init:
            for layer in self.modules():
                if isinstance(layer, nn.Linear | nn.Conv1d | nn.Conv2d):
                    _orthogonal(layer, math.sqrt(2.0))
            _orthogonal(self.critic[-1], 1.0)
            _orthogonal(self.actor[-1], config.actor_output_gain or ORTHOGONAL_ACTOR_GAIN)
        elif config.actor_output_gain > 0:
            _orthogonal(self.actor[-1], config.actor_output_gain)

    def forward(self, obs: dict) -> tuple[torch.Tensor, torch.Tensor]:
        return self.heads(self.encoder(obs), obs)

    def heads(self, features: torch.Tensor, obs: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean action and value from the actor's encoder features (the critic may encode ``obs`` itself)."""
        critic_features = features if self.critic_encoder is None else self.critic_encoder(obs)
        return self.actor(features), self.critic(critic_features).squeeze(-1)


ORTHOGONAL_ACTOR_GAIN = 0.01  # the actor output's gain under ``orthogonal_init`` (CleanRL's): initial means near 0


def _orthogonal(layer: nn.Module, gain: float) -> None:
    nn.init.orthogonal_(layer.weight, gain)
    if layer.bias is not None:
        nn.init.zeros_(layer.bias)


def policy_log_prob(mean: torch.Tensor, log_std: torch.Tensor, raw: torch.Tensor, squash: bool) -> torch.Tensor:
    """log π of the raw (pre-squash, pre-clip) action under the policy's action distribution."""
    if squash:
        return squashed_log_prob(mean, log_std, raw)
    return torch.distributions.Normal(mean, log_std.exp(), validate_args=False).log_prob(raw).sum(-1)


def squashed_log_prob(mean: torch.Tensor, log_std: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
    """log π(tanh(raw)) for a Gaussian over ``raw``: the Gaussian density with the tanh Jacobian."""
    gauss = torch.distributions.Normal(mean, log_std.exp(), validate_args=False).log_prob(raw)
    jacobian = 2.0 * (math.log(2.0) - raw - nn.functional.softplus(-2.0 * raw))
    return (gauss - jacobian).sum(-1)


class ActorCriticState:
    """Weights and checkpoint state of an agent with an actor-critic ``model``, an ``optimizer`` and an optional
    ``return_scaler`` (ppo-gnn, and agents built like it such as hrl): tensors and plain data only; and the
    minibatch epochs of their PPO update over ``self._loss``."""

    def _build_learner(self, config: PPOConfig, seed: int, make_model) -> None:
        """The device, the model (``make_model()``, built after seeding torch), the minibatch generator and,
        with ``normalize_returns``, the return scaler; Adam is built when first used (``optimizer``)."""
        torch.manual_seed(seed)
        self.device = torch_device(config.device)
        self.model = make_model().to(self.device)
        self._generator = torch.Generator().manual_seed(seed)
        self.return_scaler = ReturnScaler(config.gamma) if config.normalize_returns else None
        self.budget: int | None = None  # env steps of the training job (plan_training); None: no schedule
        self.steps_learned = 0  # env steps of the rollouts learned from so far (checkpointed)
        self._onnx: onnx_acting.OnnxActorCritic | None = None  # acting path of a process that only acts
        self._lean_after: int | None = None  # use_lean_acting: torch decisions (rows) left before the trace

    @cached_property
    def optimizer(self) -> torch.optim.Adam:
        """Adam over the model's parameters, built on first use (see networks.adam)."""
        return adam(self.model.parameters(), self.config.learning_rate, eps=1e-5)

    def plan_training(self, total_steps: int) -> None:
        self.budget = total_steps

    def _advance_schedule(self, env_steps: int) -> dict[str, float]:
        """Set this update's learning rate (``learning_rate_schedule`` over the budget), then count the rollout's
        ``env_steps`` as learned; returns the rate as a chart."""
        cfg = self.config
        rate = cfg.learning_rate
        if cfg.learning_rate_schedule == "linear" and self.budget:
            rate *= max(1.0 - self.steps_learned / self.budget, 0.0)
        for group in self.optimizer.param_groups:
            group["lr"] = rate
        self.steps_learned += env_steps
        return {"charts/learning_rate": rate}

    def _epochs(self, b_obs: dict, b: dict[str, torch.Tensor], total: int) -> dict[str, float]:
        """``config.epochs`` passes of clipped-gradient minibatch steps (fewer where ``target_kl`` stops them); the
        mean of each loss term over the steps taken, and the epochs run."""
        cfg = self.config
        stats: dict[str, list[torch.Tensor]] = {}
        orders = (torch.randperm(total, generator=self._generator) for _ in range(cfg.epochs))  # drawn per epoch
        for mb in (order[i : i + cfg.minibatch_size] for order in orders for i in range(0, total, cfg.minibatch_size)):
            mb = mb.to(self.device)
            terms = self._loss(index_observations(b_obs, mb), {k: v[mb] for k, v in b.items()})
            if cfg.target_kl is not None and float(terms["kl_approx"]) > 1.5 * cfg.target_kl:
                break  # too far from the rollout's policy: no more steps on this rollout
            self.optimizer.zero_grad()
            terms["loss"].backward()
            nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm, foreach=True)
            self.optimizer.step()
            for k, v in terms.items():
                stats.setdefault(k, []).append(v.detach())
        self.weights_stepped()
        out = {f"losses/{k}": float(torch.stack(v).float().mean()) for k, v in stats.items()}
        steps_per_epoch = -(-total // cfg.minibatch_size)
        return {**out, "losses/epochs_run": len(stats.get("loss", ())) / steps_per_epoch}

    def weights_stepped(self) -> None:
        """Optimizer steps changed the weights: the lean path rebuilds before its next decision (torch's fused
        Adam does not count its in-place changes, so ``OnnxActorCritic.stale`` alone would not see them)."""
        if self._onnx is not None:
            self._onnx.mark_stale()

    def use_lean_acting(self, after: int = 0) -> bool:
        """Act through onnxruntime (agents/onnx_acting.py) once this agent has made ``after`` decisions (rows)
        through torch: for processes that only act. The session follows every change of the weights (a broadcast,
        a checkpoint, an update). A model on a GPU, or one that cannot be traced, stays on torch."""
        self._lean_after = after if self.device.type == "cpu" else None
        return self._lean_after is not None

    def _forward(self, observations: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """The model's (action head, value) for a batch of observation arrays, on the agent's acting path."""
        if self._onnx is None and self._lean_after is not None:
            self._lean_after -= len(observations["telemetry"])
            if self._lean_after < 0:
                self._onnx = onnx_acting.try_onnx(self.model, self.observation_space, self.name)
                self._lean_after = None  # traced, or acting through torch for good
        if self._onnx is not None and self._onnx.stale:  # new weights: into the graph, or back to torch
            self._onnx = onnx_acting.reload_or_none(self._onnx, self.name)
        if self._onnx is not None:
            return self._onnx(observations)
        return self.model(to_tensors(observations, self.device))

    def get_weights(self) -> dict:
        return {k: v.detach().cpu() for k, v in self.model.state_dict().items()}

    def set_weights(self, weights: dict) -> None:
        self.model.load_state_dict(weights)

    def state(self) -> dict:
        state = {
            "model": self.get_weights(),
            "optimizer": self.optimizer.state_dict(),
            "steps_learned": self.steps_learned,
        }
        if self.return_scaler is not None:
            state["return_scaler"] = self.return_scaler.state()
        return state

    def load_state(self, state: dict) -> None:
        self.set_weights(state["model"])
        load_adam_state(self.optimizer, state["optimizer"])
        self.steps_learned = int(state.get("steps_learned", 0))
        for group in self.optimizer.param_groups:  # not the last scheduled rate: fine-tuning starts from the config's
            group["lr"] = self.config.learning_rate
        if self.return_scaler is not None and "return_scaler" in state:
            self.return_scaler.load_state(state["return_scaler"])


@register_agent("ppo-gnn")
class PPOGNNAgent(ActorCriticState, Agent):
    config_class = PPOConfig
    summary = "The paper's agent: PPO actor-critic over CNN (LiDAR, camera), GNN (road, vehicles) and telemetry"
    trainable = True
    warm_starts_from_demos = True

    def __init__(self, observation_space, action_space, config: PPOConfig, seed: int = 0) -> None:
        super().__init__(observation_space, action_space, config, seed)
        self._build_learner(config, seed, lambda: self.build_model(observation_space, action_space.shape[0], config))
        self.demos = None  # the warm start's actor samples, with ``demo_loss_coef`` (agents/warm_start.py)
        self._demo_weight = 0.0  # this update's weight of the behaviour-cloning term
        self._demo_rng = np.random.default_rng((seed, 0xDE))

    def warm_start(self, folder, log=None) -> dict[str, float]:
        """Behaviour cloning of the actor, then the critic on the expert's returns (agents/warm_start.py)."""
        return warm_start(self, folder, log)

    def attach_demos(self, folder) -> None:
        """A resumed job's demonstrations for ``demo_loss_coef``, without a second warm start."""
        attach_demos(self, folder)

    def build_model(self, observation_space, action_dim: int, config: PPOConfig) -> ActorCritic:
        """The actor-critic; a subclass with another encoder overrides this."""
        return ActorCritic(observation_space, action_dim, config)

    @torch.inference_mode()
    def act(self, observations: dict, deterministic: bool = False) -> ActResult:
        mean, value = self._forward(observations)
        if deterministic:
            raw = mean
        else:
            noise = torch.randn(mean.shape, generator=self._generator).to(self.device)
            raw = mean + noise * self.model.log_std.exp()
        logp = policy_log_prob(mean, self.model.log_std, raw, self.config.squash)
        action = torch.tanh(raw) if self.config.squash else raw.clamp(-1.0, 1.0)
        return ActResult(
            action.cpu().numpy(),
            {"raw_action": raw.cpu().numpy(), "log_prob": logp.cpu().numpy(), "value": value.cpu().numpy()},
        )

    @torch.inference_mode()
    def _values(self, observations: dict) -> np.ndarray:
        return self._forward(observations)[1].cpu().numpy()

    def advantages(self, rollout: Rollout) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(advantages, returns, values, dones), each (T, N), of a rollout: GAE over the (scaled) rewards,
        timeouts bootstrapped from V(final observation). Updates the return scaler with the rollout."""
        cfg = self.config
        dones = (rollout.terminated | rollout.truncated).astype(np.float64)
        final_values = {}
        if rollout.final_observations:  # bootstrap timeouts from V(final observation)
            keys = list(rollout.final_observations)
            finals = self._values(stack_observations([rollout.final_observations[k] for k in keys]))
            final_values = dict(zip(keys, finals, strict=True))
        rewards = rollout.rewards.astype(np.float64)
        if self.return_scaler is not None:  # scaled before the bootstrap: V learns scaled returns
            rewards = self.return_scaler.scale(rewards, dones)
        rewards = bootstrap_timeouts(rewards, final_values, cfg.gamma)
        values = rollout.extras["value"].astype(np.float64)
        advantages, returns = gae(
            rewards, values, dones, self._values(rollout.last_observations), cfg.gamma, cfg.gae_lambda
        )
        return advantages, returns, values, dones

    def learn(self, rollout: Rollout) -> dict[str, float]:
        advantages, returns, values, dones = self.advantages(rollout)
        total = rollout.steps
        flat = lambda a: a.reshape(total, *a.shape[2:])  # noqa: E731
        b_obs = to_tensors(_map(rollout.observations, flat), self.device)
        arrays = {
            "raw": rollout.extras["raw_action"],
            "logp": rollout.extras["log_prob"],
            "adv": advantages,
            "ret": returns,
            **(self._aux_labels(rollout, dones) if self.model.aux is not None else {}),
        }
        b = {k: torch.as_tensor(flat(v), dtype=torch.float32, device=self.device) for k, v in arrays.items()}

        out = self._set_demo_weight(total)
        out.update(self._advance_schedule(total))
        out.update(self._epochs(b_obs, b, total))
        var = float(np.var(returns))
        out["losses/explained_variance"] = float(1 - np.var(returns - values) / var) if var > 0 else 0.0
        out["charts/action_std"] = float(self.model.log_std.detach().exp().mean())
        return out

    def _set_demo_weight(self, total: int) -> dict[str, float]:
        """This update's weight of the behaviour-cloning term, ``demo_loss_coef * demo_loss_decay ** k`` at the
        k-th update of ``total`` env steps each (k from the checkpointed ``steps_learned``: a resumed job goes on
        where it stopped); returns it as a chart."""
        cfg = self.config
        if cfg.demo_loss_coef == 0:
            return {}
        require(
            self.demos is not None,
            f"agent '{self.name}'",
            f"demo_loss_coef {cfg.demo_loss_coef:g} needs demonstrations: name 'demos_from' or 'demos_dir' in the "
            "train job, or set demo_loss_coef to 0",
        )
        self._demo_weight = cfg.demo_loss_coef * cfg.demo_loss_decay ** (self.steps_learned // total)
        return {"charts/demo_loss_weight": self._demo_weight}

    @property
    def info_keys(self) -> tuple[str, ...]:
        return INFO_KEYS if self.config.use_aux else ()

    def _aux_labels(self, rollout: Rollout, dones: np.ndarray) -> dict[str, np.ndarray]:
        crashed = rollout.infos.get("crashed", np.zeros_like(dones))
        targets, mask = next_positions(
            rollout.observations["graph"]["nodes"], rollout.last_observations["graph"]["nodes"], dones
        )
        return {
            "collision": collision_within(crashed, dones, self.config.aux_horizon),
            "motion": targets,
            "motion_mask": mask,
        }

    def _loss(self, obs: dict, mb: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The named loss terms on minibatch ``mb`` (raw actions, old log-probs, advantages, returns, aux labels)."""
        cfg = self.config
        features = self.model.encoder(obs)
        mean, value = self.model.heads(features, obs)
        logp = policy_log_prob(mean, self.model.log_std, mb["raw"], cfg.squash)
        log_ratio = logp - mb["logp"]
        ratio = log_ratio.exp()
        adv = mb["adv"]
        adv = (adv - adv.mean()) / (adv.std() + 1e-8) if len(adv) > 1 else adv
        surrogate = torch.min(ratio * adv, ratio.clamp(1 - cfg.clip_range, 1 + cfg.clip_range) * adv)
        # Replayed samples (agents/adaptation.py) carry importance weights; rollout samples weigh 1.
        weighted = (lambda x: (x * mb["weight"]).mean()) if "weight" in mb else (lambda x: x.mean())  # noqa: E731
        terms = {"loss_objective": -weighted(surrogate), "loss_critic": 0.5 * weighted((value - mb["ret"]).pow(2))}
        # The entropy of the squashed policy has no closed form: -log pi of a fresh reparameterized sample.
        noise = torch.randn(mean.shape, generator=self._generator).to(self.device)
        terms["loss_entropy"] = policy_log_prob(
            mean, self.model.log_std, mean + noise * self.model.log_std.exp(), cfg.squash
        ).mean()
        loss = (
            terms["loss_objective"] + cfg.value_coef * terms["loss_critic"] + cfg.entropy_coef * terms["loss_entropy"]
        )
        if self.model.aux is not None:
            aux = auxiliary_losses(self.model.aux, features, mb["collision"], mb["motion"], mb["motion_mask"])
            terms.update(aux)
            loss = loss + cfg.aux_coef * sum(aux.values())
        if self._demo_weight >= DEMO_LOSS_FLOOR:  # DAPG: stay near the expert's actions on its own states
            picked = self._demo_rng.integers(len(self.demos), size=cfg.demo_minibatch_size)
            demo_obs = to_tensors(index_observations(self.demos.observations, picked), self.device)
            target = torch.as_tensor(self.demos.actions[picked], device=self.device)
            terms["loss_demo"] = (self.model.actor(self.model.encoder(demo_obs)) - target).pow(2).mean()
            loss = loss + self._demo_weight * terms["loss_demo"]
        with torch.no_grad():
            terms["kl_approx"] = ((ratio - 1) - log_ratio).mean()
            terms["clip_fraction"] = ((ratio - 1).abs() > cfg.clip_range).float().mean()
        return {"loss": loss, **terms}

    def deterministic_actor(self) -> nn.Module:
        """The mean action, clipped (or tanh-squashed with ``squash``), from the observation arrays in
        agents/export.py's key order (for ONNX export)."""
        return DeterministicActor(self.model, self.observation_space, self.config.squash).cpu()


class DeterministicActor(nn.Module):
    def __init__(self, model: ActorCritic, observation_space, squash: bool) -> None:
        super().__init__()
        self.squash = squash
        self.encoder, self.actor = model.encoder, model.actor
        self.keys = observation_keys(observation_space)

    def forward(self, *arrays: torch.Tensor) -> torch.Tensor:
        mean = self.actor(self.encoder(nest(self.keys, arrays)))
        return torch.tanh(mean) if self.squash else mean.clamp(-1.0, 1.0)


def _map(obs: dict, fn) -> dict:
    return {k: _map(v, fn) if isinstance(v, dict) else fn(v) for k, v in obs.items()}
