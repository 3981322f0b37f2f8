"""Which checkpoints of a training run are complete (a library module beside the
scripts: no command line; train.py and sweep.py use it).

A checkpoint of ``training/train.py`` is ``checkpoints/model_<steps>_steps.zip`` with,
when the run normalises, ``model_vecnormalize_<steps>_steps.pkl`` beside it and, for
SAC and TD3, ``model_replay_buffer_<steps>_steps.pkl``. It is complete when its model
zip opens (every member's CRC checks) and the other files are there and hold a whole
pickle. train.py writes them atomically, the model last, so a run it wrote has only
complete checkpoints; a run written before that, or files damaged since, can hold
incomplete ones, and ``--resume`` skips those, saying why.
"""

from __future__ import annotations

import glob
import os
import pickletools
import re
import zipfile
from dataclasses import dataclass
from typing import List, Optional, Tuple

_MODEL = re.compile(r"model_(\d+)_steps\.zip$")


@dataclass(frozen=True)
class Checkpoint:
    steps: int
    model: str
    #: None when the run does not normalise.
    vecnormalize: Optional[str]
    #: None for PPO (no replay buffer).
    replay_buffer: Optional[str]


def zip_problem(path: str) -> Optional[str]:
    """Why the zip at ``path`` does not open whole, or None if it does."""
    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
            if bad is not None:
                return f"{os.path.basename(path)}: member {bad} is damaged"
            if "data" not in z.namelist():
                # (a cut-off model zip can open as the zip nested in it: torch's .pth)
                return f"{os.path.basename(path)} is cut short or not a stable-baselines3 model (no 'data' member)"
    except (zipfile.BadZipFile, OSError, EOFError) as e:
        return f"{os.path.basename(path)} does not open: cut short or damaged ({type(e).__name__}: {e})"
    return None


def pickle_problem(path: str) -> Optional[str]:
    """Why the file at ``path`` is not one whole pickle (missing, truncated), or None.
    Walks the pickle's opcodes without building any object, so it needs no import of
    what the pickle holds."""
    if not os.path.exists(path):
        return f"{os.path.basename(path)} is missing"
    try:
        with open(path, "rb") as f:
            for _ in pickletools.genops(f):
                pass
    except Exception as e:  # pickletools raises ValueError or others on a cut pickle
        return f"{os.path.basename(path)} is not a whole pickle ({type(e).__name__}: {e})"
    return None


def checkpoint_problem(ck: Checkpoint) -> Optional[str]:
    """Why checkpoint ``ck`` is incomplete, or None if it is complete."""
    problem = zip_problem(ck.model)
    for extra in (ck.vecnormalize, ck.replay_buffer):
        if problem is None and extra is not None:
            problem = pickle_problem(extra)
    return problem


def checkpoints(run_dir: str, normalize: bool, replay_buffer: bool) -> List[Checkpoint]:
    """The run's checkpoints (complete or not), latest first, with the companion files
    the run's settings call for."""
    ck_dir = os.path.join(run_dir, "checkpoints")
    out = []
    for path in glob.glob(os.path.join(ck_dir, "model_*_steps.zip")):
        m = _MODEL.search(os.path.basename(path))
        if m is None:
            continue
        steps = int(m.group(1))
        out.append(
            Checkpoint(
                steps=steps,
                model=path,
                vecnormalize=os.path.join(ck_dir, f"model_vecnormalize_{steps}_steps.pkl") if normalize else None,
                replay_buffer=os.path.join(ck_dir, f"model_replay_buffer_{steps}_steps.pkl") if replay_buffer else None,
            )
        )
    return sorted(out, key=lambda c: c.steps, reverse=True)


def latest_complete(run_dir: str, normalize: bool, replay_buffer: bool) -> Tuple[Optional[Checkpoint], List[str]]:
    """The latest complete checkpoint of the run (None if it has none) and, for each later
    one skipped, why (``"model_24576_steps.zip: ... is missing"``)."""
    skipped = []
    for ck in checkpoints(run_dir, normalize, replay_buffer):
        problem = checkpoint_problem(ck)
        if problem is None:
            return ck, skipped
        skipped.append(f"{os.path.basename(ck.model)}: {problem}")
    return None, skipped
