"""Train a stable-baselines3 agent (PPO, SAC or TD3) on DDMRFault-v0.

    python training/train.py --algo ppo --action-mode gains --total-timesteps 300000
    python training/train.py --resume runs/DDMRFault-v0__ppo__0__1765555555

cleanrl-style: one ``Args`` dataclass parsed by tyro (every field is a ``--flag``;
``--help`` lists them with their docstrings; the bool flags take a value,
``--observe-fault true``, as ``make train`` and the sweeps pass them), seeding at the top, a
run directory ``runs/{env_id}__{algo}__{seed}__{time}/`` holding ``config.json`` (the
resolved config), ``tb/`` (TensorBoard), ``checkpoints/`` (model, VecNormalize stats and,
for SAC/TD3, the replay buffer every ``checkpoint_freq`` steps), ``best/`` (the checkpoint
with the lowest mean score on the ``validation`` suite, disjoint from ``test``, evaluated
every ``eval_freq`` steps by ``ddmr_env.evaluate`` as the leaderboard evaluates), ``eval/scores.json``
(every validation evaluation: step, mean score, mean return, divergences, per-entry
scores) and the final ``model.zip`` + ``vecnormalize.pkl``. ``--resume RUN_DIR`` continues
from the latest complete checkpoint of RUN_DIR after an interruption, with the same
config, to ``total_timesteps``; it says which later checkpoints it skipped and why.

Every file here is written atomically (``ddmr_env._atomic``: a temporary file in the same
folder, renamed into place when whole), so a full disk or a kill part-way leaves the
previous files and no truncated one.

The residual warm start (docs/env.md "Training aids"): ``--recipe residual-score`` is
``--reward-mode score --k0 tuned --zero-init-head true --log-std-init -2
--value-warmup-steps 50000 --residual-bound 1`` in gains mode; flags given beside it win.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Annotated, List, Optional

from ddmr_env._optional import missing

try:
    import torch
    import tyro
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize
except ImportError as e:
    raise missing("stable-baselines3, torch and tyro", "sb3", "training/train.py") from e

import ddmr_env
from ddmr_env._atomic import atomic_open, atomic_path, copy_file, write_json, write_text
from ddmr_env.baselines import tuned_gains
from ddmr_env.sb3 import DDMRVecEnv
from ddmr_env.sb3_training import (
    ActionRatePenalty,
    BoundedActions,
    ScoreHistory,
    ValidationScoreCallback,
    ValueWarmup,
    zero_mean_head,
)

# checkpoints.py is a library module beside this script (which checkpoints are whole).
_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
from checkpoints import Checkpoint, checkpoint_problem, checkpoints  # noqa: E402

ALGOS = {"ppo": PPO, "sac": SAC, "td3": TD3}

#: Named sets of flags (``--recipe NAME``); a flag given on the command line wins over
#: its recipe value. ``residual-score``: a residual gain schedule that starts as the tuned
#: baseline and learns the ranked objective (docs/env.md "Training aids").
RECIPES = {
    "residual-score": dict(
        action_mode="gains",
        reward_mode="score",
        k0="tuned",
        zero_init_head=True,
        log_std_init=-2.0,
        value_warmup_steps=50_000,
        residual_bound=1.0,
    ),
}

#: A bool flag that takes a value, as this script's flags always have:
#: ``--observe-fault true`` (1/true/yes, any case: True; anything else: False).
Bool = Annotated[
    bool,
    tyro.conf.FlagConversionOff,
    tyro.constructors.PrimitiveConstructorSpec(
        nargs=1,
        metavar="BOOL",
        instance_from_str=lambda args: args[0].lower() in ("1", "true", "yes"),
        is_instance=lambda x: isinstance(x, bool),
        str_from_instance=lambda b: [str(b).lower()],
    ),
]


@dataclass
class Args:
    exp_name: str = "train"
    """a label stored in config.json"""
    env_id: str = "DDMRFault-v0"
    """the Gymnasium id (used in the run directory's name)"""
    algo: str = "ppo"
    """ppo | sac | td3"""
    seed: int = 0
    """seeds torch, the policy and the envs (env i gets seed + i)"""
    total_timesteps: int = 300_000
    """environment steps in total (control steps summed over the envs)"""
    num_envs: int = 8
    """sub-environments of the native DDMRVecEnv"""
    num_threads: int = 1
    """threads of the native batch (1: serial, fastest next to SB3 at a few envs; 0: all cores)"""
    action_mode: str = "gains"
    """gains | torques"""
    inner_controller: str = "asmc"
    """asmc | smc | pid: the velocity loop under the gains"""
    scenario: str = "random"
    """training scenarios: random (the training distribution), broad (every fault kind), paper, nominal"""
    obs_history: int = 0
    """diagnostic frames in the observation (docs/env.md "Observations"; 0: the base observation)"""
    observe_fault: Bool = False
    """privileged: append the fault's k_R, k_L, active (never ranked against fair methods)"""
    k0: str = "paper"
    """the gains at a = 0: paper (K0 = 2, 150, 5), tuned (the shipped tuned gains of
    inner_controller: the agent learns a residual schedule around them) or Kx,Ky,Ktheta"""
    episode_seconds: float = 20.0
    """episode length [s]"""
    control_period: float = 0.05
    """seconds between actions"""
    normalize: Bool = True
    """VecNormalize the observations and rewards (stats saved with every checkpoint)"""
    learning_rate: float = 3e-4
    """optimizer step size"""
    gamma: float = 0.98
    """discount"""
    net_arch: List[int] = field(default_factory=lambda: [64, 64])
    """hidden layers of policy and value networks"""
    n_steps: int = 256
    """PPO: rollout length per env"""
    batch_size: int = 256
    """minibatch size"""
    n_epochs: int = 10
    """PPO: epochs per rollout"""
    ent_coef: float = 0.0
    """PPO: entropy bonus"""
    log_std_init: float = -1.0
    """PPO: initial log std of the Gaussian policy (−1: std 0.37 in the [−1, 1] action box); SAC:
    only with --zero-init-head true, which sets the actor's log-std layer to it (SB3's SAC
    ignores log_std_init without gSDE)"""
    clip_range: float = 0.2
    """PPO: clipping parameter"""
    target_kl: Optional[float] = None
    """PPO: stop an update early past this KL (None: never)"""
    buffer_size: int = 300_000
    """SAC/TD3: replay buffer size"""
    learning_starts: int = 5_000
    """SAC/TD3: steps before learning"""
    reward_mode: str = "shaped"
    """shaped | score: the env's reward (score: minus the increments of the episode score, so the
    return is −score + S0; docs/env.md "Reward")"""
    eval_freq: int = 50_000
    """evaluate the validation score every this many env steps and keep the lowest-scoring
    checkpoint in best/ (0: never)"""
    eval_entries: int = 0
    """validation entries per evaluation (0: all 20 of `validation`; N: its first N)"""
    zero_init_head: Bool = False
    """residual warm start: zero the last layer of the policy's mean, so that the untrained
    policy's deterministic action is a = 0 (with --k0 tuned: exactly the tuned baseline)"""
    value_warmup_steps: int = 0
    """value-only warm-up: updates made at ≤ this many env steps train the critic alone, the
    actor frozen (0: off)"""
    residual_bound: float = 1.0
    """gains mode: the agent's action box [−b, b], b in decades of K/K0 (1: the env's own box,
    K ∈ [K0/10, 10 K0]; 0.5: K ∈ [K0/3.16, 3.16 K0])"""
    action_rate_penalty: float = 0.0
    """training reward − λ‖a_t − a_{t−1}‖² (gains mode: decades² per control step), any
    reward mode; not in the evaluation's return (0: off)"""
    recipe: Optional[str] = None
    """a named set of the flags above (residual-score: gains, --reward-mode score, --k0 tuned,
    --zero-init-head true, --log-std-init -2, --value-warmup-steps 50000, --residual-bound 1);
    flags given on the command line win"""
    checkpoint_freq: int = 25_000
    """checkpoint every this many env steps"""
    runs_dir: str = "runs"
    """where run directories go"""
    run_name: Optional[str] = None
    """override the run directory name"""
    resume: Optional[str] = None
    """a run directory to continue from its latest complete checkpoint (later incomplete ones are skipped, each with a line saying why)"""
    torch_threads: int = 1
    """torch CPU threads (1 leaves the other core to the simulation)"""
    progress_bar: Bool = True
    """SB3's progress bar (tqdm/rich)"""
    export: Optional[str] = None
    """after training, copy the best validation model, its VecNormalize stats and the
    config into this directory (how training/models/ppo_gains was made)"""


def _given(argv, name: str) -> bool:
    """Whether the field ``name`` was given as a flag in ``argv``."""
    flag = "--" + name.replace("_", "-")
    return any(x == flag or x.startswith(flag + "=") for x in argv)


def parse_args(argv=None) -> Args:
    """``Args`` from the command line (tyro; every field is a ``--flag``), with ``--recipe``'s
    values for the flags not given."""
    args = tyro.cli(Args, args=argv, description=__doc__.splitlines()[0])
    if args.recipe is None:
        return args
    if args.recipe not in RECIPES:
        raise SystemExit(f"--recipe {args.recipe!r}: choose one of {list(RECIPES)}")
    given = sys.argv[1:] if argv is None else list(argv)
    return dataclasses.replace(args, **{k: v for k, v in RECIPES[args.recipe].items() if not _given(given, k)})


def check_args(args: Args) -> None:
    """Rejects flag combinations that cannot mean what they say."""
    if args.algo not in ALGOS:
        raise SystemExit(f"--algo {args.algo!r}: choose one of {list(ALGOS)}")
    if not (0.0 < args.residual_bound <= 1.0):
        raise SystemExit(f"--residual-bound {args.residual_bound}: must lie in (0, 1] (decades; 1 is the env's box)")
    if args.residual_bound < 1.0 and args.action_mode != "gains":
        raise SystemExit("--residual-bound bounds the gains residual: it needs --action-mode gains")
    if args.recipe is not None and args.action_mode != "gains":
        raise SystemExit(f"--recipe {args.recipe}: a residual gain schedule, it needs --action-mode gains")
    if args.value_warmup_steps < 0 or args.eval_entries < 0 or args.action_rate_penalty < 0:
        raise SystemExit("--value-warmup-steps, --eval-entries and --action-rate-penalty must be >= 0")


def k0_of(args: Args) -> Optional[List[float]]:
    """The gains action's centre K0 from ``--k0`` (None: the paper's)."""
    if args.k0 == "paper":
        return None
    if args.k0 == "tuned":
        return list(tuned_gains(args.inner_controller))
    try:
        k = [float(x) for x in args.k0.split(",")]
    except ValueError:
        k = []
    if len(k) != 3:
        raise SystemExit(f"--k0 {args.k0!r}: give paper, tuned or three numbers Kx,Ky,Ktheta")
    return k


def env_kwargs(args: Args) -> dict:
    kw = dict(
        action_mode=args.action_mode,
        inner_controller=args.inner_controller,
        episode_seconds=args.episode_seconds,
        control_period=args.control_period,
        obs_history=args.obs_history,
        observe_fault=args.observe_fault,
        reward_mode=args.reward_mode,
    )
    k0 = k0_of(args)
    if k0 is not None:
        kw["core_config"] = {"k0": k0}
    return kw


def make_vec_env(args: Args, seed: int):
    # (max_episode_steps left at None: whole episodes, episode_seconds / control_period steps)
    venv: VecEnv = DDMRVecEnv(args.num_envs, num_threads=args.num_threads, scenario=args.scenario, **env_kwargs(args))
    venv.seed(seed)
    if args.residual_bound < 1.0:
        # The agent's box: a saved model keeps it, so its actions stay inside it at evaluation.
        venv = BoundedActions(venv, args.residual_bound)
    if args.action_rate_penalty > 0:
        venv = ActionRatePenalty(venv, args.action_rate_penalty)
    return VecMonitor(venv)


def save_model(model, path: str) -> None:
    """``model.save(path)``, atomically."""
    with atomic_open(path, "wb") as f:
        model.save(f)


def save_vecnormalize(vn, path: str) -> None:
    """``VecNormalize.save(path)``, atomically."""
    with atomic_path(path) as tmp:
        vn.save(tmp)


class AtomicCheckpointCallback(CheckpointCallback):
    """SB3's CheckpointCallback with every file written atomically, and the model zip
    last: a checkpoint's model is there only once its replay buffer and VecNormalize
    statistics are."""

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq != 0:
            return True
        if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
            with atomic_path(self._checkpoint_path("replay_buffer_", extension="pkl")) as tmp:
                self.model.save_replay_buffer(tmp)
        vn = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and vn is not None:
            save_vecnormalize(vn, self._checkpoint_path("vecnormalize_", extension="pkl"))
        save_model(self.model, self._checkpoint_path(extension="zip"))
        return True


def resume_checkpoint(args: Args, run_dir: str):
    """(model, venv, checkpoint): the run's latest complete checkpoint loaded onto a new
    training env (seeded past the checkpoint's steps, so that the resumed run does not
    replay the scenario sequence of the run's start) in its VecNormalize. Later
    checkpoints that are incomplete (their model zip does not open, a file beside it is
    missing or cut short) or fail to load are skipped, each with a line saying why."""
    Algo = ALGOS[args.algo]
    found = checkpoints(run_dir, normalize=args.normalize, replay_buffer=args.algo != "ppo")
    for ck in found:
        problem = checkpoint_problem(ck)
        if problem is None:
            venv = make_vec_env(args, args.seed + ck.steps)
            try:
                if ck.vecnormalize is not None:
                    venv = VecNormalize.load(ck.vecnormalize, venv)
                model = Algo.load(ck.model, env=venv, device="cpu")
                if ck.replay_buffer is not None and hasattr(model, "load_replay_buffer"):
                    model.load_replay_buffer(ck.replay_buffer)
                return model, venv, ck
            except Exception as e:  # files that looked whole but do not load
                venv.close()
                problem = f"does not load ({type(e).__name__}: {e})"
        print(f"skipping checkpoint {os.path.basename(ck.model)}: {problem}", flush=True)
    where = os.path.join(run_dir, "checkpoints")
    raise SystemExit(
        f"no complete checkpoint under {where} to resume from ({len(found)} found, none complete); "
        "start the run again without --resume"
    )


def scores_path(run_dir: str) -> str:
    """The run's validation record (``ddmr_env.sb3_training.ScoreHistory`` as JSON)."""
    return os.path.join(run_dir, "eval", "scores.json")


def main(argv=None) -> str:
    args = parse_args(argv)
    if args.resume:
        with open(os.path.join(args.resume, "config.json")) as f:
            saved = json.load(f)["args"]
        given = sys.argv[1:] if argv is None else list(argv)
        # From the command line: where to resume, the progress bar, and (if given) a new
        # total and export directory; everything else is the run's saved config (its
        # recipe already resolved into it).
        saved.update(
            resume=args.resume,
            progress_bar=args.progress_bar,
            total_timesteps=args.total_timesteps if _given(given, "total_timesteps") else saved["total_timesteps"],
            export=args.export if _given(given, "export") else saved.get("export"),
        )
        args = Args(**{f.name: saved[f.name] for f in dataclasses.fields(Args) if f.name in saved})

    check_args(args)
    torch.set_num_threads(args.torch_threads)
    set_random_seed(args.seed)

    if args.resume:
        run_dir = args.resume
    else:
        name = args.run_name or f"{args.env_id}__{args.algo}__{args.seed}__{int(time.time())}"
        run_dir = os.path.join(args.runs_dir, name)
        os.makedirs(run_dir, exist_ok=False)
    write_json(
        os.path.join(run_dir, "config.json"),
        {
            "args": dataclasses.asdict(args),
            "env_kwargs": env_kwargs(args),
            "algo": args.algo,
            "ddmr_env": ddmr_env.__version__,
        },
        indent=2,
    )

    resume_from: Optional[Checkpoint] = None
    if args.resume:
        model, venv, resume_from = resume_checkpoint(args, run_dir)
        print(f"resuming {run_dir} from {resume_from.model} ({resume_from.steps} steps)", flush=True)
    else:
        venv = make_vec_env(args, args.seed)
    Algo = ALGOS[args.algo]
    if not args.resume:
        if args.normalize:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=args.gamma)
        policy_kwargs = dict(net_arch=list(args.net_arch))
        if args.algo in ("ppo", "sac"):
            policy_kwargs["log_std_init"] = args.log_std_init
        common = dict(
            learning_rate=args.learning_rate,
            gamma=args.gamma,
            batch_size=args.batch_size,
            seed=args.seed,
            device="cpu",
            verbose=0,
            tensorboard_log=os.path.join(run_dir, "tb"),
            policy_kwargs=policy_kwargs,
        )
        if args.algo == "ppo":
            model = PPO(
                "MlpPolicy",
                venv,
                n_steps=args.n_steps,
                n_epochs=args.n_epochs,
                ent_coef=args.ent_coef,
                clip_range=args.clip_range,
                target_kl=args.target_kl,
                **common,
            )
        else:
            model = Algo(
                "MlpPolicy", venv, buffer_size=args.buffer_size, learning_starts=args.learning_starts, **common
            )
        if args.zero_init_head:
            zero_mean_head(model, log_std=args.log_std_init if args.algo in ("ppo", "sac") else None)

    per_call = args.num_envs
    callbacks: List[BaseCallback] = [
        AtomicCheckpointCallback(
            save_freq=max(args.checkpoint_freq // per_call, 1),
            save_path=os.path.join(run_dir, "checkpoints"),
            name_prefix="model",
            save_replay_buffer=args.algo != "ppo",
            save_vecnormalize=args.normalize,
        )
    ]
    if args.value_warmup_steps > 0:
        callbacks.append(ValueWarmup(args.value_warmup_steps))
    if args.eval_freq > 0:
        # The selection rule of every algorithm: the lowest mean validation score.
        score_cb = ValidationScoreCallback(
            env_kwargs(args),
            eval_freq=max(args.eval_freq // per_call, 1),
            best_dir=os.path.join(run_dir, "best"),
            history_path=scores_path(run_dir),
            n_entries=args.eval_entries,
        )
        if resume_from is not None:
            score_cb.restore(resume_from.steps)
        callbacks.append(score_cb)
    remaining = args.total_timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(
            remaining,
            callback=CallbackList(callbacks),
            progress_bar=args.progress_bar,
            reset_num_timesteps=not args.resume,
            tb_log_name=args.algo,
        )
    # The statistics first: sweep.py takes model.zip as the sign of a finished run.
    if args.normalize:
        save_vecnormalize(model.get_vec_normalize_env(), os.path.join(run_dir, "vecnormalize.pkl"))
    save_model(model, os.path.join(run_dir, "model.zip"))
    print(f"trained {model.num_timesteps} steps; run directory: {run_dir}")
    if args.export:
        export(run_dir, args.export, argv)
    return run_dir


def export(run_dir: str, dest: str, argv) -> None:
    """Copies the best validation model (or the final one without evaluation) with its
    normalisation statistics and config into `dest`."""
    os.makedirs(dest, exist_ok=True)
    best = os.path.join(run_dir, "best", "best_model.zip")
    src_model = best if os.path.exists(best) else os.path.join(run_dir, "model.zip")
    src_vn = (
        os.path.join(run_dir, "best", "vecnormalize.pkl")
        if os.path.exists(best)
        else os.path.join(run_dir, "vecnormalize.pkl")
    )
    if os.path.exists(src_vn):
        copy_file(src_vn, os.path.join(dest, "vecnormalize.pkl"))
    copy_file(os.path.join(run_dir, "config.json"), os.path.join(dest, "config.json"))
    copy_file(src_model, os.path.join(dest, "model.zip"))
    lines = [
        f"command: python training/train.py {' '.join(argv if argv is not None else sys.argv[1:])}",
        f"run directory: {run_dir}",
        f"model: {os.path.relpath(src_model, run_dir)}",
    ]
    lines += score_lines(run_dir)
    write_text(os.path.join(dest, "provenance.txt"), "\n".join(lines) + "\n")
    print(f"exported {src_model} to {dest}")


def score_lines(run_dir: str) -> List[str]:
    """Provenance lines from the run's validation record: the mean score by step and the
    best checkpoint."""
    if not os.path.exists(scores_path(run_dir)):
        return []
    h = ScoreHistory.load(scores_path(run_dir))
    best = h.best
    if best is None:
        return []
    return [
        f"validation mean score by step ({len(h.entries)} entries of {h.suite}): "
        + ", ".join(f"{e['step']}: {e['mean_score']:.4f}" for e in h.evaluations),
        f"best validation checkpoint: step {best['step']}, mean score {best['mean_score']:.4f}",
    ]


if __name__ == "__main__":
    main()
