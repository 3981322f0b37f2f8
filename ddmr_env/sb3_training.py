"""Training aids for stable-baselines3 on ``DDMRFault-v0`` (docs/env.md "Training aids"):
checkpoint selection by the validation **score**, the residual warm start around the
tuned gains (a zero mean head, a frozen actor while the critic warms up, a bound on the
residual) and a gain-rate penalty. ``training/train.py`` wires them to its flags.

Importing this module needs stable-baselines3 and torch (``pip install "ddmr-env[sb3]"``);
without them the import fails with that line.
"""

from __future__ import annotations

import copy
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional

import numpy as np
from gymnasium import spaces

from ._optional import missing

try:
    import torch
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy
except ImportError as e:
    raise missing("stable-baselines3 (and torch)", "sb3", "ddmr_env.sb3_training") from e

from .evaluation import evaluate
from .suites import SuiteLike, load_suite

# --- checkpoint selection by the validation score ------------------------------------


@dataclass
class ScoreHistory:
    """The validation evaluations of one run and the selection rule: the checkpoint with
    the lowest mean score is the best (lower is better; a tie keeps the earlier one).

    Each evaluation is ``{"step", "mean_score", "mean_return", "diverged", "scores",
    "new_best"}``: ``scores`` per suite entry in suite order, ``new_best`` whether it
    replaced the best so far when it was made. Saved as JSON (``save``/``load``)."""

    suite: str
    entries: List[str]
    evaluations: List[Dict[str, Any]] = field(default_factory=list)

    @property
    def best(self) -> Optional[Dict[str, Any]]:
        """The evaluation with the lowest mean score (the earliest among equals), or None."""
        best: Optional[Dict[str, Any]] = None
        for e in self.evaluations:
            if best is None or e["mean_score"] < best["mean_score"]:
                best = e
        return best

    def add(
        self,
        step: int,
        mean_score: float,
        scores: List[float],
        mean_return: float = math.nan,
        diverged: int = 0,
    ) -> bool:
        """Records one evaluation; True if it is the new best (a strictly lower mean score
        than every earlier one)."""
        if math.isnan(mean_score):
            raise ValueError(f"the mean validation score at step {step} is NaN")
        best = self.best
        new_best = best is None or mean_score < best["mean_score"]
        self.evaluations.append(
            {
                "step": int(step),
                "mean_score": float(mean_score),
                "mean_return": float(mean_return),
                "diverged": int(diverged),
                "scores": [float(s) for s in scores],
                "new_best": bool(new_best),
            }
        )
        return new_best

    def truncate(self, step: int) -> None:
        """Drops the evaluations made after ``step`` (a resumed run continues from the
        checkpoint at ``step``)."""
        self.evaluations = [e for e in self.evaluations if e["step"] <= step]

    def to_dict(self) -> Dict[str, Any]:
        best = self.best
        return {
            "suite": self.suite,
            "entries": list(self.entries),
            "selection": "lowest mean score over the entries (lower is better; a tie keeps the earlier checkpoint)",
            "best": None if best is None else {"step": best["step"], "mean_score": best["mean_score"]},
            "evaluations": self.evaluations,
        }

    def save(self, path: str) -> None:
        """Writes the JSON atomically (a killed run never leaves half a file)."""
        from ._atomic import write_json

        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        write_json(path, self.to_dict(), indent=1)

    @classmethod
    def load(cls, path: str) -> "ScoreHistory":
        with open(path) as f:
            d = json.load(f)
        return cls(d["suite"], list(d["entries"]), list(d["evaluations"]))


def frozen_obs_normalizer(vec_normalize: VecNormalize) -> Callable[[np.ndarray], np.ndarray]:
    """``normalize_obs`` of a copy of ``vec_normalize``'s statistics, frozen
    (``training=False``, no reward normalisation): what ``VecNormalize.load`` of the
    saved ``vecnormalize.pkl`` gives ``training/evaluate.py``. The original is never
    touched. (A deep copy goes through ``VecNormalize.__getstate__``, which leaves the
    wrapped env and the running returns out.)"""
    frozen = copy.deepcopy(vec_normalize)
    frozen.training = False
    frozen.norm_reward = False

    def normalize(obs: np.ndarray) -> np.ndarray:
        out = frozen.normalize_obs(obs)
        assert isinstance(out, np.ndarray)
        return out

    return normalize


def deterministic_actor(model: BaseAlgorithm) -> Callable[[np.ndarray], np.ndarray]:
    """obs → ``model.predict(obs, deterministic=True)[0]`` for one Box observation, the
    same tensors and the same post-processing (clip to the action box, or rescale a
    squashed output into it) without ``predict``'s per-call checks, which cost more than
    the small MLP itself: the action is bit for bit ``predict``'s
    (``tests/test_sb3_training.py``), and a validation evaluation runs about 1.5× faster."""
    policy = model.policy
    space = policy.action_space
    if not isinstance(space, spaces.Box) or not isinstance(policy.observation_space, spaces.Box):
        raise TypeError("deterministic_actor needs Box observation and action spaces")
    obs_shape = policy.observation_space.shape
    policy.set_training_mode(False)  # as predict() leaves it; SB3's train() switches back

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs).reshape((-1, *obs_shape)), device=policy.device)
            a = policy._predict(x, deterministic=True).cpu().numpy().reshape((-1, *space.shape))
        out = policy.unscale_action(a) if policy.squash_output else np.clip(a, space.low, space.high)
        return np.asarray(out).squeeze(axis=0)

    return act


class ValidationScoreCallback(BaseCallback):
    """Every ``eval_freq`` calls (SB3's convention: one call per vector step, so every
    ``eval_freq × num_envs`` env steps) evaluates the current policy deterministically on
    ``suite`` (or its first ``n_entries`` entries) with [`ddmr_env.evaluate`][ddmr_env.evaluation.evaluate], the
    leaderboard's evaluation, under ``env_kwargs`` and the training ``VecNormalize``'s
    current statistics frozen ([`frozen_obs_normalizer`][ddmr_env.sb3_training.frozen_obs_normalizer]), the actions those of
    ``model.predict(obs, deterministic=True)`` ([`deterministic_actor`][ddmr_env.sb3_training.deterministic_actor]). When the mean score is
    the lowest so far it saves ``best_dir/best_model.zip`` and
    ``best_dir/vecnormalize.pkl``; every evaluation is appended to the
    [`ScoreHistory`][ddmr_env.sb3_training.ScoreHistory] at ``history_path`` (JSON) and logged as ``eval/mean_score``,
    ``eval/best_score``, ``eval/mean_return``, ``eval/diverged``.

    The evaluation runs on its own envs: the training envs, their ``VecNormalize``
    statistics and the training's random streams are untouched."""

    def __init__(
        self,
        env_kwargs: Mapping[str, Any],
        eval_freq: int,
        best_dir: Optional[str] = None,
        history_path: Optional[str] = None,
        suite: SuiteLike = "validation",
        n_entries: int = 0,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        if n_entries < 0:
            raise ValueError(f"n_entries = {n_entries}: give 0 (the whole suite) or a positive count")
        entries = load_suite(suite)
        if n_entries > len(entries):
            raise ValueError(f"n_entries = {n_entries}, but the suite has {len(entries)} entries")
        self.entries = entries[:n_entries] if n_entries else entries
        self.env_kwargs = dict(env_kwargs)
        self.eval_freq = eval_freq
        self.best_dir = best_dir
        self.history_path = history_path
        name = suite if isinstance(suite, str) else "custom"
        self.history = ScoreHistory(name, [e["name"] for e in self.entries])

    def restore(self, step: int) -> None:
        """A resumed run's history: the saved evaluations up to ``step`` (its checkpoint),
        so that the record stays whole and ``best_dir`` is only replaced by a better
        model than those."""
        if self.history_path is not None and os.path.exists(self.history_path):
            saved = ScoreHistory.load(self.history_path)
            if saved.entries != self.history.entries:
                raise ValueError(
                    f"{self.history_path} was evaluated on other entries ({len(saved.entries)}) than this run "
                    f"({len(self.history.entries)}); resume with the same --eval-entries"
                )
            saved.truncate(step)
            self.history = saved

    def evaluate_policy(self) -> Dict[str, Any]:
        """[`ddmr_env.evaluate`][ddmr_env.evaluation.evaluate] of the current policy on the entries."""
        vn = self.model.get_vec_normalize_env()
        transform = frozen_obs_normalizer(vn) if vn is not None else None
        act = deterministic_actor(self.model)
        return evaluate(act, self.entries, progress=False, obs_transform=transform, **self.env_kwargs)

    def evaluate_and_select(self) -> bool:
        """One evaluation: recorded, saved as the best if it is; True if it is."""
        result = self.evaluate_policy()
        agg = result["aggregate"]
        new_best = self.history.add(
            self.num_timesteps,
            agg["score"]["mean"],
            [e["score"] for e in result["episodes"]],
            agg["return"]["mean"],
            agg["diverged"]["count"],
        )
        if new_best and self.best_dir is not None:
            from ._atomic import atomic_path

            os.makedirs(self.best_dir, exist_ok=True)
            # Each file atomically, the statistics first (ddmr_env._atomic).
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                with atomic_path(os.path.join(self.best_dir, "vecnormalize.pkl")) as tmp:
                    vn.save(tmp)
            with atomic_path(os.path.join(self.best_dir, "best_model.zip")) as tmp:
                self.model.save(tmp)
        if self.history_path is not None:
            self.history.save(self.history_path)
        best = self.history.best
        assert best is not None
        self.logger.record("eval/mean_score", agg["score"]["mean"])
        self.logger.record("eval/best_score", best["mean_score"])
        self.logger.record("eval/mean_return", agg["return"]["mean"])
        self.logger.record("eval/diverged", agg["diverged"]["count"])
        self.logger.dump(self.num_timesteps)
        if self.verbose >= 1:
            print(
                f"step {self.num_timesteps}: validation score {agg['score']['mean']:.4f} over {len(self.entries)} "
                f"entries ({agg['diverged']['count']} diverged){'; new best' if new_best else ''}"
            )
        return new_best

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.evaluate_and_select()
        return True


# --- the residual warm start ---------------------------------------------------------


def _zero_output_is_zero_action(model: BaseAlgorithm) -> None:
    space = model.action_space
    if not isinstance(space, spaces.Box) or not np.array_equal(space.low, -space.high):
        raise ValueError(
            f"a zero mean head gives the action 0 only in a box symmetric about 0; the action space is {space}"
        )


def zero_mean_head(model: BaseAlgorithm, log_std: Optional[float] = None) -> None:
    """Zeroes the last layer of the policy's mean (weights and bias), so that the
    deterministic action is exactly 0 for every observation: in gains mode with
    ``k0`` = the tuned gains, the untrained policy *is* the tuned baseline.

    * PPO (``ActorCriticPolicy``): ``action_net``; the action is the Gaussian's mean,
      clipped to the box, so 0.
    * SAC: the actor's ``mu``; the action is tanh(mean) = 0 rescaled into the box, which
      is 0 in a box symmetric about 0 (checked). SB3's SAC ignores ``log_std_init``
      without gSDE: ``log_std`` given here sets the actor's log-std layer to that
      constant (weights 0, bias ``log_std``), so exploration starts at std e^log_std
      (before tanh). gSDE is not supported.
    * TD3: the actor's last linear layer (before its tanh), and the target actor is
      copied from it.

    For PPO ``log_std`` is the ``log_std`` parameter (``policy_kwargs["log_std_init"]``
    sets it too)."""
    _zero_output_is_zero_action(model)
    policy = model.policy
    with torch.no_grad():
        if isinstance(policy, ActorCriticPolicy):
            head = policy.action_net
            assert isinstance(head, torch.nn.Linear)
            head.weight.zero_()
            head.bias.zero_()
            if log_std is not None and isinstance(policy.log_std, torch.nn.Parameter):
                policy.log_std.fill_(log_std)
        elif isinstance(policy, SACPolicy):
            actor = policy.actor
            if actor.use_sde:
                raise ValueError("zero_mean_head: SAC with gSDE (use_sde=True) is not supported")
            assert isinstance(actor.mu, torch.nn.Linear) and isinstance(actor.log_std, torch.nn.Linear)
            actor.mu.weight.zero_()
            actor.mu.bias.zero_()
            if log_std is not None:
                actor.log_std.weight.zero_()
                actor.log_std.bias.fill_(log_std)
        elif isinstance(policy, TD3Policy):
            last = [m for m in policy.actor.mu.modules() if isinstance(m, torch.nn.Linear)][-1]
            last.weight.zero_()
            last.bias.zero_()
            policy.actor_target.load_state_dict(policy.actor.state_dict())
        else:
            raise TypeError(f"zero_mean_head: unsupported policy {type(policy).__name__} (PPO, SAC or TD3)")


#: Parameter-name prefixes of an ``ActorCriticPolicy``'s critic (everything else is the actor).
_CRITIC_PREFIXES = ("mlp_extractor.value_net.", "value_net.", "vf_features_extractor.")


def actor_parameters(model: BaseAlgorithm) -> List[torch.nn.Parameter]:
    """The parameters that move the policy: PPO's policy MLP, ``action_net`` and
    ``log_std`` (not the value MLP or head); SAC's and TD3's actor."""
    policy = model.policy
    if isinstance(policy, ActorCriticPolicy):
        return [p for n, p in policy.named_parameters() if not n.startswith(_CRITIC_PREFIXES)]
    if isinstance(policy, (SACPolicy, TD3Policy)):
        return list(policy.actor.parameters())
    raise TypeError(f"actor_parameters: unsupported policy {type(policy).__name__} (PPO, SAC or TD3)")


class ValueWarmup(BaseCallback):
    """A value-only warm-up: every update made while ``num_timesteps <= steps`` trains the
    critic alone. The actor's parameters ([`actor_parameters`][ddmr_env.sb3_training.actor_parameters]) stop taking gradients
    (``requires_grad=False``: no gradient, so Adam leaves them exactly as they are) and
    take them again from the first update past ``steps``. Updates follow rollout ends
    (PPO: every ``n_steps × num_envs`` steps; SAC/TD3: every ``train_freq``), where the
    switch is checked. A resumed run applies the same rule to its step count."""

    def __init__(self, steps: int, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.steps = steps
        self.frozen: Optional[bool] = None

    def _apply(self) -> None:
        frozen = self.model.num_timesteps <= self.steps
        if frozen != self.frozen:
            for p in actor_parameters(self.model):
                p.requires_grad_(not frozen)
            if self.verbose >= 1 and self.frozen is not None:
                print(f"step {self.model.num_timesteps}: value warm-up over, the actor trains")
            self.frozen = frozen

    def _on_training_start(self) -> None:
        self._apply()

    def _on_rollout_end(self) -> None:
        self._apply()

    def _on_step(self) -> bool:
        return True


# --- action wrappers -----------------------------------------------------------------


class BoundedActions(VecEnvWrapper):
    """Narrows the agent's action box to [−bound, bound] (``bound`` ≤ 1, the env's own box):
    in gains mode a bound on the residual of K = K0 ⊙ 10^a, in decades. The agent sees the
    narrower box, so SB3 clips PPO's Gaussian actions to it and squashes SAC's and TD3's
    tanh into it, and a saved model keeps it: ``model.predict`` returns actions inside
    it wherever the model runs (``ddmr_env.evaluate``, ``training/evaluate.py``, the
    exported ``policy.json``'s ``action.low``/``high``), with no wrapper at evaluation.
    Actions reaching this wrapper are clipped to the box as well."""

    def __init__(self, venv: VecEnv, bound: float) -> None:
        space = venv.action_space
        if not isinstance(space, spaces.Box):
            raise TypeError(f"BoundedActions needs a Box action space, not {space}")
        if not (0.0 < bound <= 1.0):
            raise ValueError(f"the residual bound must lie in (0, 1] (the env's box), got {bound}")
        self.bound = float(bound)
        super().__init__(venv, action_space=spaces.Box(-self.bound, self.bound, space.shape, np.float32))

    def reset(self) -> VecEnvObs:
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(np.clip(actions, -self.bound, self.bound))

    def step_wait(self) -> VecEnvStepReturn:
        return self.venv.step_wait()


class ActionRatePenalty(VecEnvWrapper):
    """Adds −``weight`` · ‖a_t − a_{t−1}‖² to each env's reward (a_{−1} = 0 at every
    reset, as the env's own smoothness term): in gains mode a penalty on the rate of the
    log-gains [decades² per control step], whatever the ``reward_mode``. The action is
    the one clipped into this wrapper's box, i.e. what the env applies. The evaluation's
    ``return`` metric is the env's and does not include it."""

    def __init__(self, venv: VecEnv, weight: float) -> None:
        if not (weight >= 0.0 and math.isfinite(weight)):
            raise ValueError(f"the action-rate penalty weight must be finite and >= 0, got {weight}")
        space = venv.action_space
        if not isinstance(space, spaces.Box):
            raise TypeError(f"ActionRatePenalty needs a Box action space, not {space}")
        super().__init__(venv)
        self.weight = float(weight)
        self._low, self._high = space.low, space.high
        self._prev = np.zeros((venv.num_envs,) + space.shape, np.float64)
        self._actions = self._prev.copy()

    def reset(self) -> VecEnvObs:
        self._prev[:] = 0.0
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.clip(np.asarray(actions, np.float64).reshape(self._prev.shape), self._low, self._high)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, reward, dones, infos = self.venv.step_wait()
        flat = (self._actions - self._prev).reshape(len(self._prev), -1)
        penalty = self.weight * np.sum(flat * flat, axis=1)
        self._prev = self._actions.copy()
        self._prev[np.asarray(dones, bool)] = 0.0
        return obs, (reward - penalty).astype(reward.dtype), dones, infos
