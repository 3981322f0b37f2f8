"""training/figures.py, the evaluation's figures, read at a glance: the key policies in
small multiples and the rest apart, a legend for every encoding, a marker where a run
diverged, and nothing cut off. Drawn from real episodes: two `ood` entries on which
some baselines diverge."""

from __future__ import annotations

import types

import numpy as np
import pytest

import ddmr_env
from test_training import assert_png, load_script

#: ood entries 0 and 3: K0 under ASMC survives the first and diverges on the second.
ENTRIES = [0, 3]


def _spec(label, kind, controller, gain_source):
    return types.SimpleNamespace(label=label, kind=kind, controller=controller, gain_source=gain_source)


@pytest.fixture(scope="module")
def evaluated():
    entries = [ddmr_env.load_suite("ood")[i] for i in ENTRIES]
    specs = [_spec("agent-k0", "model", "asmc", "agent")] + [
        _spec(f"{b} / ASMC", "baseline", "asmc", b) for b in ("fixed", "tuned", "nn_tuner", "nn_tuner_tuned")
    ]
    results = {}
    for s in specs:
        policy = (lambda obs: np.zeros(3)) if s.kind == "model" else s.gain_source
        r = ddmr_env.evaluate(policy, entries, progress=False, record=True, inner_controller="asmc")
        r["trace_episodes"] = r["episodes"]
        results[s.label] = r
    return specs, results, entries


@pytest.fixture
def captured(monkeypatch):
    """The figures `_save` would write, kept open: {title: figure}."""
    fg = load_script("figures")
    figs = {}

    def keep(fig, path):
        figs[path] = fig

    monkeypatch.setattr(fg, "_save", keep)
    yield fg, figs
    import matplotlib.pyplot as plt

    for f in figs.values():
        plt.close(f)


def _legend_texts(fig):
    return [t.get_text() for lg in fig.legends for t in lg.get_texts()]


def test_key_policies_are_the_agent_the_best_classical_k0_and_the_nn_tuner(evaluated):
    fg = load_script("figures")
    specs, results, _ = evaluated
    key, rest, roles = fg.key_policies(specs, results)
    scores = {s.label: results[s.label]["aggregate"]["score"]["mean"] for s in specs[1:]}
    best = min(scores, key=scores.get)
    # the agent, the best classical, then K0 and the NN tuner under its loop (once each)
    want = ["agent-k0", best] + [x for x in ("fixed / ASMC", "nn_tuner / ASMC") if x != best]
    assert [s.label for s in key] == want
    assert [s.label for s in rest] == [s.label for s in specs if s not in key]
    assert roles["fixed / ASMC"].startswith("K0") or roles["fixed / ASMC"].startswith("best classical")
    assert roles["agent-k0"] == "agent: agent-k0"


def test_trajectories_are_small_multiples_with_divergence_marked_where_it_happens(evaluated, captured):
    fg, figs = captured
    specs, results, entries = evaluated
    key, _, roles = fg.key_policies(specs, results)
    fg.plot_trajectories("traj.png", key, results, entries, roles, "ood")
    fig = figs["traj.png"]
    axes = np.array(fig.axes).reshape(len(key), len(entries))  # a row per policy
    diverged = [
        (i, j) for i, s in enumerate(key) for j in range(len(entries)) if results[s.label]["episodes"][j]["diverged"]
    ]
    assert diverged, "the chosen entries should make some policy diverge"
    for i, s in enumerate(key):
        for j in range(len(entries)):
            ax = axes[i][j]
            pose = results[s.label]["traces"][j]["pose"]
            crosses = [ln for ln in ax.get_lines() if ln.get_marker() == "X"]
            if (i, j) in diverged:
                assert len(crosses) == 1, f"{s.label}, episode {j}: no divergence marker"
                np.testing.assert_allclose(crosses[0].get_xydata()[-1], pose[-1, :2])
            else:
                assert not crosses, f"{s.label}, episode {j} did not diverge but is marked"
            # each panel draws exactly its own policy's path (plus the reference)
            paths = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == len(pose)]
            assert any(np.array_equal(ln.get_xydata(), pose[:, :2]) for ln in paths)
    legend = _legend_texts(fig)
    for want in ["reference path", "diverged (the run ends here)", "robot at fault onset"] + [
        f"robot path, {roles[s.label]}" for s in key
    ]:
        assert want in legend, f"{want!r} missing from the legend {legend}"


def test_series_mark_divergence_and_the_metrics_legend_names_colour_and_hatching(evaluated, captured):
    fg, figs = captured
    specs, results, entries = evaluated
    key, rest, roles = fg.key_policies(specs, results)
    fg.plot_series("err.png", key, results, entries, roles, "ood", [("e [m]", fg._pos_err, False)], "Errors")
    crosses = [ln for ax in figs["err.png"].axes for ln in ax.get_lines() if ln.get_marker() == "X"]
    n_div = sum(results[s.label]["episodes"][j]["diverged"] for s in key for j in range(len(entries)))
    assert len(crosses) == n_div > 0
    fg.plot_metrics("metrics.png", specs, results, "ood")
    legend = _legend_texts(figs["metrics.png"])
    for want in ("colour: agent-k0", "colour: ASMC velocity loop", "hatch: K0 (fixed)", "hatch: NN tuner from K0"):
        assert want in legend, f"{want!r} missing from {legend}"
    handles = [h for lg in figs["metrics.png"].legends for h in lg.legend_handles]
    assert "//" in [getattr(h, "get_hatch", lambda: None)() for h in handles]
    fg.plot_others("others.png", rest, results, entries, fg._styles(specs), "ood")
    assert set(_legend_texts(figs["others.png"])) >= {s.label for s in rest}


def test_write_figures_saves_every_figure_whole(evaluated, tmp_path, monkeypatch):
    fg = load_script("figures")
    specs, results, entries = evaluated
    monkeypatch.setattr(ddmr_env, "load_suite", lambda suite: entries)
    figs = fg.write_figures(str(tmp_path), specs, results, "ood", len(entries))
    assert sorted(figs) == sorted(["metrics", "trajectories", "errors", "torques", "gains", "velocities", "others"])
    for path in figs.values():
        assert_png(path)
    saved = []
    real_savefig = __import__("matplotlib.figure").figure.Figure.savefig
    monkeypatch.setattr(
        "matplotlib.figure.Figure.savefig", lambda self, *a, **k: saved.append(k) or real_savefig(self, *a, **k)
    )
    fg.write_figures(str(tmp_path), specs, results, "ood", len(entries))
    # saved whole: the box drawn tight around everything, titles and legends included
    assert len(saved) == len(figs) and all(k.get("bbox_inches") == "tight" for k in saved), saved


# --- the render ---------------------------------------------------------------------------


def test_render_has_a_colour_legend_and_marks_where_the_run_diverged():
    from ddmr_env import render

    e = ddmr_env.load_suite("ood")[3]  # K0 under the PID loop diverges at 3.7 s
    env = ddmr_env.DDMRFaultEnv(
        scenario=ddmr_env.Scenario.from_dict(e["scenario"]),
        gain_source="fixed",
        inner_controller="pid",
        render_mode="rgb_array",
    )
    env.reset(seed=e["seed"])
    while True:
        _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
        if term or trunc:
            break
    assert info["diverged"]
    frame = env.render()
    env._last_info = dict(info, diverged=False)
    calm = env.render()
    # the cross (pure black) is where the two frames differ, besides the text overlay
    diff = np.any(frame != calm, axis=2)
    diff[:60, :] = False
    ys, xs = np.nonzero(diff)
    assert len(ys) > 20 and np.all(frame[ys, xs] == render.DIVERGED)
    # the legend, lower left: a swatch of every colour it names
    corner = frame[-100:, :40].reshape(-1, 3)
    for colour, name in render.LEGEND:
        assert np.any(np.all(corner == colour, axis=1)), f"no {name!r} swatch in the legend"
