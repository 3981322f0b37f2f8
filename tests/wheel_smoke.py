"""Smoke test of an installed ddmr-env wheel (``make wheel-test`` runs it in a fresh
venv holding only the wheel and its base dependencies, from outside the source tree).

Checks that the package imported is the installed one (abi3 extension, stubs,
``py.typed``, suites, tuned gains, the exported-policy runner), then ``gym.make``, one
whole episode, ``ddmr_env.evaluate`` on one suite entry, and the native vector env.
Exits non-zero with a message on the first failure.
"""

import os
import sys

import gymnasium as gym
import numpy as np

import ddmr_env

here = os.path.dirname(os.path.abspath(ddmr_env.__file__))
assert "site-packages" in here, f"ddmr_env imported from {here}, not from the installed wheel"
names = set(os.listdir(here))
for required in ("_core.pyi", "py.typed", "policy.py"):
    assert required in names, f"{required} missing from the wheel"
assert any(n.startswith("_core") and n.endswith(".abi3.so") for n in names) or "_core.pyd" in names, (
    f"no abi3 extension in {sorted(names)}"
)
for suite in ("paper", "test", "validation", "ood"):
    assert os.path.exists(os.path.join(here, "suites", f"{suite}.json")), f"suite {suite} missing"
assert os.path.exists(os.path.join(here, "baselines", "tuned_gains.json"))
for heavy in ("torch", "stable_baselines3"):
    assert heavy not in sys.modules, f"importing ddmr_env pulled in {heavy}"

env = gym.make("DDMRFault-v0", scenario="random")
obs, info = env.reset(seed=0)
assert env.observation_space.contains(obs), "reset observation outside the space"
steps, ret = 0, 0.0
while True:
    obs, r, term, trunc, info = env.step(env.action_space.sample())
    steps += 1
    ret += r
    if term or trunc:
        break
m = env.unwrapped.metrics()
assert steps == 400 or term, f"episode of {steps} steps"
assert np.isfinite(ret) and abs(ret - m["return"]) < 1e-6 * max(1.0, abs(ret)), (ret, m["return"])

entries = ddmr_env.load_suite("test")[:1]
res = ddmr_env.evaluate("tuned", suite=entries, progress=False)
agg = res["aggregate"]
assert agg["score"]["n"] == 1 and np.isfinite(agg["score"]["mean"]), agg["score"]
assert res["episodes"][0]["name"] == entries[0]["name"]

vec = gym.make_vec("DDMRFault-v0", num_envs=4, vectorization_mode="vector_entry_point")
obs, _ = vec.reset(seed=0)
obs, rew, term, trunc, _ = vec.step(vec.action_space.sample())
assert obs.shape == (4, 20) and rew.shape == (4,)

print(
    f"wheel OK: ddmr_env {ddmr_env.__version__} from {here}; episode {steps} steps, return {ret:.3f}; "
    f"tuned ASMC on {entries[0]['name']}: score {agg['score']['mean']:.3f}"
)
