"""Train a stable-baselines3 agent (PPO, SAC or TD3) on DDMRFault-v0.

    python training/train.py --algo ppo --action-mode gains --total-timesteps 300000
    python training/train.py --resume runs/DDMRFault-v0__ppo__0__1765555555

cleanrl-style: one ``Args`` dataclass parsed by tyro (every field is a ``--flag``;
``--help`` lists them with their docstrings; the bool flags take a value,
``--observe-fault true``, as ``make train`` and the sweeps pass them), seeding at the top, a
run directory ``runs/{env_id}__{algo}__{seed}__{time}/`` holding ``config.json`` (the
resolved config), ``tb/`` (TensorBoard), ``checkpoints/`` (model, VecNormalize stats and,
for SAC/TD3, the replay buffer every ``checkpoint_freq`` steps), ``best/`` (the
EvalCallback's best model on the ``validation`` suite, disjoint from ``test``) and the
final ``model.zip`` + ``vecnormalize.pkl``. ``--resume RUN_DIR`` continues from the
latest complete checkpoint of RUN_DIR after an interruption, with the same config, to
``total_timesteps``; it says which later checkpoints it skipped and why.

Every file here is written atomically (``ddmr_env._atomic``: a temporary file in the same
folder, renamed into place when whole), so a full disk or a kill part-way leaves the
previous files and no truncated one.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Annotated, List, Optional

import numpy as np
import torch
import tyro
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

import ddmr_env
from ddmr_env._atomic import atomic_open, atomic_path, copy_file, write_json, write_text
from ddmr_env.baselines import tuned_gains
from ddmr_env.sb3 import DDMRVecEnv
from ddmr_env.suites import SuiteEnv, load_suite

# checkpoints.py is a library module beside this script (which checkpoints are whole).
_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
from checkpoints import Checkpoint, checkpoint_problem, checkpoints  # noqa: E402

ALGOS = {"ppo": PPO, "sac": SAC, "td3": TD3}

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
    """PPO/SAC: initial log std of the Gaussian policy (−1: std 0.37 in the [−1, 1] action box)"""
    clip_range: float = 0.2
    """PPO: clipping parameter"""
    target_kl: Optional[float] = None
    """PPO: stop an update early past this KL (None: never)"""
    buffer_size: int = 300_000
    """SAC/TD3: replay buffer size"""
    learning_starts: int = 5_000
    """SAC/TD3: steps before learning"""
    eval_freq: int = 50_000
    """evaluate on the validation suite every this many env steps (0: never)"""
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


def parse_args(argv=None) -> Args:
    """``Args`` from the command line (tyro; every field is a ``--flag``)."""
    return tyro.cli(Args, args=argv, description=__doc__.splitlines()[0])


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
    )
    k0 = k0_of(args)
    if k0 is not None:
        kw["core_config"] = {"k0": k0}
    return kw


def make_vec_env(args: Args, seed: int):
    # (max_episode_steps left at None: whole episodes, episode_seconds / control_period steps)
    venv = DDMRVecEnv(args.num_envs, num_threads=args.num_threads, scenario=args.scenario, **env_kwargs(args))
    venv.seed(seed)
    return VecMonitor(venv)


def make_eval_env(args: Args):
    # Wrapped like the training env (VecMonitor, then VecNormalize) so that SB3 can sync
    # the normalisation statistics into it.
    return VecMonitor(DummyVecEnv([lambda: SuiteEnv("validation", **env_kwargs(args))]))


def save_model(model, path: str) -> None:
    """``model.save(path)``, atomically."""
    with atomic_open(path, "wb") as f:
        model.save(f)


def save_vecnormalize(vn, path: str) -> None:
    """``VecNormalize.save(path)``, atomically."""
    with atomic_path(path) as tmp:
        vn.save(tmp)


class SaveBestModel(BaseCallback):
    """EvalCallback's ``callback_on_new_best``: saves the new best model to
    ``best/best_model.zip`` with its VecNormalize statistics beside it (so the best model
    can be used without the run's last statistics), each atomically, the statistics
    first."""

    def __init__(self, run_dir: str) -> None:
        super().__init__()
        self.best_dir = os.path.join(run_dir, "best")

    def _on_step(self) -> bool:
        os.makedirs(self.best_dir, exist_ok=True)
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            save_vecnormalize(vn, os.path.join(self.best_dir, "vecnormalize.pkl"))
        save_model(self.model, os.path.join(self.best_dir, "best_model.zip"))
        return True


class AtomicEvalCallback(EvalCallback):
    """SB3's EvalCallback with ``eval/evaluations.npz`` written atomically (the best model
    is saved by :class:`SaveBestModel`)."""

    def _on_step(self) -> bool:
        due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if self.log_path is None or not due:
            return super()._on_step()
        final = self.log_path  # np.savez adds ".npz"
        with atomic_path(final + ".npz") as tmp:
            self.log_path = tmp[: -len(".npz")]
            try:
                return super()._on_step()
            finally:
                self.log_path = final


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


def restore_eval_history(cb, run_dir: str, steps: int) -> None:
    """Gives a resumed run's EvalCallback the history and best score up to the resumed
    checkpoint, so that evaluations.npz stays whole and best/ is only replaced by a
    better model."""
    path = os.path.join(run_dir, "eval", "evaluations.npz")
    if not os.path.exists(path):
        return
    d = np.load(path)
    keep = d["timesteps"] <= steps
    cb.evaluations_timesteps = [int(t) for t in d["timesteps"][keep]]
    cb.evaluations_results = [list(r) for r in d["results"][keep]]
    cb.evaluations_length = [list(r) for r in d["ep_lengths"][keep]]
    if keep.any():
        cb.best_mean_reward = float(np.max(d["results"][keep].mean(axis=1)))


def main(argv=None) -> str:
    args = parse_args(argv)
    if args.resume:
        with open(os.path.join(args.resume, "config.json")) as f:
            saved = json.load(f)["args"]
        given = sys.argv[1:] if argv is None else list(argv)
        flag = lambda name: any(x == name or x.startswith(name + "=") for x in given)  # noqa: E731
        # From the command line: where to resume, the progress bar, and (if given) a new
        # total and export directory; everything else is the run's saved config.
        saved.update(
            resume=args.resume,
            progress_bar=args.progress_bar,
            total_timesteps=args.total_timesteps if flag("--total-timesteps") else saved["total_timesteps"],
            export=args.export if flag("--export") else saved.get("export"),
        )
        args = Args(**saved)

    if args.algo not in ALGOS:
        raise SystemExit(f"--algo {args.algo!r}: choose one of {list(ALGOS)}")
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
    eval_env = make_eval_env(args) if args.eval_freq > 0 else None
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
    if eval_env is not None and args.normalize:
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False)

    per_call = args.num_envs
    callbacks = [
        AtomicCheckpointCallback(
            save_freq=max(args.checkpoint_freq // per_call, 1),
            save_path=os.path.join(run_dir, "checkpoints"),
            name_prefix="model",
            save_replay_buffer=args.algo != "ppo",
            save_vecnormalize=args.normalize,
        )
    ]
    if eval_env is not None:
        eval_cb = AtomicEvalCallback(
            eval_env,
            n_eval_episodes=len(load_suite("validation")),
            eval_freq=max(args.eval_freq // per_call, 1),
            best_model_save_path=None,  # SaveBestModel saves it, atomically
            log_path=os.path.join(run_dir, "eval"),
            deterministic=True,
            callback_on_new_best=SaveBestModel(run_dir),
        )
        if resume_from is not None:
            restore_eval_history(eval_cb, run_dir, resume_from.steps)
        callbacks.append(eval_cb)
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
    evals = os.path.join(run_dir, "eval", "evaluations.npz")
    lines = [
        f"command: python training/train.py {' '.join(argv if argv is not None else sys.argv[1:])}",
        f"run directory: {run_dir}",
        f"model: {os.path.relpath(src_model, run_dir)}",
    ]
    if os.path.exists(evals):
        d = np.load(evals)
        lines.append(
            "validation mean return by step: "
            + ", ".join(f"{int(t)}: {r:.2f}" for t, r in zip(d["timesteps"], d["results"].mean(axis=1)))
        )
    write_text(os.path.join(dest, "provenance.txt"), "\n".join(lines) + "\n")
    print(f"exported {src_model} to {dest}")


if __name__ == "__main__":
    main()
