"""The shipped policy exported as plain JSON (training/export_policy.py): the NumPy
runner gives SB3's deterministic actions, the Rust example gives NumPy's, and both fly
the same episode."""

import copy
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import ddmr_env
from ddmr_env.policy import MlpPolicy, load_policy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL_DIR = os.path.join(ROOT, "training", "models", "ppo_gains")
POLICY = os.path.join(MODEL_DIR, "policy.json")
sys.path.insert(0, os.path.join(ROOT, "training"))


@pytest.fixture(scope="module")
def pol():
    return load_policy(POLICY)


@pytest.fixture(scope="module")
def observations(pol):
    import export_policy

    return export_policy.gather_observations(pol.env_kwargs, 3000, seed=11)


def test_the_shipped_export_is_of_the_shipped_model(pol):
    import hashlib

    with open(os.path.join(MODEL_DIR, "model.zip"), "rb") as f:
        assert pol.source["sha256"] == hashlib.sha256(f.read()).hexdigest(), "re-run training/export_policy.py"
    with open(os.path.join(MODEL_DIR, "config.json")) as f:
        assert pol.env_kwargs == json.load(f)["env_kwargs"]
    assert (pol.obs_dim, pol.act_dim) == (56, 3)


def test_numpy_actions_equal_sb3_deterministic_actions(pol, observations):
    pytest.importorskip("stable_baselines3")
    import pickle

    from stable_baselines3 import PPO

    model = PPO.load(os.path.join(MODEL_DIR, "model.zip"), device="cpu")
    with open(os.path.join(MODEL_DIR, "vecnormalize.pkl"), "rb") as f:
        vn = pickle.load(f)
    vn.training = False
    ref, _ = model.predict(vn.normalize_obs(observations), deterministic=True)
    mine, _ = pol.predict(observations)
    assert mine.shape == ref.shape == (len(observations), 3)
    np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-6)
    # the observations exercise the policy: varied actions, some at the box's bounds,
    # and normalised inputs that reach VecNormalize's clip
    assert np.ptp(ref, axis=0).min() > 0.1
    assert np.abs(pol.normalize(observations)).max() == pytest.approx(10.0)
    # one observation at a time, as evaluate() calls it
    for o, r in zip(observations[:50], ref[:50]):
        np.testing.assert_allclose(pol(o), r, rtol=0, atol=1e-6)


def test_re_export_reproduces_the_committed_file(tmp_path):
    pytest.importorskip("stable_baselines3")
    import export_policy

    out = tmp_path / "policy.json"
    data = export_policy.export(os.path.join(MODEL_DIR, "model.zip"), str(out))
    with open(POLICY) as f:
        committed = json.load(f)
    for key in ("format", "env_kwargs", "observation", "layers", "action"):
        assert data[key] == committed[key], key
    assert data["source"]["sha256"] == committed["source"]["sha256"]


def test_evaluate_runs_the_exported_policy(pol):
    r = ddmr_env.evaluate(pol, suite="paper", progress=False, **pol.env_kwargs)
    env = ddmr_env.DDMRFaultEnv(scenario="paper", **pol.env_kwargs)
    obs, _ = env.reset(seed=0)
    while True:
        obs, _, term, trunc, _ = env.step(pol(obs))
        if term or trunc:
            break
    assert r["episodes"][0]["score"] == pytest.approx(env.metrics()["score"], rel=1e-12)
    # it flies better than holding the action at 0 (the tuned gains it was trained around)
    base = ddmr_env.evaluate(lambda o: np.zeros(3), suite="paper", progress=False, **pol.env_kwargs)
    assert r["episodes"][0]["rmse_position"] < base["episodes"][0]["rmse_position"]


def test_invalid_policies_and_inputs_raise_clear_errors(tmp_path, pol):
    with pytest.raises(FileNotFoundError, match="export_policy"):
        load_policy(tmp_path / "nothing.json")
    with open(POLICY) as f:
        good = json.load(f)
    bad = copy.deepcopy(good)
    bad["format"] = "something-else"
    with pytest.raises(ValueError, match="format"):
        MlpPolicy(bad)
    bad = copy.deepcopy(good)
    bad["layers"][1]["weight"] = bad["layers"][1]["weight"][:-1]
    with pytest.raises(ValueError, match=r"layers\[1\]: weight shape"):
        MlpPolicy(bad)
    bad = copy.deepcopy(good)
    bad["layers"][0]["activation"] = "gelu"
    with pytest.raises(ValueError, match="activation"):
        MlpPolicy(bad)
    with pytest.raises(ValueError, match=r"expected \(56,\)"):
        pol.predict(np.zeros(20))
    with pytest.raises(ValueError, match="NaN"):
        pol.predict(np.full(56, np.nan))
    with pytest.raises(ValueError, match="deterministic"):
        pol.predict(np.zeros(56), deterministic=False)


# --- the Rust example ------------------------------------------------------------------
def _cargo_example(*args, check=True):
    if shutil.which("cargo") is None:
        pytest.skip("cargo not installed")
    return subprocess.run(
        ["cargo", "run", "--quiet", "--release", "--example", "policy", "--", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=check,
        timeout=900,
    )


@pytest.mark.slow  # builds and runs examples/policy.rs with cargo
def test_rust_example_actions_equal_numpy(tmp_path, pol, observations):
    obs = observations[::6]
    path = tmp_path / "obs.json"
    path.write_text(json.dumps(obs.astype(np.float64).tolist()))
    out = _cargo_example("--actions", str(path))
    rust = np.array(json.loads(out.stdout))
    np.testing.assert_allclose(rust, pol.action(obs), rtol=0, atol=1e-12)


@pytest.mark.slow  # builds and runs examples/policy.rs with cargo
def test_rust_example_flies_the_paper_episode_python_flies(pol):
    out = _cargo_example("--json")
    res = json.loads(out.stdout)
    env = ddmr_env.DDMRFaultEnv(scenario="paper", **pol.env_kwargs)
    # float64 actions, as Rust computes them (predict() returns float32, as SB3 does)
    for key, act in (("policy", pol.action), ("zero_action", lambda o: np.zeros(3))):
        obs, _ = env.reset(seed=0)
        while True:
            obs, _, term, trunc, _ = env.step(act(obs))
            if term or trunc:
                break
        m = env.metrics()
        for k in ("rmse_x", "rmse_y", "rmse_position", "effort", "chattering", "score"):
            assert res[key][k] == pytest.approx(m[k], rel=1e-9), (key, k)
    assert res["policy"]["score"] < res["zero_action"]["score"]


@pytest.mark.slow  # builds and runs examples/policy.rs with cargo
def test_rust_example_rejects_a_bad_policy_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "nope"}))
    out = _cargo_example("--policy", str(bad), check=False)
    assert out.returncode == 1 and "not an exported policy" in out.stderr


def test_an_ensemble_of_one_is_its_member_and_bad_ensembles_are_refused():
    """``ddmr-ensemble-policy/1``: one member acts exactly as that member; an empty list,
    another combine rule or members for different envs raise naming the problem."""
    from ddmr_env.policy import ENSEMBLE_FORMAT, EnsemblePolicy

    path = os.path.join(ROOT, "training", "models", "ars_mlp_gains", "policy.json")
    with open(path) as f:
        member = json.load(f)
    one = EnsemblePolicy({"format": ENSEMBLE_FORMAT, "members": [member]})
    single = MlpPolicy(member)
    obs = np.random.default_rng(1).normal(size=(5, single.obs_dim))
    np.testing.assert_array_equal(one.action(obs), single.action(obs))
    assert one.env_kwargs == single.env_kwargs and one.predict(obs)[0].dtype == np.float32
    # Two different members (seeds 0 and 1 of the shipped ensemble): the mean of their actions.
    with open(os.path.join(ROOT, "training", "models", "ars_mlp_ensemble", "policy.json")) as f:
        pair = json.load(f)["members"][:2]
    two = EnsemblePolicy({"format": ENSEMBLE_FORMAT, "members": pair})
    a0, a1 = MlpPolicy(pair[0]).action(obs), MlpPolicy(pair[1]).action(obs)
    assert np.abs(a0 - a1).max() > 1e-3
    np.testing.assert_array_equal(two.action(obs), (a0 + a1) / 2)
    with pytest.raises(ValueError, match="non-empty 'members'"):
        EnsemblePolicy({"format": ENSEMBLE_FORMAT, "members": []})
    with pytest.raises(ValueError, match="combine = 'median'"):
        EnsemblePolicy({"format": ENSEMBLE_FORMAT, "members": [member], "combine": "median"})
    other = copy.deepcopy(member)
    other["env_kwargs"]["obs_history"] = 4
    with pytest.raises(ValueError, match=r"members\[1\]"):
        EnsemblePolicy({"format": ENSEMBLE_FORMAT, "members": [member, other]})
    with pytest.raises(ValueError, match="not an ensemble"):
        EnsemblePolicy(member)
    narrow = copy.deepcopy(member)
    narrow["action"]["high"] = [0.5] * len(narrow["action"]["high"])
    with pytest.raises(ValueError, match=r"members\[1\]: action low/high differ"):
        EnsemblePolicy({"format": ENSEMBLE_FORMAT, "members": [member, narrow]})
    broken = copy.deepcopy(member)
    del broken["layers"]
    with pytest.raises(ValueError, match=r"members\[1\]: the policy has no layers"):
        EnsemblePolicy({"format": ENSEMBLE_FORMAT, "members": [member, broken]})
    with pytest.raises(ValueError, match=r"members\[0\]: expected an exported policy dict"):
        EnsemblePolicy({"format": ENSEMBLE_FORMAT, "members": ["policy.json"]})


def _gated(nominal, rescue, threshold=0.6, width=0.3, feature="position_error"):
    from ddmr_env.policy import GATED_FORMAT

    gate = {"feature": feature, "threshold": threshold, "width": width}
    return {"format": GATED_FORMAT, "gate": gate, "nominal": nominal, "rescue": rescue}


def test_a_gated_policy_is_its_nominal_part_near_the_path_and_its_rescue_far_from_it():
    """``ddmr-gated-policy/1``: below threshold − width/2 of measured position error the
    action is the nominal policy's bit for bit, above threshold + width/2 the rescue's, and
    in between the blend with g = (‖(x_e, y_e)‖ − threshold) / width + 1/2; bad gates,
    parts for another env and a gate inside a gate raise naming the problem."""
    from ddmr_env.policy import GatedPolicy, gate_weight, policy_from_dict

    with open(os.path.join(ROOT, "training", "models", "ars_mlp_ensemble", "policy.json")) as f:
        ens = json.load(f)
    nominal, rescue = ens, ens["members"][1]
    pol = GatedPolicy(_gated(nominal, rescue))
    n, r = load_policy(os.path.join(ROOT, "training", "models", "ars_mlp_ensemble")), MlpPolicy(rescue)
    obs = np.random.default_rng(2).normal(scale=0.1, size=(9, pol.obs_dim))
    # Position errors 0.2 m (g = 0), 1.0 m (g = 1) and 0.6 m (g = 1/2), along x_e and y_e.
    obs[:3, :2] = [[0.2, 0.0], [0.0, 1.0], [0.36, 0.48]]
    np.testing.assert_allclose(gate_weight(obs[:3], 0.6, 0.3), [0.0, 1.0, 0.5], atol=1e-12)
    a, a_n, a_r = pol.action(obs[:3]), n.action(obs[:3]), r.action(obs[:3])
    np.testing.assert_array_equal(a[0], a_n[0])
    np.testing.assert_array_equal(a[1], a_r[1])
    np.testing.assert_allclose(a[2], (a_n[2] + a_r[2]) / 2, atol=1e-15)
    assert np.abs(a_n[2] - a_r[2]).max() > 1e-3  # the blend is not trivial
    np.testing.assert_array_equal(pol.action(obs[1]), r.action(obs[1]))  # one observation
    assert pol.env_kwargs == n.env_kwargs and pol.predict(obs)[0].dtype == np.float32
    assert isinstance(policy_from_dict(_gated(nominal, rescue)), GatedPolicy)
    with pytest.raises(ValueError, match="gate.width = 0.0"):
        GatedPolicy(_gated(nominal, rescue, width=0.0))
    with pytest.raises(ValueError, match="gate.threshold = -1.0"):
        GatedPolicy(_gated(nominal, rescue, threshold=-1.0))
    bad = _gated(nominal, rescue)
    bad["gate"]["feature"] = "heading_error"
    with pytest.raises(ValueError, match="gate.feature = 'heading_error'"):
        GatedPolicy(bad)
    other = copy.deepcopy(rescue)
    other["env_kwargs"]["inner_controller"] = "asmc"
    with pytest.raises(ValueError, match="rescue: observation/action sizes .* or env_kwargs differ"):
        GatedPolicy(_gated(nominal, other))
    with pytest.raises(ValueError, match="rescue: a gated policy cannot be a part"):
        GatedPolicy(_gated(nominal, _gated(nominal, rescue)))
    with pytest.raises(ValueError, match="a gated policy needs a 'nominal' policy dict"):
        GatedPolicy({**_gated(nominal, rescue), "nominal": None})


def test_a_peak_gate_latches_onto_the_rescue_within_an_episode_and_restarts_with_the_next():
    """Gate feature ``position_error_peak``: the gate reads the largest position error of
    the episode so far, kept as SB3's recurrent state. After an observation 1 m off the
    path the rescue acts bit for bit even back on the path; ``episode_start`` (or no state)
    restarts the peak, so the nominal acts again; each observation of a batch keeps its
    own peak; ``policy(obs)``, which would forget the peak, raises."""
    from ddmr_env.policy import GatedPolicy

    with open(os.path.join(ROOT, "training", "models", "ars_mlp_ensemble", "policy.json")) as f:
        ens = json.load(f)
    nominal, rescue = ens, ens["members"][1]
    pol = GatedPolicy(_gated(nominal, rescue, feature="position_error_peak"))
    memoryless = GatedPolicy(_gated(nominal, rescue))
    n, r = load_policy(os.path.join(ROOT, "training", "models", "ars_mlp_ensemble")), MlpPolicy(rescue)
    assert pol.stateful and not memoryless.stateful
    rng = np.random.default_rng(3)
    far, near = rng.normal(scale=0.1, size=(2, pol.obs_dim))
    far[:2], near[:2] = [0.6, 0.8], [0.1, 0.0]  # 1 m and 0.1 m off the path
    a0, peak = pol.predict(near)  # the episode starts: the memoryless gate's action
    np.testing.assert_array_equal(a0, memoryless.predict(near)[0])
    a1, peak = pol.predict(far, peak, np.array([False]))
    a2, peak = pol.predict(near, peak, np.array([False]))
    np.testing.assert_array_equal(a1, r.action(far).astype(np.float32))
    np.testing.assert_array_equal(a2, r.action(near).astype(np.float32))  # latched
    assert float(peak) == pytest.approx(1.0)
    a3, peak = pol.predict(near, peak, np.array([True]))  # the next episode
    np.testing.assert_array_equal(a3, n.action(near).astype(np.float32))
    assert float(peak) == pytest.approx(0.1)
    # A batch of two: one robot went far, the other did not.
    batch, st = pol.predict(np.stack([far, near]))
    batch, st = pol.predict(np.stack([near, near]), st, np.array([False, False]))
    np.testing.assert_array_equal(batch[0], r.action(near).astype(np.float32))
    np.testing.assert_array_equal(batch[1], n.action(near).astype(np.float32))
    with pytest.raises(ValueError, match=r"state: shape \(3,\), expected \(2,\)"):
        pol.predict(np.stack([near, near]), np.zeros(3))
    with pytest.raises(TypeError, match="keeps the episode's peak error"):
        pol(near)


def _memory_rescue(rescue, seed=4):
    """``rescue`` (D inputs) widened to a memory rescue's 2 D + 1 inputs: its own weights on
    the observation, random ones on the memory's D + 1."""
    from ddmr_env.policy import MEMORY_COUNT_SCALE

    out = copy.deepcopy(rescue)
    ob, d = out["observation"], out["observation"]["dim"]
    ob["dim"] = 2 * d + 1
    ob["mean"] = ob["mean"] + ob["mean"] + [0.0]
    ob["var"] = ob["var"] + ob["var"] + [MEMORY_COUNT_SCALE**2]
    w = np.array(out["layers"][0]["weight"])
    extra = np.random.default_rng(seed).normal(scale=0.3, size=(w.shape[0], d + 1))
    out["layers"][0]["weight"] = np.concatenate([w, extra], axis=1).tolist()
    return out


def test_a_memory_rescue_reads_the_mean_observation_since_the_gate_opened():
    """``gate.memory``: the rescue of a latching gate reads (obs, m, c), m the mean of the
    observations since the gate opened and c the number of those steps, per observation of
    a batch; before the gate opens c = 0 and m = obs; ``episode_start`` restarts the memory;
    a memory without the latch, or a rescue of the wrong width, raises."""
    from ddmr_env.policy import GatedPolicy, memory_advance

    with open(os.path.join(ROOT, "training", "models", "ars_mlp_ensemble", "policy.json")) as f:
        ens = json.load(f)
    nominal, rescue = ens, _memory_rescue(ens["members"][1])
    data = _gated(nominal, rescue, feature="position_error_peak")
    data["gate"]["memory"] = True
    pol = GatedPolicy(data)
    r, n = MlpPolicy(rescue), load_policy(os.path.join(ROOT, "training", "models", "ars_mlp_ensemble"))
    assert pol.memory and r.obs_dim == 2 * pol.obs_dim + 1
    rng = np.random.default_rng(5)
    obs = rng.normal(scale=0.1, size=(4, pol.obs_dim))
    obs[0, :2], obs[1:, :2] = [0.1, 0.0], [0.6, 0.8]  # on the path, then 1 m off it three times
    a, st = pol.predict(obs[0])
    np.testing.assert_array_equal(a, n.action(obs[0]).astype(np.float32))  # closed: the nominal's
    assert st[1] == 0.0
    for k in range(1, 4):
        a, st = pol.predict(obs[k], st, np.array([False]))
        x = np.concatenate([obs[k], obs[1 : k + 1].mean(0), [float(k)]])
        np.testing.assert_allclose(a, r.action(x), atol=1e-6)  # open: the rescue's, on the memory
    np.testing.assert_allclose(st[2:], obs[1:4].mean(0), atol=1e-15)
    assert st[0] == pytest.approx(1.0) and st[1] == 3.0
    a, st = pol.predict(obs[0], st, np.array([True]))  # the next episode: closed again
    np.testing.assert_array_equal(a, n.action(obs[0]).astype(np.float32))
    # A batch keeps one memory per observation, as one observation at a time does.
    g, x, nxt = memory_advance(obs[:2], None, 0.6, 0.3)
    assert list(g) == [0.0, 1.0] and list(nxt[:, 1]) == [0.0, 1.0]
    np.testing.assert_array_equal(x[:, pol.obs_dim : 2 * pol.obs_dim], obs[:2])
    with pytest.raises(ValueError, match=r"state: shape \(3,\), expected"):
        pol.predict(obs[0], np.zeros(3))
    plain = _gated(nominal, rescue)
    plain["gate"]["memory"] = True
    with pytest.raises(ValueError, match="gate.memory needs gate.feature = 'position_error_peak'"):
        GatedPolicy(plain)
    narrow = _gated(nominal, ens["members"][1], feature="position_error_peak")
    narrow["gate"]["memory"] = True
    with pytest.raises(ValueError, match="with the memory"):
        GatedPolicy(narrow)


def test_evaluate_feeds_a_stateful_policy_its_state_and_restarts_it_each_episode():
    """``ddmr_env.evaluate`` passes SB3's recurrent arguments: a peak gate evaluated on
    two entries equals a hand-written loop that resets the peak at each ``reset`` and
    feeds the returned state back, and differs from the memoryless gate of the same
    parts and settings where the error came back below the threshold."""
    from ddmr_env.policy import GatedPolicy

    with open(os.path.join(ROOT, "training", "models", "ars_gated", "policy.json")) as f:
        shipped = json.load(f)
    nominal, rescue = shipped["nominal"], shipped["rescue"]
    # A low threshold, so that the peak passes it and the error later falls back below.
    pol = GatedPolicy(_gated(nominal, rescue, threshold=0.05, width=0.02, feature="position_error_peak"))
    memoryless = GatedPolicy(_gated(nominal, rescue, threshold=0.05, width=0.02))
    entries = ddmr_env.load_suite("ood")[:2]
    res = ddmr_env.evaluate(pol, suite=entries, progress=False, **pol.env_kwargs)
    env = ddmr_env.DDMRFaultEnv(scenario="paper", gain_source="agent", **pol.env_kwargs)
    by_hand = []
    for e in entries:
        obs, _ = env.reset(seed=e["seed"], options={"scenario": ddmr_env.Scenario.from_dict(e["scenario"])})
        state, start = None, True
        while True:
            a, state = pol.predict(obs, state, np.array([start]))
            start = False
            obs, _, term, trunc, _ = env.step(a.astype(np.float64))
            if term or trunc:
                break
        by_hand.append(env.metrics()["score"])
    assert [ep["score"] for ep in res["episodes"]] == by_hand
    plain = ddmr_env.evaluate(memoryless, suite=entries, progress=False, **pol.env_kwargs)
    assert [ep["score"] for ep in plain["episodes"]] != by_hand
