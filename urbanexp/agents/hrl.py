"""``hrl``: hierarchical RL, a PPO policy over options above rule-based low-level controllers.

Every ``option_steps`` policy steps (and at the start of every episode) the high-level policy, ppo-gnn's
actor-critic (agents/ppo_gnn.py, the same multimodal encoder) with a categorical head over ``options``,
picks an option from the observation; the option's controller (agents/options.py) then drives the
low-level actions in [-1, 1] from the same observations until the next decision. The decision is made
inside ``act``, so the agent trains through the same rollout loop and Ray workers as ppo-gnn.

Learning signal (a semi-Markov decision process, Sutton, Precup & Singh 1999): ``act`` marks each
decision in its extras (``decision`` 1 at the step an option starts, with the ``option``, its
``log_prob`` and the critic's ``value``). ``learn`` cuts each env slot's steps into option segments, from
one decision up to the next decision or the episode's end, and turns each segment into one high-level
transition: the discounted sum of its rewards ``R = sum_i gamma^i r_i`` and the discount ``gamma^tau``
over its ``tau`` steps to the value of the next decision (0 after a terminal step; V(final observation)
after a timeout; V(last observation) where the rollout ends mid-option). GAE runs over those
transitions and the clipped surrogate over the option log-probabilities. Steps of an option that began
in an earlier rollout come before a slot's first decision in this one: that option was already
bootstrapped there, so they are skipped.

The Gaussian fields of PPOConfig (``init_log_std``, ``squash``) do not apply to the categorical head.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from urbanexp.agents.base import ActResult, Agent, Rollout, index_observations, stack_observations
from urbanexp.agents.networks import to_tensors
from urbanexp.agents.options import OPTIONS, OptionController, OptionSettings
from urbanexp.agents.ppo_gnn import ActorCritic, ActorCriticState, PPOConfig
from urbanexp.agents.registry import register_agent
from urbanexp.platform.config import require


@dataclass(frozen=True)
class HRLConfig(PPOConfig):
    option_steps: int = 5  # k: policy steps per option (1 s at 5 Hz)
    options: tuple[str, ...] = OPTIONS  # the high level's choices, a subset of agents/options.py's OPTIONS
    controller: OptionSettings = field(default_factory=OptionSettings)  # how the options drive
    entropy_coef: float = 0.01  # keeps the categorical policy exploring its options
    use_aux: bool = False  # the auxiliary heads are ppo-gnn's; the high level has none

    def validate(self, where: str) -> None:
        super().validate(where)
        require(self.option_steps >= 1, where, f"option_steps must be >= 1, got {self.option_steps}")
        unknown = [o for o in self.options if o not in OPTIONS]
        require(
            len(self.options) >= 1 and not unknown and len(set(self.options)) == len(self.options),
            where,
            f"options must be distinct names among {', '.join(OPTIONS)}, got {list(self.options)}",
        )
        require(not self.use_aux, where, "use_aux must be false: hrl's high level has no auxiliary heads")
        require(self.demo_loss_coef == 0, where, "demo_loss_coef must be 0: hrl does not learn from demonstrations")


@register_agent("hrl")
class HRLAgent(ActorCriticState, Agent):
    config_class = HRLConfig
    summary = "Hierarchical RL: a PPO high level picks one of six options every k steps, A*-based controllers"
    trainable = True

    def __init__(self, observation_space, action_space, config: HRLConfig, seed: int = 0) -> None:
        super().__init__(observation_space, action_space, config, seed)
        self._build_learner(config, seed, lambda: ActorCritic(observation_space, len(config.options), config))
        self.controller = OptionController(observation_space, action_space, config.controller)
        self._option: dict[int, int] = {}  # slot -> index into config.options of the running option
        self._left: dict[int, int] = {}  # slot -> policy steps the running option still holds

    def on_episode_start(self, slot: int, info: dict) -> None:
        self.controller.on_episode_start(slot, info)
        self._left[slot] = 0  # a new episode starts with a decision

    def act(self, observations: dict, deterministic: bool = False) -> ActResult:
        rows = len(observations["telemetry"])
        due = np.array([self._left.get(slot, 0) <= 0 for slot in range(rows)])
        decision, log_prob, value = np.zeros(rows), np.zeros(rows), np.zeros(rows)
        if due.any():
            chosen, logp, v = self._decide(index_observations(observations, due), deterministic)
            for slot, o in zip(np.flatnonzero(due), chosen, strict=True):
                self._option[slot], self._left[slot] = int(o), self.config.option_steps
                self.controller.start_option(slot, self.config.options[o])
            decision[due], log_prob[due], value[due] = 1.0, logp, v
        options = np.array([self._option[slot] for slot in range(rows)])
        actions = np.zeros((rows, *self.action_space.shape), dtype=np.float32)
        for slot in range(rows):
            name = self.config.options[options[slot]]
            actions[slot] = self.controller.act(slot, name, index_observations(observations, slot))
            self._left[slot] -= 1
        extras = {"option": options.astype(np.float64), "decision": decision, "log_prob": log_prob, "value": value}
        return ActResult(actions, extras)

    @torch.inference_mode()
    def _decide(self, observations: dict, deterministic: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Option indices, their log-probabilities and the critic's values for a batch of observations."""
        logits, value = self._forward(observations)
        log_probs = torch.log_softmax(logits, dim=-1).cpu()
        if deterministic:
            chosen = log_probs.argmax(-1)
        else:
            chosen = torch.multinomial(log_probs.exp(), 1, generator=self._generator).squeeze(-1)
        return chosen.numpy(), log_probs.gather(-1, chosen[:, None]).squeeze(-1).numpy(), value.cpu().numpy()

    @torch.inference_mode()
    def _values(self, observations: dict) -> np.ndarray:
        return self._forward(observations)[1].cpu().numpy()

    def option_segments(self, rollout: Rollout) -> dict[str, np.ndarray]:
        """One high-level transition per option segment (see the module docstring): arrays over segments of
        ``t`` and ``slot`` (where the option started), ``reward`` (discounted sum), ``discount`` (gamma^tau),
        ``next_value`` (0 if terminal), ``continues`` (the next segment of the slot follows on directly)."""
        gamma = self.config.gamma
        rewards = rollout.rewards.astype(np.float64)
        dones = rollout.terminated | rollout.truncated
        if self.return_scaler is not None:
            rewards = self.return_scaler.scale(rewards, dones.astype(np.float64))
        decision = rollout.extras["decision"] > 0.5
        values = rollout.extras["value"]
        steps = len(rewards)
        need = {key: obs for key, obs in rollout.final_observations.items()}
        final = dict(zip(need, self._values(stack_observations(list(need.values()))), strict=True)) if need else {}
        last = self._values(rollout.last_observations)
        out: dict[str, list] = {k: [] for k in ("t", "slot", "reward", "discount", "next_value", "continues")}
        for n in range(rewards.shape[1]):
            start = None
            for t in range(steps):
                if decision[t, n]:
                    start, total, discount = t, 0.0, 1.0
                if start is None:  # the tail of an option from the previous rollout
                    continue
                total += discount * rewards[t, n]
                discount *= gamma
                ends_here = dones[t, n] or t == steps - 1 or decision[t + 1, n]
                if not ends_here:
                    continue
                if rollout.terminated[t, n]:
                    next_value, continues = 0.0, False
                elif rollout.truncated[t, n]:
                    next_value, continues = final[(t, n)], False
                elif t == steps - 1:
                    next_value, continues = last[n], False
                else:
                    next_value, continues = values[t + 1, n], True
                for key, value in zip(out, (start, n, total, discount, next_value, continues), strict=True):
                    out[key].append(value)
                start = None
        return {k: np.asarray(v) for k, v in out.items()}

    def learn(self, rollout: Rollout) -> dict[str, float]:
        cfg = self.config
        schedule = self._advance_schedule(rollout.steps)  # the rollout's env steps count, decisions or not
        seg = self.option_segments(rollout)
        if len(seg["t"]) == 0:
            return {"charts/decisions": 0.0, **schedule}
        t, n = seg["t"], seg["slot"]
        values = rollout.extras["value"][t, n].astype(np.float64)
        delta = seg["reward"] + seg["discount"] * seg["next_value"] - values
        advantages = np.zeros_like(delta)
        following = 0.0
        for j in reversed(range(len(delta))):  # segments of a slot are consecutive, in time order
            following = following if seg["continues"][j] else 0.0
            advantages[j] = following = delta[j] + seg["discount"][j] * cfg.gae_lambda * following
        returns = advantages + values

        b_obs = to_tensors(index_observations(rollout.observations, (t, n)), self.device)
        arrays = {
            "option": rollout.extras["option"][t, n],
            "logp": rollout.extras["log_prob"][t, n],
            "adv": advantages,
            "ret": returns,
        }
        b = {k: torch.as_tensor(v, dtype=torch.float32, device=self.device) for k, v in arrays.items()}
        b["option"] = b["option"].long()
        total = len(t)
        out = {**schedule, **self._epochs(b_obs, b, total)}
        var = float(np.var(returns))
        out["losses/explained_variance"] = float(1 - np.var(returns - values) / var) if var > 0 else 0.0
        out["charts/decisions"] = float(total)
        shares = np.bincount(arrays["option"].astype(int), minlength=len(cfg.options)) / total
        out.update({f"charts/option_{name}": float(s) for name, s in zip(cfg.options, shares, strict=True)})
        return out

    def _loss(self, obs: dict, mb: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        cfg = self.config
        logits, value = self.model(obs)
        log_probs = torch.log_softmax(logits, dim=-1)
        logp = log_probs.gather(-1, mb["option"][:, None]).squeeze(-1)
        log_ratio = logp - mb["logp"]
        ratio = log_ratio.exp()
        adv = mb["adv"]
        adv = (adv - adv.mean()) / (adv.std() + 1e-8) if len(adv) > 1 else adv
        surrogate = torch.min(ratio * adv, ratio.clamp(1 - cfg.clip_range, 1 + cfg.clip_range) * adv)
        terms = {
            "loss_objective": -surrogate.mean(),
            "loss_critic": 0.5 * (value - mb["ret"]).pow(2).mean(),
            "loss_entropy": (log_probs.exp() * log_probs).sum(-1).mean(),  # minus the entropy
        }
        loss = (
            terms["loss_objective"] + cfg.value_coef * terms["loss_critic"] + cfg.entropy_coef * terms["loss_entropy"]
        )
        with torch.no_grad():
            terms["kl_approx"] = ((ratio - 1) - log_ratio).mean()
            terms["clip_fraction"] = ((ratio - 1).abs() > cfg.clip_range).float().mean()
        return {"loss": loss, **terms}
