"""The per-episode boundary, JSON text against dicts: what a suite evaluation pays per
entry to build the entry's scenario and reset the core with it.

``json`` rows take the path the package took before scenarios crossed as dicts (dump the
entry, the core normalises the JSON text, load it, dump it again, the core parses it);
``dict`` rows take today's (``Scenario.from_dict`` validates through
``_core.normalize_scenario``, ``Sim.reset`` converts the dict in ``src/python/convert.rs``);
then the config at construction, the same two ways (``EnvConfig.core`` dumped and
normalised as JSON text, against the dict).
The core still accepts a scenario as JSON text, so both run on one build. Then the whole
``evaluate("tuned", "test")`` for scale. Prints microseconds per entry, alternating the
two paths twice; times on a shared VM are noisy, compare within one run.

    .venv/bin/python benchmarks/boundary.py
"""

from __future__ import annotations

import json
import time
from typing import Any, Callable, Dict, List

import gymnasium as gym

import ddmr_env
from ddmr_env import EnvConfig, Scenario, _core
from ddmr_env.scenario import to_json
from ddmr_env.suites import load_suite


def main() -> None:
    entries: List[Dict[str, Any]] = load_suite("test")
    sim = gym.make("DDMRFault-v0").unwrapped._sim  # type: ignore[attr-defined]

    def json_path(e: Dict[str, Any]) -> None:
        canon = json.loads(_core.normalize_scenario_json(to_json(e["scenario"], "")))
        sim.reset(1, None, to_json(Scenario.from_core_dict(canon)._raw(), ""))

    def dict_path(e: Dict[str, Any]) -> None:
        sim.reset(1, None, Scenario.from_dict(e["scenario"])._fields())

    def per_entry(f: Callable[[Dict[str, Any]], None], repeats: int = 5) -> float:
        t = time.perf_counter()
        for _ in range(repeats):
            for e in entries:
                f(e)
        return (time.perf_counter() - t) / (repeats * len(entries)) * 1e6

    print("| path | scenario + reset per entry [us] |\n|---|---:|")
    for name, f in [("json", json_path), ("dict", dict_path)] * 2:
        print(f"| {name} | {per_entry(f):.1f} |")

    # The config at construction: the JSON text the package built before EnvConfig
    # (the kwargs dumped, normalised by the core, parsed by Sim) against EnvConfig.core.
    kw: Dict[str, Any] = dict(inner_controller="smc", episode_seconds=10.0, obs_history=10, k0=[1.5, 120.0, 4.0])

    def config_json() -> None:
        text = _core.normalize_config_json(json.dumps(EnvConfig(**kw).core))
        _core.Sim(text, "paper")

    def config_dict() -> None:
        _core.Sim(EnvConfig(**kw).core, "paper")

    def per_build(f: Callable[[], None], repeats: int = 2000) -> float:
        t = time.perf_counter()
        for _ in range(repeats):
            f()
        return (time.perf_counter() - t) / repeats * 1e6

    print("\n| path | EnvConfig + Sim per construction [us] |\n|---|---:|")
    for name, g in [("json", config_json), ("dict", config_dict)] * 2:
        print(f"| {name} | {per_build(g):.1f} |")
    t = time.perf_counter()
    ddmr_env.evaluate("tuned", "test")
    dt = time.perf_counter() - t
    print(
        f"\nevaluate('tuned', 'test'): {dt:.2f} s for {len(entries)} entries ({dt / len(entries) * 1e3:.1f} ms per entry)"
    )


if __name__ == "__main__":
    main()
