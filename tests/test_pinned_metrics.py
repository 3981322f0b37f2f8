"""Bit-for-bit pins across refactors: Table 3's episodes (every controller × gain source
× horizon, through ``gymnasium.make``) and the shipped policy's metrics on the ``paper``
suite and the first 20 ``test`` entries, compared with ``tests/pinned_metrics.json``.

A change that alters any of Table 3's numbers, by one ulp, fails here; the shipped
policy's are pinned to ``POLICY_RTOL`` (its actions come from torch's float32 kernels,
which differ across CPUs). When a change is
meant to alter the physics, regenerate the file and say why in the commit:

    python tests/test_pinned_metrics.py --write

``tests/pinned_metrics_libm.json`` keeps the same numbers as v0.2 computed them, with
libm's sin, cos and exp inside the loop; since the SIMD kernel (issue 11) the loop takes
them from the crate's own polynomials (``src/elementary.rs``) in the single env and the batch alike, and
``test_agrees_with_the_libm_loop`` bounds the difference (1e-12 relative: it is a few
ulp per step, 1.5e-14 on Table 3 and 1.5e-13 on the shipped policy when it was made).
"""

import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
PINS = HERE / "pinned_metrics.json"
LIBM_PINS = HERE / "pinned_metrics_libm.json"
LIBM_RTOL = 1e-12
ROOT = HERE.parent
SHIPPED = ROOT / "training" / "models" / "ppo_gains" / "model.zip"
TEST_ENTRIES = 20


def table3():
    import gymnasium as gym
    import numpy as np

    import ddmr_env  # noqa: F401

    rows = {}
    for c in ("asmc", "smc", "pid"):
        for g in ("fixed", "nn_tuner"):
            for T in (15.0, 20.0):
                env = gym.make(
                    "DDMRFault-v0",
                    scenario="paper",
                    inner_controller=c,
                    gain_source=g,
                    episode_seconds=T,
                    max_episode_steps=int(round(T / 0.05)),
                )
                env.reset(seed=0)
                zero = np.zeros(env.action_space.shape, np.float32)
                while True:
                    _, _, term, trunc, _ = env.step(zero)
                    if term or trunc:
                        break
                rows[f"{c}/{g}/{T:g}"] = dict(env.unwrapped.metrics())
                env.close()
    return rows


def shipped_policy():
    import importlib.util

    import ddmr_env
    from ddmr_env import load_suite

    spec_ = importlib.util.spec_from_file_location("evaluate_script", ROOT / "training" / "evaluate.py")
    ev = importlib.util.module_from_spec(spec_)
    sys.modules["evaluate_script"] = ev
    spec_.loader.exec_module(ev)
    spec = ev.load_model(str(SHIPPED), ev.parse_args([]))
    out = {}
    for suite in ("paper", load_suite("test")[:TEST_ENTRIES]):
        res = ddmr_env.evaluate(spec.policy, suite, progress=False, obs_transform=spec.obs_transform, **spec.env_kwargs)
        for e in res["episodes"]:
            out[e["name"]] = {k: v for k, v in e.items() if isinstance(v, (int, float, bool))}
    return out


def compute():
    return {"table3": table3(), "shipped_policy": shipped_policy()}


#: The shipped policy's actions come from torch's float32 kernels, which torch chooses per
#: CPU: on the AMD EPYC of 2026-12-20 its 194 float metrics differed from the pins (written
#: on the earlier machine) by at most ~3e-7 relative while Table 3, which needs no torch,
#: stayed bitwise. So that part is pinned to this relative tolerance; Table 3 to the bit.
POLICY_RTOL = 1e-5


def _same(a, b, rtol=0.0):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if rtol and isinstance(a, float) and isinstance(b, float) and type(a) is type(b):
        return abs(a - b) <= rtol * max(abs(b), 1e-12)
    return a == b and type(a) is type(b)


def test_table3_is_bitwise_pinned_and_the_shipped_policy_to_torchs_rounding():
    pins = json.loads(PINS.read_text())
    got = compute()
    diffs = []
    for part, rows in pins.items():
        assert set(got[part]) == set(rows), part
        rtol = POLICY_RTOL if part == "shipped_policy" else 0.0
        for name, metrics in rows.items():
            for k, v in metrics.items():
                if not _same(got[part][name].get(k), v, rtol):
                    diffs.append((part, name, k, got[part][name].get(k), v))
    assert not diffs, f"{len(diffs)} pinned numbers changed (part, row, metric, now, pinned): {diffs[:10]}"


def test_agrees_with_the_libm_loop():
    pins = json.loads(LIBM_PINS.read_text())
    got = compute()
    worst = 0.0
    for part, rows in pins.items():
        for name, metrics in rows.items():
            for k, v in metrics.items():
                g = got[part][name][k]
                if isinstance(v, bool) or not isinstance(v, float):
                    assert g == v, (part, name, k, g, v)
                elif not (math.isnan(v) and math.isnan(g)):
                    rel = abs(g - v) / max(abs(v), 1e-300)
                    worst = max(worst, rel)
                    assert rel <= (POLICY_RTOL if part == "shipped_policy" else LIBM_RTOL), (part, name, k, g, v, rel)
    assert worst > 0.0, "the libm pins equal the loop's bit for bit: the test would not notice a change"


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_pinned_metrics.py --write")
    PINS.write_text(json.dumps(compute(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {PINS}")
