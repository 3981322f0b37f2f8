"""PPO on DDMRFault-v0 with RLlib (new API stack): env runners on local Ray or a cluster.

    pip install -e ".[rllib]"                      # ray[rllib,tune] (brings torch)
    python training/rllib_ppo.py --smoke           # tiny budget: checks the set-up
    python training/rllib_ppo.py --num-env-runners 4 --iterations 200
    python training/rllib_ppo.py --address auto --num-env-runners 64   # an existing cluster
    python training/rllib_ppo.py --resume runs/rllib_ppo__0__1765555555 --iterations 400

For training that outgrows one machine: the same env (``gymnasium.make("DDMRFault-v0",
**env_config)`` inside every env runner) and, at the end, the same evaluation as every
other method in the project (``ddmr_env.evaluate`` of the deterministic policy over a
frozen suite, ``validation`` by default).

cleanrl-style: one ``Args`` dataclass (every field is a flag). ``--address`` None starts
a new local Ray with ``num_cpus = os.cpu_count()``; ``--address auto`` (or
``head-host:6379``) joins an existing cluster (``ray start --head`` / ``ray start
--address ...``), whose nodes must all have ``ddmr_env`` installed in the same Python
environment (it is a compiled extension: install the wheel on every node). The env is
registered with ``ray.tune.registry.register_env`` under ``ENV_NAME``; its creator
imports ``ddmr_env`` itself, so a remote worker that never imported it can build the env,
and gives every (env runner, sub-env) pair its own scenario stream (``make_env_creator``).

The run folder (``--out``, default ``runs/rllib_ppo__{seed}__{time}``) holds
``config.json`` (the resolved ``Args``), ``checkpoint/`` (``Algorithm.save_to_path``:
the whole algorithm, every ``--checkpoint-every`` iterations and at the end),
``progress.jsonl`` (one line of RLlib results per iteration), ``eval.json`` (the
``ddmr_env.evaluate`` result, NaN → null) and ``result.json`` (iterations, timesteps,
RLlib's episode return mean, the eval aggregate means). ``--resume RUN_DIR`` rebuilds the
algorithm from RUN_DIR's config.json (flags given on the command line override it, e.g.
``--iterations``, ``--address``, ``--num-env-runners``), restores ``RUN_DIR/checkpoint``
and trains on to ``--iterations`` in total, reseeded so that the env runners draw fresh
scenarios (RLlib checkpoints hold no env RNG state).

The policy alone: ``load_policy(RUN_DIR)`` returns a callable obs → action (the RLModule
of the checkpoint, ``forward_inference``, deterministic), e.g.
``ddmr_env.evaluate(load_policy(run), suite="test", action_mode="gains")``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from typing import Annotated, Any, Dict, List, Literal, Optional

import numpy as np
import tyro

from ddmr_env._optional import missing

#: The name under which the env is registered with Ray Tune's registry.
ENV_NAME = "ddmr_fault_rllib"
#: Sub-folder of the run folder with the algorithm checkpoint.
CHECKPOINT = "checkpoint"
#: This script's record inside the checkpoint: iterations and env steps at the save.
META = "ddmr_meta.json"
#: A run resumed at iteration i seeds RLlib with seed + i * RESUME_SEED_STRIDE.
RESUME_SEED_STRIDE = 1_000_003
#: Fields that ``--smoke`` sets unless given on the command line: 1 iteration of one
#: 400-step episode, sampled in the driver (no env-runner actor), 2 epochs.
SMOKE = dict(iterations=1, train_batch_size=400, minibatch_size=200, num_epochs=2, num_env_runners=0)


@dataclass
class Args:
    address: Optional[str] = None
    """Ray cluster to join ("auto", "head-host:6379"); None: start a new local Ray with num_cpus = os.cpu_count()"""
    num_cpus: Optional[int] = None
    """CPUs of the local Ray (None: os.cpu_count()); ignored with --address"""
    num_env_runners: int = 1
    """env-runner actors sampling in parallel (0: sample in the driver)"""
    num_envs_per_env_runner: int = 1
    """envs stepped together (gymnasium SyncVectorEnv) inside each env runner"""
    num_learners: int = 0
    """learner actors (0: the learner runs in the driver; >1: data-parallel updates, e.g. one per GPU)"""
    num_gpus_per_learner: float = 0.0
    """GPUs of each learner (0: CPU)"""
    iterations: int = 100
    """training iterations in total (algo.train() calls; a resumed run trains on to this number)"""
    train_batch_size: int = 4000
    """env steps sampled per iteration (over all env runners; split evenly over the learners)"""
    minibatch_size: int = 128
    """SGD minibatch size"""
    num_epochs: int = 10
    """passes over each train batch"""
    lr: float = 3e-4
    """Adam step size"""
    gamma: float = 0.98
    """discount"""
    lambda_: Annotated[float, tyro.conf.arg(name="lambda")] = 0.95
    """GAE lambda"""
    clip_param: float = 0.2
    """PPO clipping parameter"""
    entropy_coeff: float = 0.0
    """entropy bonus"""
    net_arch: List[int] = field(default_factory=lambda: [64, 64])
    """hidden layers of the policy and value networks (fcnet_hiddens)"""
    seed: int = 0
    """seeds RLlib (torch, the env runners' envs)"""
    action_mode: Literal["gains", "torques"] = "gains"
    """gains | torques"""
    inner_controller: str = "asmc"
    """asmc | smc | pid: the velocity loop under the gains"""
    scenario: str = "random"
    """training scenarios: random (docs/env.md's training distribution), paper, nominal, ood"""
    out: Optional[str] = None
    """run folder (None: runs/rllib_ppo__{seed}__{time})"""
    checkpoint_every: int = 10
    """save the checkpoint every this many iterations (0: only at the end)"""
    eval_suite: str = "validation"
    """frozen suite for the final evaluation: paper | test | validation | ood | a suite JSON path"""
    eval_episodes: Optional[int] = None
    """evaluate only the first N entries of --eval-suite (None: all)"""
    resume: Optional[str] = None
    """a run folder to continue from its checkpoint (its config.json, overridden by the given flags)"""
    smoke: bool = False
    """tiny budget to check the set-up: 1 iteration of 400 env steps, no env-runner actor (given flags win)"""


def parse_args(argv: Optional[List[str]] = None) -> Args:
    """Flags → Args (tyro). ``--smoke`` fills SMOKE's fields not given; ``--resume`` starts
    from the run's config.json and applies only the flags given."""
    argv = sys.argv[1:] if argv is None else list(argv)

    def cli(default: Args) -> Args:
        return tyro.cli(Args, args=argv, default=default, description=__doc__.splitlines()[0])

    first = cli(Args())
    base = Args()
    if first.resume:
        path = os.path.join(first.resume, "config.json")
        if not os.path.exists(path):
            raise SystemExit(f"--resume {first.resume}: no config.json there (not a run folder of this script)")
        with open(path) as f:
            saved = json.load(f)
        known = {f.name for f in dataclasses.fields(Args)}
        base = dataclasses.replace(Args(**{k: v for k, v in saved.items() if k in known}), smoke=False)
    if first.smoke:
        base = dataclasses.replace(base, **SMOKE)
    # The given flags win over the resumed config and the smoke budget.
    args = cli(base) if first.resume or first.smoke else first
    if first.resume:
        args = dataclasses.replace(args, out=first.resume)
    if args.iterations < 1 or args.train_batch_size < 1 or args.num_env_runners < 0:
        raise SystemExit("--iterations and --train-batch-size must be >= 1, --num-env-runners >= 0")
    return args


# --- env ------------------------------------------------------------------------------


def env_config(args: Args) -> dict:
    """The gym kwargs every env runner passes to ``gymnasium.make("DDMRFault-v0", ...)``."""
    return dict(action_mode=args.action_mode, inner_controller=args.inner_controller, scenario=args.scenario)


def eval_env_kwargs(cfg: dict) -> dict:
    """The env kwargs of ``ddmr_env.evaluate`` (the suite sets the scenario)."""
    return {k: v for k, v in cfg.items() if k != "scenario"}


def make_env_creator():
    """The creator handed to ``register_env``: ``env_config`` → ``gym.make("DDMRFault-v0",
    **env_config)`` (with the registered 400-step TimeLimit).

    A nested function on purpose: cloudpickle ships it by value, so a remote worker
    needs neither this script nor its module name, only ``ddmr_env`` (imported inside).

    RLlib seeds sub-env j of env runner w with ``seed + w + j``, so with several envs
    per runner two runners would replay the same scenario stream (runner 1 env 1 and
    runner 2 env 0 both get seed + 2). The env's ``reset(seed)`` therefore receives
    ``SeedSequence([seed, w])`` instead: distinct for every (runner, env) pair."""

    def create_ddmr_env(config):
        import gymnasium as gym
        import numpy as np

        import ddmr_env  # noqa: F401  (registers DDMRFault-v0 in this, possibly remote, process)

        class DistinctSeeds(gym.Wrapper):
            def __init__(self, env, worker_index):
                super().__init__(env)
                self.worker_index = worker_index

            def reset(self, *, seed=None, options=None):
                if seed is not None:
                    seed = int(np.random.SeedSequence([int(seed), self.worker_index]).generate_state(1, np.uint32)[0])
                return self.env.reset(seed=seed, options=options)

        env = gym.make("DDMRFault-v0", **dict(config))
        return DistinctSeeds(env, int(getattr(config, "worker_index", 0) or 0))

    return create_ddmr_env


# --- RLlib ----------------------------------------------------------------------------


def init_ray(args: Args) -> bool:
    """Starts (or joins) Ray; returns whether this call started it (then main shuts it down)."""
    import ray

    if ray.is_initialized():
        return False
    kw: Dict[str, Any] = dict(include_dashboard=False, logging_level="WARNING")
    if args.address:
        ray.init(address=args.address, **kw)
    else:
        # "local": always a new single-node Ray, even if `ray start` left a cluster address
        # behind (plain ray.init() would join that and then refuse num_cpus).
        ray.init(address="local", num_cpus=args.num_cpus or os.cpu_count(), **kw)
    return True


def build_config(args: Args, seed: Optional[int] = None):
    """The PPOConfig (new API stack: RLModule, Learner, EnvRunner, ConnectorV2);
    ``seed`` overrides ``args.seed`` (a resumed run draws fresh scenarios)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    per_learner = math.ceil(args.train_batch_size / max(1, args.num_learners))
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=env_config(args))
        .framework("torch")
        .env_runners(
            num_env_runners=args.num_env_runners,
            num_envs_per_env_runner=args.num_envs_per_env_runner,
            rollout_fragment_length="auto",
        )
        .learners(num_learners=args.num_learners, num_gpus_per_learner=args.num_gpus_per_learner)
        .training(
            train_batch_size_per_learner=per_learner,
            minibatch_size=min(args.minibatch_size, per_learner),
            num_epochs=args.num_epochs,
            lr=args.lr,
            gamma=args.gamma,
            lambda_=args.lambda_,
            clip_param=args.clip_param,
            entropy_coeff=args.entropy_coeff,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=list(args.net_arch), fcnet_activation="tanh"))
        .debugging(seed=args.seed if seed is None else seed)
    )


def save_checkpoint(algo, run_dir: str, meta: dict) -> str:
    """``algo.save_to_path`` into RUN_DIR/checkpoint, plus ``meta`` as ``META`` in it
    (written aside, then swapped in, so an interruption never leaves a half-written
    checkpoint)."""
    final = os.path.join(run_dir, CHECKPOINT)
    tmp = final + ".tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    algo.save_to_path(tmp)
    write_json(os.path.join(tmp, META), meta)
    if os.path.exists(final):
        old = final + ".old"
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, final)
    return final


def complete_checkpoint(run_dir: str) -> Optional[str]:
    """The run's latest complete checkpoint folder (it holds ``META``, written after the
    checkpoint itself), or None. ``save_checkpoint`` swaps a new checkpoint in through
    ``checkpoint.tmp`` and ``checkpoint.old``: a kill between the two renames leaves the
    new one in ``.tmp`` and the previous one in ``.old``. The folders skipped are printed
    with why."""
    final = os.path.join(run_dir, CHECKPOINT)
    for path in (final, final + ".tmp", final + ".old"):
        if os.path.exists(os.path.join(path, META)):
            return path
        if os.path.isdir(path):
            print(f"skipping checkpoint {path}: no {META} in it (its save did not finish)", flush=True)
    return None


def module_path(checkpoint: str) -> str:
    """The RLModule inside an algorithm checkpoint."""
    from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_LEARNER_GROUP, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID

    return os.path.join(checkpoint, COMPONENT_LEARNER_GROUP, COMPONENT_LEARNER, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID)


def restore(algo, checkpoint: str) -> None:
    """``algo.restore_from_path`` and make sure the remote env runners sample with the
    restored weights.

    RLlib 2.61 allows one in-flight ``set_state`` request per env runner: the weight
    broadcast of ``restore_from_path`` is silently dropped when its connector-state
    broadcast is still in flight, and the first iteration after a resume then samples
    with the freshly initialised policy. So: wait for those requests, broadcast the
    weights again, and check env runner 1 against the learner."""
    import torch

    from ray.rllib.core import COMPONENT_RL_MODULE, DEFAULT_MODULE_ID

    algo.restore_from_path(checkpoint)
    group = algo.env_runner_group
    if group is None or group.num_remote_env_runners() == 0:
        return
    group.sync_weights(from_worker_or_learner_group=algo.learner_group, inference_only=True, timeout_seconds=120.0)
    want = algo.learner_group.get_weights(module_ids=[DEFAULT_MODULE_ID])[DEFAULT_MODULE_ID]
    got = group.foreach_env_runner(
        lambda er: er.get_state(components=COMPONENT_RL_MODULE, inference_only=True),
        remote_worker_ids=[1],
        local_env_runner=False,
    )[0][COMPONENT_RL_MODULE]
    got = got.get(DEFAULT_MODULE_ID, got)  # a MultiRLModule's state is keyed by module id

    def arr(x):
        return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)

    for k, v in got.items():
        if not np.array_equal(arr(v), arr(want[k])):
            raise RuntimeError(f"env runner 1 did not receive the restored weights ({k})")


class RLlibPolicy:
    """obs → action of an RLlib RLModule: ``forward_inference``, the deterministic action
    of its action distribution (the Gaussian's mean), unsquashed into the action box and
    clipped as RLlib's module-to-env connector does (``normalize_actions``)."""

    def __init__(self, module):
        import torch

        from ray.rllib.core import Columns
        from ray.rllib.utils.spaces.space_utils import unsquash_action

        self.module, self._torch, self._key, self._unsquash = module, torch, Columns.ACTION_DIST_INPUTS, unsquash_action
        self.module.eval()
        self._dist = module.get_inference_action_dist_cls()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        torch = self._torch
        with torch.no_grad():
            batch = {"obs": torch.as_tensor(np.asarray(obs, np.float32)[None])}
            logits = self.module.forward_inference(batch)[self._key]
            a = self._dist.from_logits(logits).to_deterministic().sample()[0].cpu().numpy()
        return self._unsquash(a.astype(np.float64), self.module.action_space)


def load_policy(run_dir_or_checkpoint: str) -> RLlibPolicy:
    """The deterministic policy of a run folder (or of an algorithm checkpoint)."""
    from ray.rllib.core.rl_module.rl_module import RLModule

    ckpt = run_dir_or_checkpoint
    if os.path.isdir(os.path.join(ckpt, CHECKPOINT)):
        ckpt = os.path.join(ckpt, CHECKPOINT)
    return RLlibPolicy(RLModule.from_checkpoint(module_path(os.path.abspath(ckpt))))


# --- results --------------------------------------------------------------------------


def json_safe(x: Any) -> Any:
    """Nested data → JSON: NaN/inf → None, numpy scalars and arrays → Python."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)


def write_json(path: str, obj: Any) -> None:
    from ddmr_env._atomic import write_text

    write_text(path, json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n")


def _get(d: dict, *keys, default=None):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def rllib_summary(result: dict) -> dict:
    """Iterations, timesteps and episode statistics from an ``algo.train()`` result."""
    from ray.rllib.utils.metrics import (
        ENV_RUNNER_RESULTS,
        EPISODE_LEN_MEAN,
        EPISODE_RETURN_MEAN,
        NUM_ENV_STEPS_SAMPLED_LIFETIME,
        NUM_EPISODES_LIFETIME,
    )

    env = result.get(ENV_RUNNER_RESULTS, {})
    steps = result.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, _get(env, NUM_ENV_STEPS_SAMPLED_LIFETIME, default=0))
    return dict(
        iterations=int(result.get("training_iteration", 0)),
        timesteps=int(steps or 0),
        episodes=int(_get(env, NUM_EPISODES_LIFETIME, default=0) or 0),
        episode_return_mean=_get(env, EPISODE_RETURN_MEAN),
        episode_len_mean=_get(env, EPISODE_LEN_MEAN),
    )


def evaluate_policy(policy, args: Args, cfg: dict) -> dict:
    """``ddmr_env.evaluate`` of the policy on ``--eval-suite`` (first ``--eval-episodes``)."""
    import ddmr_env
    from ddmr_env import load_suite

    suite: Any = args.eval_suite
    if args.eval_episodes is not None:
        suite = load_suite(args.eval_suite)[: args.eval_episodes]
    out = ddmr_env.evaluate(policy, suite=suite, progress=False, **eval_env_kwargs(cfg))
    if args.eval_episodes is not None:
        out["suite"] = f"{args.eval_suite}[:{args.eval_episodes}]"
    return out


# --- main -----------------------------------------------------------------------------


def main(argv: Optional[List[str]] = None) -> dict:
    """Trains, checkpoints, evaluates; returns result.json's content."""
    args = parse_args(argv)
    run_dir = os.path.abspath(args.out or os.path.join("runs", f"rllib_ppo__{args.seed}__{int(time.time())}"))
    ckpt_dir = os.path.join(run_dir, CHECKPOINT)
    meta: dict = dict(iterations=0, timesteps=0, seed=args.seed)
    if args.resume:
        found = complete_checkpoint(run_dir)
        if found is None:
            raise SystemExit(f"--resume {args.resume}: no {CHECKPOINT}/{META} in it (no complete checkpoint saved yet)")
        ckpt_dir = found
        with open(os.path.join(ckpt_dir, META)) as f:
            meta = json.load(f)
    os.makedirs(run_dir, exist_ok=True)
    write_json(os.path.join(run_dir, "config.json"), dataclasses.asdict(args))

    try:
        import ray
        import torch
        from ray.tune.registry import register_env
    except ImportError as e:
        raise missing("Ray RLlib and torch", "rllib", "training/rllib_ppo.py") from e

    t0 = time.time()
    started = init_ray(args)
    try:
        register_env(ENV_NAME, make_env_creator())
        cfg = env_config(args)
        # A resumed run reseeds RLlib, so that its env runners draw fresh scenarios rather
        # than replaying the start of the run (RLlib's checkpoints hold no env RNG state).
        seed = args.seed + RESUME_SEED_STRIDE * int(meta["iterations"])
        algo = build_config(args, seed=seed).build_algo()
        if args.resume:
            restore(algo, ckpt_dir)
            print(f"resumed {run_dir} at iteration {algo.iteration} ({meta['timesteps']} env steps)")
        s = dict(meta, episodes=None, episode_return_mean=None, episode_len_mean=None)

        def save() -> str:
            return save_checkpoint(algo, run_dir, dict(iterations=s["iterations"], timesteps=s["timesteps"], seed=seed))

        with open(os.path.join(run_dir, "progress.jsonl"), "a") as progress:
            while algo.iteration < args.iterations:
                result = algo.train()
                s = rllib_summary(result)
                progress.write(json.dumps(json_safe(dict(s, time_total_s=result.get("time_total_s")))) + "\n")
                progress.flush()
                ret = s["episode_return_mean"]
                print(
                    f"iter {s['iterations']:4d}  steps {s['timesteps']:9d}  "
                    f"return {'-' if ret is None or not math.isfinite(ret) else f'{ret:9.2f}'}"
                )
                if args.checkpoint_every and s["iterations"] % args.checkpoint_every == 0:
                    save()
        if algo.iteration == meta["iterations"] and args.resume:
            print(f"already at iteration {algo.iteration} >= --iterations {args.iterations}: evaluating only")
        ckpt = save()
        algo.stop()
        train_s = time.time() - t0

        torch.set_num_threads(1)
        t1 = time.time()
        ev = evaluate_policy(load_policy(ckpt), args, cfg)
        eval_s = time.time() - t1
        write_json(os.path.join(run_dir, "eval.json"), ev)
        agg = ev["aggregate"]
        out = dict(
            s,
            checkpoint=ckpt,
            eval_suite=ev["suite"],
            eval_episodes=len(ev["episodes"]),
            eval={k: v["mean"] for k, v in agg.items() if isinstance(v, dict) and "mean" in v},
            eval_diverged=agg["diverged"],
            train_seconds=train_s,
            eval_seconds=eval_s,
            ray_address=args.address or "local",
            versions=dict(
                ray=ray.__version__,
                gymnasium=__import__("gymnasium").__version__,
                ddmr_env=__import__("ddmr_env").__version__,
                torch=torch.__version__,
            ),
        )
        write_json(os.path.join(run_dir, "result.json"), out)
        e = out["eval"]
        print(
            f"{run_dir}\n  {out['iterations']} iterations, {out['timesteps']} env steps, "
            f"RLlib episode return mean {out['episode_return_mean']}\n"
            f"  eval on {out['eval_suite']} ({out['eval_episodes']} episodes): rmse_position {e['rmse_position']:.4f} m, "
            f"score {e['score']:.4f}, return {e['return']:.2f}, diverged {agg['diverged']['count']}/{agg['diverged']['n']}\n"
            f"  train {train_s:.1f} s, eval {eval_s:.1f} s"
        )
        return json_safe(out)
    finally:
        if started:
            ray.shutdown()


if __name__ == "__main__":
    main()
