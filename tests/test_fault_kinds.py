"""Every fault kind the core declares (`_core.FAULT_KINDS`, from `src/fault.rs`) is
documented, reaches the info under its name with the wheels it touches, and is marked by
the renderer on exactly those wheels. A kind added to `fault_kinds!` is tested here without
editing this file; docs/layout.md "Adding a fault kind" is the recipe."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from conftest import make
from ddmr_env import _core
from ddmr_env.render import FAULT

DOCS = pathlib.Path(__file__).resolve().parent.parent / "docs"

# Parameters that put every kind on the right wheel only: LOE kinds read k_R, k_L, `bias`
# reads bias_R, bias_L, `stuck` reads stuck_wheel. A new kind with a parameter of its own
# gives it a right-wheel-only value here.
RIGHT_WHEEL = {"k_R": 0.5, "k_L": 1.0, "bias_R": 1.5, "bias_L": 0.0, "stuck_wheel": "right"}


def test_the_core_declares_the_documented_kinds():
    kinds = list(_core.FAULT_KINDS)
    assert len(kinds) == len(set(kinds)) >= 4
    model, env = (DOCS / "model.md").read_text(), (DOCS / "env.md").read_text()
    for k in kinds:
        assert f"`{k}`" in model, f"docs/model.md §4 does not describe the fault kind {k!r}"
        assert f'`"{k}"`' in env, f"docs/env.md's info table does not list the fault kind {k!r}"


@pytest.mark.parametrize("kind", list(_core.FAULT_KINDS))
def test_each_kind_reaches_the_info_and_the_renderer_marks_its_wheel(kind):
    fault = {"kind": kind, "onset": 0.5, **RIGHT_WHEEL}
    env = make(render_mode="rgb_array", scenario="nominal", gain_source="fixed")
    _, info = env.reset(seed=0, options={"scenario": {"fault": fault}})
    assert info["fault"]["kind"] == kind
    assert info["fault"]["wheels"] == (True, False)
    assert info["fault"]["active"] is False
    marked = lambda frame: int(np.all(frame == np.array(FAULT, np.uint8), axis=2).sum())  # noqa: E731
    before = marked(env.render())
    for _ in range(20):  # 1 s: past the onset
        _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
        assert not (term or trunc)
    assert info["fault"]["active"] is True
    after = marked(env.render())
    # The legend's swatch is always there; the faulty wheel adds its own pixels.
    assert after > before, f"{kind}: the renderer marked no wheel ({before} -> {after} pixels)"
    env.close()


def test_no_fault_touches_no_wheel():
    env = make(scenario="nominal")
    _, info = env.reset(seed=0)
    assert info["fault"]["kind"] is None and info["fault"]["wheels"] == (False, False)
    env.close()
