"""Distil the privileged teacher into a fair student: behaviour cloning of the oracle's
gain schedules (``ddmr_env.planners``, gains mode) into an SB3 PPO policy that reads only
the fair observation with a longer diagnostic history.

    python training/distill.py --out runs/distill/s0 --seed 0           # about 25 min on 2 cores
    python training/distill.py --out runs/distill/s0 --seed 0 --episodes 8 --epochs 5   # a smoke run
    python training/train.py --init-from runs/distill/s0 ...             # then fine-tune with PPO

1. **Teacher episodes.** ``--episodes`` scenarios drawn from the training sampler
   (``--sampler``, draw and reset seeds ``--seed-start + i``: disjoint from every frozen
   suite, whose seeds start at 1 000 000) are planned by the gains-mode oracle around
   the tuned gains of ``--inner-controller`` (its hindsight included). The oracle is
   privileged: it knows the fault, the disturbance and the future sensor noise. Cached
   in ``OUT/teacher.json`` (rerunning skips it when the settings match).
2. **Observations.** Each episode's applied actions are replayed through a plain
   ``DDMRFaultEnv`` with the student's observation (``--obs-history`` diagnostic frames,
   10 = 0.5 s at the default control period; no fault channel); the replay must score
   exactly what the planner reported (checked), so every (observation, action) pair is
   one the teacher took in that state.
3. **Regression.** A PPO ``MlpPolicy`` (``--net-arch``) with a ``VecNormalize`` whose
   observation statistics are the dataset's; its actor (mean head) is fitted to the
   teacher's actions by mean squared error (Adam, ``--epochs`` over the dataset, 10 % of
   the episodes held out for the validation loss), its log-std set to ``--log-std``. The
   value net is left untrained (a PPO fine-tune warms it up first, ``train.py
   --value-warmup-steps``).
4. **Selection and output.** The student after each epoch is evaluated on the frozen
   ``validation`` suite (deterministic, the score the leaderboard ranks); the best epoch
   is saved as ``OUT/model.zip`` + ``OUT/vecnormalize.pkl`` + ``OUT/config.json``
   (readable by ``training/evaluate.py --models OUT/model.zip`` and ``train.py
   --init-from OUT``), with ``OUT/history.json`` (per epoch: train and held-out loss,
   validation score).
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
import tyro

from ddmr_env._atomic import atomic_open, atomic_path, write_json
from ddmr_env._optional import missing

HERE = os.path.dirname(os.path.abspath(__file__))


@dataclass
class Args:
    out: str = "runs/distill/s0"
    """output folder (teacher cache, student, history)"""
    seed: int = 0
    """seeds torch and the held-out split"""
    episodes: int = 96
    """teacher episodes"""
    sampler: str = "broad"
    """scenario sampler of the teacher episodes (broad: every fault kind, as the shipped PPO trained on)"""
    seed_start: int = 10_000_000
    """draw and reset seed of teacher episode 0 (disjoint from the frozen suites)"""
    inner_controller: str = "smc"
    """the velocity loop under the gains (smc: the best classical row on test and ood)"""
    obs_history: int = 10
    """the student's diagnostic frames (10 = 0.5 s)"""
    episode_seconds: float = 20.0
    """episode length [s]"""
    planner_samples: int = 8
    """the teacher's samples per iteration"""
    planner_iterations: int = 2
    """the teacher's refinement iterations"""
    net_arch: List[int] = field(default_factory=lambda: [64, 64])
    """hidden layers of the student's policy and value networks"""
    epochs: int = 30
    """passes over the dataset"""
    batch_size: int = 256
    """regression minibatch"""
    learning_rate: float = 1e-3
    """Adam step size of the regression"""
    log_std: float = -2.0
    """the student's log-std (for a PPO fine-tune; evaluation is deterministic)"""
    validation_entries: int = 20
    """entries of the frozen validation suite that select the epoch"""
    num_threads: int = 0
    """teacher episodes planned at once (0: the CPUs)"""


def parse_args(argv: Optional[Sequence[str]] = None) -> Args:
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


def env_kwargs(args: Args) -> Dict[str, Any]:
    from ddmr_env.baselines import tuned_gains

    return dict(
        action_mode="gains",
        inner_controller=args.inner_controller,
        episode_seconds=args.episode_seconds,
        obs_history=args.obs_history,
        core_config={"k0": list(tuned_gains(args.inner_controller))},
    )


def teacher(args: Args) -> List[Dict[str, Any]]:
    """The oracle's episodes (entry, score, actions), from the cache when it matches."""
    import ddmr_env
    from ddmr_env import _core

    settings = dict(
        {k: v for k, v in asdict(args).items() if k in ("episodes", "sampler", "seed_start", "inner_controller")},
        episode_seconds=args.episode_seconds,
        planner_samples=args.planner_samples,
        planner_iterations=args.planner_iterations,
        ddmr_env=ddmr_env.__version__,
    )
    path = os.path.join(args.out, "teacher.json")
    if os.path.exists(path):
        with open(path) as f:
            d = json.load(f)
        if d["settings"] == settings:
            return d["episodes"]
    entries = [
        {
            "name": f"teach-{i:04d}",
            "seed": args.seed_start + i,
            "scenario": _core.sample_scenario(args.sampler, args.seed_start + i),
        }
        for i in range(args.episodes)
    ]
    t0 = time.time()
    r = ddmr_env.evaluate(
        "oracle",
        suite=entries,
        action_mode="gains",
        inner_controller=args.inner_controller,
        episode_seconds=args.episode_seconds,
        planner_samples=args.planner_samples,
        planner_iterations=args.planner_iterations,
        num_threads=args.num_threads or None,
        progress=sys.stderr.isatty(),
        return_actions=True,
    )
    eps = [
        {"entry": e, "score": m["score"], "actions": np.asarray(m["actions"]).tolist()}
        for e, m in zip(entries, r["episodes"])
    ]
    os.makedirs(args.out, exist_ok=True)
    write_json(path, {"settings": settings, "wall_seconds": time.time() - t0, "episodes": eps})
    print(
        f"teacher: {len(eps)} oracle episodes in {time.time() - t0:.0f} s, mean score {np.mean([e['score'] for e in eps]):.4f}"
    )
    return eps


def replay(args: Args, ep: Dict[str, Any]) -> np.ndarray:
    """The student's observation before each of the teacher's actions (steps × obs_dim);
    raises if the replay does not score what the planner reported."""
    import ddmr_env
    from ddmr_env.scenario import Scenario

    env = ddmr_env.DDMRFaultEnv(scenario="paper", **env_kwargs(args))
    obs, _ = env.reset(seed=ep["entry"]["seed"], options={"scenario": Scenario.from_dict(ep["entry"]["scenario"])})
    out = []
    for a in ep["actions"]:
        out.append(obs)
        obs, _, term, trunc, _ = env.step(np.asarray(a, np.float64))  # type: ignore[arg-type]
        if term or trunc:
            break
    score = env.metrics()["score"]
    if len(out) != len(ep["actions"]) or abs(score - ep["score"]) > 1e-9 * max(1.0, abs(ep["score"])):
        raise RuntimeError(
            f"{ep['entry']['name']}: the replay scored {score} over {len(out)} steps, the planner "
            f"{ep['score']} over {len(ep['actions'])}: the student's env is not the teacher's episode"
        )
    return np.asarray(out, np.float64)


def main(argv: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    args = parse_args(argv)
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecNormalize
    except ImportError as e:
        raise missing("stable-baselines3 and torch", "sb3", "training/distill.py") from e

    import ddmr_env
    from ddmr_env.sb3 import DDMRVecEnv
    from ddmr_env.suites import load_suite

    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    eps = teacher(args)
    obs = [replay(args, e) for e in eps]
    acts = [np.clip(np.asarray(e["actions"], np.float64), -1.0, 1.0) for e in eps]
    rng = np.random.default_rng(args.seed)
    order = rng.permutation(len(eps))
    n_hold = max(1, len(eps) // 10) if len(eps) > 1 else 0
    hold, train = order[:n_hold], order[n_hold:]
    X = np.concatenate([obs[i] for i in train])
    Y = np.concatenate([acts[i] for i in train])

    venv = VecNormalize(DDMRVecEnv(1, **env_kwargs(args)), norm_obs=True, norm_reward=True, gamma=0.98)
    venv.obs_rms.mean = X.mean(axis=0)
    venv.obs_rms.var = X.var(axis=0)
    venv.obs_rms.count = float(len(X))
    model = PPO(
        "MlpPolicy",
        venv,
        seed=args.seed,
        device="cpu",
        verbose=0,
        policy_kwargs=dict(net_arch=list(args.net_arch), log_std_init=args.log_std),
    )
    policy = model.policy

    def norm(x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(venv.normalize_obs(x.astype(np.float32)), dtype=torch.float32)

    def mean_action(x: torch.Tensor) -> torch.Tensor:
        latent_pi, _ = policy.mlp_extractor(policy.extract_features(x, policy.pi_features_extractor))
        return policy.action_net(latent_pi)

    actor = list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())
    opt = torch.optim.Adam(actor, lr=args.learning_rate)
    Xt, Yt = norm(X), torch.as_tensor(Y, dtype=torch.float32)
    Xh = norm(np.concatenate([obs[i] for i in hold])) if n_hold else Xt[:0]
    Yh = torch.as_tensor(np.concatenate([acts[i] for i in hold]) if n_hold else Y[:0], dtype=torch.float32)
    val = load_suite("validation")[: args.validation_entries]
    kw = env_kwargs(args)
    os.makedirs(args.out, exist_ok=True)
    history: List[Dict[str, Any]] = []
    best = float("inf")
    for epoch in range(1, args.epochs + 1):
        perm = torch.randperm(len(Xt))
        tot = 0.0
        for b in range(0, len(Xt), args.batch_size):
            idx = perm[b : b + args.batch_size]
            loss = torch.mean((mean_action(Xt[idx]) - Yt[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * len(idx)
        with torch.no_grad():
            held = float(torch.mean((mean_action(Xh) - Yh) ** 2)) if n_hold else float("nan")

        def act(o: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return np.clip(mean_action(norm(np.atleast_2d(o))).numpy()[0], -1.0, 1.0)

        r = ddmr_env.evaluate(act, suite=val, progress=False, **kw)
        score = r["aggregate"]["score"]["mean"]
        history.append(
            dict(epoch=epoch, train_loss=tot / len(Xt), held_out_loss=held, validation_score=score,
                 validation_diverged=r["aggregate"]["diverged"]["count"])
        )  # fmt: skip
        print(f"epoch {epoch}: loss {tot / len(Xt):.5f} held-out {held:.5f} validation score {score:.4f}")
        if score < best:
            best = score
            with atomic_path(os.path.join(args.out, "vecnormalize.pkl")) as tmp:
                venv.save(tmp)
            with atomic_open(os.path.join(args.out, "model.zip"), "wb") as f:
                model.save(f)
    config = {
        "args": dict(asdict(args), algo="ppo", action_mode="gains"),
        "env_kwargs": kw,
        "ddmr_env": ddmr_env.__version__,
    }
    write_json(os.path.join(args.out, "config.json"), config, indent=2)
    write_json(
        os.path.join(args.out, "history.json"),
        {"teacher_mean_score": float(np.mean([e["score"] for e in eps])), "epochs": history},
        indent=2,
    )
    print(f"student: best validation score {best:.4f}; {args.out}/model.zip")
    return {"best_validation_score": best, "history": history}


if __name__ == "__main__":
    main(sys.argv[1:])
