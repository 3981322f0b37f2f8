"""Physics through the Python API, and the paper-scenario numbers of the Rust example
(examples/paper.rs) reproduced exactly by the env."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import INNER_CONTROLLERS, make

PAPER_GAIN_SOURCES = ("fixed", "nn_tuner")


# --- energy --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "initial_state",
    [{"v": 0.5, "w": 1.0}, {"x": 1.0, "theta": -2.0, "v": -0.3, "w": 2.5}],
    ids=["v0.5-w1", "mixed"],
)
def test_zero_torques_without_disturbance_conserve_kinetic_energy(initial_state):
    env = make(
        action_mode="torques",
        scenario={"disturbance": None, "fault": None},
        divergence_bound=1e6,  # let the free robot roll the whole episode
    )
    _, info = env.reset(seed=0, options={"initial_state": initial_state})
    assert info["velocity"] == (initial_state["v"], initial_state["w"])
    core = env.unwrapped.core
    e0 = core.kinetic_energy()
    assert e0 > 0
    m0, i0 = info["params"]["m0"], info["params"]["I0"]
    assert e0 == pytest.approx(0.5 * m0 * initial_state["v"] ** 2 + 0.5 * i0 * initial_state["w"] ** 2, rel=1e-14)
    zero = np.zeros(2, np.float32)
    worst, steps = 0.0, 0
    while True:
        _, _, term, trunc, info = env.step(zero)
        steps += 1
        assert info["torques"] == (0.0, 0.0)
        worst = max(worst, abs(core.kinetic_energy() - e0) / e0)
        if term or trunc:
            break
    assert not term and steps == 400
    assert worst <= 1e-9, f"kinetic energy drifted by {worst:.3e} (relative)"


# --- paper numbers vs the Rust example -----------------------------------------------


def _run_env_episode(controller, gain_source, T, seed, control_period=0.05):
    steps = int(round(T / control_period))
    env = make(
        inner_controller=controller,
        gain_source=gain_source,
        scenario="paper",
        episode_seconds=T,
        control_period=control_period,
        max_episode_steps=steps,
    )
    _, info = env.reset(seed=seed)
    infos = [info]
    action = np.zeros(3, np.float32)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(action)
        infos.append(info)
        n += 1
        if term or trunc:
            break
    assert n == steps and trunc and not term, f"{controller}/{gain_source}: ended after {n} steps"
    return env.unwrapped.metrics(), infos


def _check_printed(rows, controller, gain_source, T, m):
    row = rows[(controller, gain_source, float(T))]
    got = {
        "rmse_x": f"{m['rmse_x']:.4f}",
        "rmse_y": f"{m['rmse_y']:.4f}",
        "post_fault_rmse": f"{m['post_fault_rmse']:.4f}",
        "effort": f"{m['effort']:.2f}",
        "chattering": f"{m['chattering']:.2f}",
    }
    want = {k: row[k] for k in got}
    assert got == want, f"{controller}/{gain_source}/T={T}: env {got} vs Rust example {want}"
    assert m["diverged"] is row["diverged"] is False


@pytest.mark.slow  # paper_reference builds and runs examples/paper.rs (about 2 min)
@pytest.mark.parametrize("gain_source", PAPER_GAIN_SOURCES)
@pytest.mark.parametrize("controller", INNER_CONTROLLERS)
@pytest.mark.parametrize("T", [15.0, 20.0])
def test_paper_table_matches_rust_example(paper_reference, paper_seed, controller, gain_source, T):
    rows, _, _ = paper_reference
    m, _ = _run_env_episode(controller, gain_source, T, paper_seed)
    _check_printed(rows, controller, gain_source, T, m)


def test_fixed_gain_paper_metrics_are_seed_independent():
    a, _ = _run_env_episode("asmc", "fixed", 20.0, 0)
    b, _ = _run_env_episode("asmc", "fixed", 20.0, 12345)
    assert a == b


CSV_COLS = {
    "pose": ("x", "y", "theta"),
    "ref_pose": ("x_r", "y_r", "theta_r"),
    "velocity": ("v", "w"),
    "gains": ("Kx", "Ky", "Ktheta"),
    "torques": ("tau_R", "tau_L"),
}


@pytest.mark.slow  # paper_reference builds and runs examples/paper.rs (about 2 min)
@pytest.mark.parametrize("gain_source", PAPER_GAIN_SOURCES)
@pytest.mark.parametrize("controller", INNER_CONTROLLERS)
def test_paper_time_series_matches_rust_csv(paper_reference, paper_seed, controller, gain_source):
    rows, csvs, _ = paper_reference
    series = csvs[(controller, gain_source)]
    m, infos = _run_env_episode(controller, gain_source, 20.0, paper_seed, control_period=0.01)
    assert len(infos) == len(series) == 2001
    worst = {}
    for i, (info, row) in enumerate(zip(infos, series)):
        assert info["t"] == pytest.approx(row["t"], abs=1e-12), f"row {i}"
        for key, cols in CSV_COLS.items():
            for j, c in enumerate(cols):
                d = abs(info[key][j] - row[c])
                worst[c] = max(worst.get(c, 0.0), d)
    # x, y exactly (Rust prints shortest round-trip floats); the others to 1e-12
    assert worst["x"] == 0.0 and worst["y"] == 0.0, f"pose deviates from the CSV: {worst}"
    bad = {c: d for c, d in worst.items() if d > 1e-12}
    assert not bad, f"columns deviating from the CSV by > 1e-12: {bad}"
    # the 10 ms run reproduces the table's (50 ms) numbers as well
    _check_printed(rows, controller, gain_source, 20.0, m)
    # and the RMSE recomputed from the sampled poses equals the env's metric
    ex = np.array([r["x_r"] - r["x"] for r in series])
    ey = np.array([r["y_r"] - r["y"] for r in series])
    assert math.sqrt(np.mean(ex * ex)) == pytest.approx(m["rmse_x"], rel=1e-12)
    assert math.sqrt(np.mean(ey * ey)) == pytest.approx(m["rmse_y"], rel=1e-12)


def test_control_period_does_not_change_the_physics():
    """Fixed gains: a 10 ms and a 50 ms control period give the same metrics bitwise
    (the gains are held and the RK4 step is physics_dt either way)."""
    a, _ = _run_env_episode("smc", "fixed", 20.0, 0, control_period=0.05)
    b, _ = _run_env_episode("smc", "fixed", 20.0, 0, control_period=0.01)
    for k in ("rmse_x", "rmse_y", "post_fault_rmse", "effort", "chattering", "max_position_error"):
        assert a[k] == b[k], k
