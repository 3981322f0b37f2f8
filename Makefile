# The README's two commands are `make demo` and `make test`. Both set everything up
# from scratch: a virtualenv in .venv, the Rust extension built by maturin (release),
# and the Python dependencies (the `test` extra brings stable-baselines3 and torch).
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.ddmr-deps
export VIRTUAL_ENV := $(abspath $(VENV))

# (headroom: the clairvoyant planner's bound and the fair MPPI on test, ood, torque)
.PHONY: recipes sweep-residual-score ars ars-broad ars-mix ars-mlp ars-ood ars-gate ars-rescue ars-latch ars-memory selection-probe grid-probe ars-teacher ars-headroom headroom demo test test-fast rust-test py-test typecheck lint wheel-test docs build bench train export-policy paper tune-baselines sweep sweep-smoke leaderboard clean

# Python extras the build installs: `test` (SB3 + torch, Ray Tune, Optuna, RLlib, pytest)
# unless a target needs less; `make demo` only runs the shipped policy, from its exported
# policy.json in NumPy (`demo`: the base dependencies and tyro, no torch).
EXTRAS ?= test

# The shipped policy training/models/ppo_gains is seed 2 of the i13_ppo_gains sweep below (the
# lowest validation score of seeds 0-4, chosen by `training/sweep.py --export-best`): a residual
# gain schedule around the tuned gains; `make train` retrains that run alone.
TRAIN_ARGS ?= --algo ppo --action-mode gains --seed 2 --total-timesteps 1000000 --num-envs 16 --scenario broad --obs-history 4 --k0 tuned --batch-size 512 --target-kl 0.02 --eval-freq 50000

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "maturin>=1.5,<2"
	touch $(STAMP)

# Builds the extension into the venv (cargo is incremental: fast when nothing changed).
# Cargo's progress shows; pip's is quiet (PIP_QUIET: without it pip prints an "Ignoring X:
# markers 'extra == ...' don't match" line per dependency of every extra not asked for);
# pip's warnings and errors still show.
build: $(STAMP)
	@echo "== build: the Python dependencies ($(EXTRAS) extra) into $(VENV), then the Rust core in release =="
	@echo "   (the first time 5-10 min on 2 busy cores, most of it compiling the Rust core; seconds when nothing changed)"
	PIP_QUIET=1 $(VENV)/bin/maturin develop --release --extras $(EXTRAS)

# The main job: the six shipped agents, the PPO gain scheduler, the ARS linear gain
# schedule (training/models/ars_gains, `make ars`), the ARS schedule with one hidden
# layer (training/models/ars_mlp_gains, `make ars-mlp`), the ensemble of its five seeds
# (training/models/ars_mlp_ensemble), that ensemble gated with an ood rescue
# (training/models/ars_gated, `make ars-gate`) and the same gate with its rescue
# fine-tuned under it (training/models/ars_latch, `make ars-latch`), against fixed gains and the NN tuner
# (under ASMC, SMC, PID) on the paper, test and ood suites, plus a rendered episode.
# Measured on this 2-core machine shared with other jobs (load average 8): the rendered
# episode 31 s and the evaluation 6 min (13 policies, 201 suite entries); the first build
# compiles for 5-10 min. With the six agents (18 policies), the machine otherwise idle,
# right after make test in a fresh clone (the build done): the whole target 225 s, the
# evaluation 127 s. The report says which backend ran the policy (NumPy here).
demo: EXTRAS := demo
demo:
	@echo "== make demo: about 15 min from a fresh clone on 2 busy cores (the first build 5-10 min, then about 7 min) =="
	@echo "   It runs one rendered paper episode, then the shipped PPO and ARS gain schedules against the"
	@echo "   classical baselines on the paper, test and ood suites; everything goes to runs/demo/."
	@$(MAKE) --no-print-directory build EXTRAS=demo
	$(PY) -m ddmr_env.demo --out runs/demo/render
	$(PY) training/evaluate.py --models training/models/ppo_gains/model.zip training/models/ars_gains/policy.json training/models/ars_mlp_gains/policy.json training/models/ars_mlp_ensemble/policy.json training/models/ars_gated/policy.json training/models/ars_latch/policy.json --suites paper test ood --out runs/demo
	@echo "== make demo done: runs/demo/report.md (tables, comparisons, figures), runs/demo/render/ =="

test: build rust-test lint py-test typecheck wheel-test recipes

# The check before a commit, in minutes instead of make test's hour: the Rust crate's unit
# tests (`cargo test --release --lib`: the #[cfg(test)] modules of src/, not the integration
# binaries of tests/*.rs) and the pytest files without the tests marked `slow` (the marker is
# registered in pyproject.toml: over ~10 s here, or they build a Rust example with cargo, run
# Ray, rl-zoo3, CleanRL or a training script end to end). make test still runs everything:
# py-test passes no -m, so the marker deselects nothing there. Measured on this 2-core machine
# right after make build: see README "More commands".
test-fast: build
	cargo test --release --lib
	$(PY) -m pytest -m "not slow" tests

rust-test:
	cargo fmt --check
	cargo clippy --release --all-targets --features python -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --features python
	cargo test --release

py-test: build
	$(PY) -m pytest tests

# ruff (config: pyproject.toml [tool.ruff]): lint, and the format check.
lint: build
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# mypy --strict on the package (config: pyproject.toml [tool.mypy]) and stubtest: the
# stubs ddmr_env/_core.pyi against the compiled module.
typecheck: build
	$(VENV)/bin/mypy
	$(PY) -m mypy.stubtest ddmr_env._core

# The abi3 wheel as a user gets it: built by maturin, installed with only its base
# dependencies into a fresh venv, smoke-tested from outside the source tree
# (tests/wheel_smoke.py: gym.make, one episode, evaluate on one suite entry); then, with
# moviepy added, Gymnasium's vector RecordVideo over the native vector env
# (tests/wheel_video_smoke.py: the fresh venv has the newest gymnasium, which has it).
# The wheel is the portable one: manylinux2014 (glibc 2.17), linked by zig (ziglang from
# PyPI) against glibc 2.17's symbols instead of the build machine's; maturin's audit fails
# the build if the library needs anything newer, and the tag is checked below.
# (maturin finds zig as `python3 -m ziglang`, hence the venv first on PATH. Other recipes
# reuse $(WHEEL_DIR)/dist: keep the path.)
WHEEL_DIR := target/wheel-test
WHEEL_TAG := manylinux_2_17
wheel-test: build
	rm -rf $(WHEEL_DIR)
	$(PY) -m pip install --quiet "ziglang>=0.10"
	PATH="$(abspath $(VENV))/bin:$$PATH" $(VENV)/bin/maturin build --release --zig --compatibility manylinux2014 --out $(WHEEL_DIR)/dist
	@ls $(WHEEL_DIR)/dist/ddmr_env-*-abi3-*$(WHEEL_TAG)_*.whl >/dev/null 2>&1 || \
		{ echo "wheel-test: no $(WHEEL_TAG) (manylinux2014) wheel in $(WHEEL_DIR)/dist:"; ls $(WHEEL_DIR)/dist; exit 1; }
	@echo "wheel-test: built $$(cd $(WHEEL_DIR)/dist && ls ddmr_env-*.whl)"
	python3 -m venv $(WHEEL_DIR)/venv
	$(WHEEL_DIR)/venv/bin/python -m pip install --quiet $(WHEEL_DIR)/dist/ddmr_env-*-abi3-*.whl
	cd $(WHEEL_DIR) && venv/bin/python $(abspath tests/wheel_smoke.py)
	$(WHEEL_DIR)/venv/bin/python -m pip install --quiet "moviepy>=1.0"
	cd $(WHEEL_DIR) && venv/bin/python $(abspath tests/wheel_video_smoke.py)

# Every documented recipe from its own install line (README "Recipes", docs/env.md): for each,
# a bare venv, the wheel that wheel-test built installed with exactly that recipe's extra, and its
# documented commands at a tiny budget (tests/recipes.py; logs in target/recipes/).
recipes: wheel-test
	python3 tests/recipes.py --wheel-dir $(WHEEL_DIR)/dist

# The docs site (mkdocs.yml): docs/*.md and the API reference from the docstrings, into
# site/; --strict makes a broken link or anchor fail the build (tests/test_docs.py runs
# it in make test).
docs: EXTRAS := docs
docs: build
	$(VENV)/bin/mkdocs build --strict

# The Rust core alone on criterion (benches/episode.rs: single-Sim episodes, a 1024-env
# Batch on one thread); BENCH_ARGS="--quick" for a fast estimate. The Python-side tables:
# benchmarks/bench_env.py (section 7: native batch vs JAX, needs the `bench` extra) and
# benchmarks/scaling.py.
BENCH_ARGS ?=
bench:
	cargo bench --bench episode -- $(BENCH_ARGS)

train: build
	$(PY) training/train.py $(TRAIN_ARGS) --export training/models/ppo_gains
	$(PY) training/export_policy.py --model training/models/ppo_gains/model.zip

# The shipped model as framework-free JSON (NumPy: ddmr_env.policy; Rust: examples/policy.rs),
# checked against SB3's deterministic actions.
export-policy: build
	$(PY) training/export_policy.py --model training/models/ppo_gains/model.zip

paper: build
	$(PY) training/reproduce_paper.py --out runs/paper

# The classical baselines: Optuna TPE as Ray Tune trials on the validation suite
# -> ddmr_env/baselines/tuned_gains.json (about 4 min on 2 cores).
tune-baselines: build
	$(PY) training/tune_baselines.py

# The training grids on Ray Tune, each resumable (rerun after an interruption): v0.2's
# PPO on the paper's K0 (ppo_gains_1M), then the learned fault-tolerant controllers of
# the leaderboard: residual gain schedules around the tuned gains with a 4-frame
# diagnostic history on the `broad` distribution (PPO 5 seeds, SAC and TD3 3 seeds),
# torques mode (PPO, SAC, 3 seeds), PPO on `random` (3 seeds) and the privileged PPO (2 seeds).
# About 3 h on 2 cores, one trial at a time (the README's run used two sweeps side by side).
I13 := --concurrency 1 --train-args="--obs-history 4 --scenario broad
PPO_ARGS := --num-envs 16 --batch-size 512 --target-kl 0.02 --eval-freq 50000
OFF_ARGS := --num-envs 4 --net-arch 256 256 --learning-starts 5000 --eval-freq 50000
SWEEPS := ppo_gains_1M i13_ppo_gains i13_offpolicy_gains i13_ppo_torques i13_sac_torques i13_ppo_gains_random i13_ppo_gains_privileged
sweep: build
	$(PY) training/sweep.py --name ppo_gains_1M
	$(PY) training/sweep.py --name i13_ppo_gains --algos ppo --action-modes gains --seeds 0 1 2 3 4 --budgets 1000000 $(I13) $(PPO_ARGS) --k0 tuned"
	$(PY) training/sweep.py --name i13_offpolicy_gains --algos sac td3 --action-modes gains --seeds 0 1 2 --budgets 150000 $(I13) $(OFF_ARGS) --k0 tuned"
	$(PY) training/sweep.py --name i13_ppo_torques --algos ppo --action-modes torques --seeds 0 1 2 --budgets 1000000 $(I13) $(PPO_ARGS)"
	$(PY) training/sweep.py --name i13_sac_torques --algos sac --action-modes torques --seeds 0 1 2 --budgets 150000 $(I13) $(OFF_ARGS)"
	$(PY) training/sweep.py --name i13_ppo_gains_random --algos ppo --action-modes gains --seeds 0 1 2 --budgets 500000 --concurrency 1 --train-args="--obs-history 4 --scenario random $(PPO_ARGS) --k0 tuned"
	$(PY) training/sweep.py --name i13_ppo_gains_privileged --algos ppo --action-modes gains --seeds 0 1 --budgets 1000000 $(I13) $(PPO_ARGS) --k0 tuned --observe-fault true"

# Issue 20's recipe (docs/env.md "Training aids"): the residual gain schedule around the tuned
# gains that starts as exactly the tuned baseline (zero mean head, log-std -2, a 50 k-step value
# warm-up) and learns the score itself (reward_mode score); checkpoints chosen by validation score.
# PPO, 5 seeds, the leaderboard's residual-PPO settings (`broad`, H = 4, 16 envs, batch 512).
sweep-residual-score: build
	$(PY) training/sweep.py --name i20_ppo_residual_score --algos ppo --action-modes gains --seeds 0 1 2 3 4 --budgets 1000000 $(I13) $(PPO_ARGS) --recipe residual-score"

# Augmented Random Search on the score (training/ars.py, docs/results.md "Random search on
# the score"): a 30-parameter linear residual gain schedule around the tuned SMC gains,
# five seeds two at a time, each evaluated on test, ood and torque -> runs/ars/runs/s<seed>/
# (rerun after an interruption: each run resumes from its last checkpoint); then the
# leaderboard of those runs against the classical rows -> runs/ars/leaderboard/ (and, where
# make ars-headroom's bound exists, the headroom closed on test and ood ->
# runs/ars/leaderboard_headroom/), and the run with the lowest validation score exported to training/models/ars_gains/ (the shipped one).
ARS_SEEDS ?= 0 1 2 3 4
ars: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --out runs/ars/runs/s{} --eval-suites test ood torque
	$(PY) training/ars.py --export-best training/models/ars_gains --runs runs/ars/runs
	$(PY) training/leaderboard.py --sweeps runs/ars --suites test ood torque --out runs/ars/leaderboard
	$(if $(wildcard runs/headroom),$(PY) training/leaderboard.py --sweeps runs/ars --suites test ood --headroom runs/headroom --out runs/ars/leaderboard_headroom)

# make ars's recipe trained on `broad` (every fault kind: stuck wheels, biases, LOE down to
# 0.2) instead of `random`, five seeds -> runs/ars_broad/, ranked on test, ood and torque
# (headroom closed on test and ood in leaderboard_headroom/ where make ars-headroom's bound
# exists: the bound has no torque row) and, where make ars ran, paired against its runs in
# leaderboard_vs_random/ (one to two hours on 2 cores).
ars-broad: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --scenario broad --out runs/ars_broad/runs/s{} --eval-suites test ood torque
	$(PY) training/leaderboard.py --sweeps runs/ars_broad --suites test ood torque --out runs/ars_broad/leaderboard
	$(if $(wildcard runs/headroom),$(PY) training/leaderboard.py --sweeps runs/ars_broad --suites test ood --headroom runs/headroom --out runs/ars_broad/leaderboard_headroom)
	$(if $(wildcard runs/ars),$(PY) training/leaderboard.py --sweeps runs/ars runs/ars_broad --suites test ood torque --reference "$(ARS_LABEL)" --out runs/ars_broad/leaderboard_vs_random)

# make ars's recipe trained on a mixture: of each iteration's 16 draws, 8 from `random`
# and 8 from `broad` (ars.py --scenario random+broad), five seeds -> runs/ars_mix/, ranked
# and paired like make ars-broad (one to two hours on 2 cores).
ars-mix: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --scenario random+broad --out runs/ars_mix/runs/s{} --eval-suites test ood torque
	$(PY) training/leaderboard.py --sweeps runs/ars_mix --suites test ood torque --out runs/ars_mix/leaderboard
	$(if $(wildcard runs/headroom),$(PY) training/leaderboard.py --sweeps runs/ars_mix --suites test ood --headroom runs/headroom --out runs/ars_mix/leaderboard_headroom)
	$(if $(wildcard runs/ars),$(PY) training/leaderboard.py --sweeps runs/ars runs/ars_mix --suites test ood torque --reference "$(ARS_LABEL)" --out runs/ars_mix/leaderboard_vs_random)

# make ars-mix's mixture with a nonlinear schedule: one tanh layer of 16 units before the
# linear one (ars.py --hidden 16: 211 parameters, so 32 directions, the best 16 kept),
# five seeds -> runs/ars_mlp/, ranked and paired like make ars-mix, and in
# leaderboard_vs_random/ paired against make ars's linear runs (and make ars-mix's, where
# it ran), the run with the lowest validation score exported to training/models/ars_mlp_gains
# and the mean-action ensemble of the five to training/models/ars_mlp_ensemble (ranked as the
# leaderboards' shipped row) (about 55 min on 2 cores).
ars-mlp: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --scenario random+broad --hidden 16 --directions 32 --top 16 --out runs/ars_mlp/runs/s{} --eval-suites test ood torque
	$(PY) training/ars.py --export-best training/models/ars_mlp_gains --runs runs/ars_mlp/runs
	$(PY) training/ars.py --export-ensemble training/models/ars_mlp_ensemble --runs runs/ars_mlp/runs
	$(PY) training/leaderboard.py --sweeps runs/ars_mlp --shipped training/models/ars_mlp_ensemble --suites test ood torque --out runs/ars_mlp/leaderboard
	$(if $(wildcard runs/headroom),$(PY) training/leaderboard.py --sweeps runs/ars_mlp --shipped training/models/ars_mlp_ensemble --suites test ood --headroom runs/headroom --out runs/ars_mlp/leaderboard_headroom)
	$(if $(wildcard runs/ars),$(PY) training/leaderboard.py --sweeps runs/ars $(wildcard runs/ars_mix) runs/ars_mlp --suites test ood torque --reference "$(ARS_LABEL)" --out runs/ars_mlp/leaderboard_vs_random)

# Distribution shift or learner? make ars-mlp's recipe trained on `ood`'s own distribution
# (ars.py --scenario ood; training draws disjoint from the ood suite's) with checkpoints
# chosen on validation_ood (100 further ood draws), five seeds -> runs/ars_ood/, their
# ensemble in runs/ars_ood/ood_ensemble/ (not shipped: it loses test to the tuned gains),
# and the leaderboard of test, ood and torque (headroom closed on test and ood in
# leaderboard_headroom/ where make ars-headroom's bound exists); about 1 h 20 min on 2
# busy cores (1700 CPU s per seed). `ood` is then no longer out of distribution for it:
# a diagnostic, compared with make grid-probe's in-sample constants.
ars-ood: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --scenario ood --eval-suite validation_ood --hidden 16 --directions 32 --top 16 --out runs/ars_ood/runs/s{} --eval-suites test ood torque
	$(PY) training/ars.py --export-ensemble runs/ars_ood/ood_ensemble --runs runs/ars_ood/runs
	$(PY) training/leaderboard.py --sweeps runs/ars_ood --shipped runs/ars_ood/ood_ensemble --suites test ood torque --out runs/ars_ood/leaderboard
	$(if $(wildcard runs/headroom),$(PY) training/leaderboard.py --sweeps runs/ars_ood --shipped runs/ars_ood/ood_ensemble --suites test ood --headroom runs/headroom --out runs/ars_ood/leaderboard_headroom)

# The shipped ensemble (nominal) and make ars-ood's ensemble (rescue) blended by the
# measured position error (now, or its peak so far), the gate's feature, threshold and
# width chosen on validation and validation_ood (training/gate.py, 24 candidates, about
# 3 min on 2 shared cores), shipped as training/models/ars_gated
# and ranked on test, ood and torque (run make ars-ood first).
ars-gate: build
	$(PY) training/gate.py --nominal training/models/ars_mlp_ensemble --rescue runs/ars_ood/ood_ensemble --out runs/ars_gate/gated
	mkdir -p training/models/ars_gated && cp runs/ars_gate/gated/policy.json runs/ars_gate/gated/scores.json runs/ars_gate/gated/provenance.txt training/models/ars_gated/
	$(PY) training/leaderboard.py --sweeps runs/ars_ood --shipped runs/ars_gate/gated --suites test ood torque --out runs/ars_gate/leaderboard
	$(if $(wildcard runs/headroom),$(PY) training/leaderboard.py --sweeps runs/ars_ood --shipped runs/ars_gate/gated --suites test ood --headroom runs/headroom --out runs/ars_gate/leaderboard_headroom)

# A rescue trained under the frozen shipped ensemble (ars.py --nominal: the gated policy
# in every rollout), make ars-ood's recipe otherwise but 60 iterations (24.6 M env steps
# per seed) and checkpoints on validation+validation_ood; five seeds, their ensemble,
# ranked beside make ars-ood's runs (about 1 h 40 min on 2 busy cores).
ars-rescue: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --scenario ood --nominal training/models/ars_mlp_ensemble --eval-suite validation+validation_ood --hidden 16 --directions 32 --top 16 --iterations 60 --out runs/ars_rescue/runs/s{} --eval-suites test ood torque
	$(PY) training/ars.py --export-ensemble runs/ars_rescue/ensemble --runs runs/ars_rescue/runs
	$(PY) training/leaderboard.py --sweeps $(wildcard runs/ars_ood) runs/ars_rescue --shipped runs/ars_rescue/ensemble --suites test ood torque --out runs/ars_rescue/leaderboard
	$(if $(wildcard runs/headroom),$(PY) training/leaderboard.py --sweeps runs/ars_rescue --shipped runs/ars_rescue/ensemble --suites test ood --headroom runs/headroom --out runs/ars_rescue/leaderboard_headroom)

# make ars-ood's five specialists fine-tuned as the rescue of make ars-gate's latch (ars.py
# --nominal --gate-feature position_error_peak, threshold 0.6 m, width 0.3 m; --init: seed
# i starts from make ars-ood's seed i), 8 iterations of 16 directions on 64 draws each
# (6.8 M env steps per seed), checkpoints every 2 on validation+validation_ood; their
# ensemble (the common nominal and latch, the mean of the rescues), shipped as
# training/models/ars_latch and ranked on test, ood and torque (run make ars-ood first;
# about 35 min on 2 cores, five seeds two at a time). Run to 16 iterations, seeds 0 and 1
# scored worse on validation at 10 and 12 than at 8, so the recipe stops at 8.
ars-latch: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --scenario ood --nominal training/models/ars_mlp_ensemble --gate-feature position_error_peak --gate-threshold 0.6 --gate-width 0.3 --init runs/ars_ood/runs/s{}/best --eval-suite validation+validation_ood --eval-every 2 --hidden 16 --directions 16 --top 8 --episodes 64 --iterations 8 --out runs/ars_latch/runs/s{} --eval-suites test ood torque
	$(PY) training/ars.py --export-ensemble runs/ars_latch/ensemble --runs runs/ars_latch/runs
	mkdir -p training/models/ars_latch && cp runs/ars_latch/ensemble/policy.json runs/ars_latch/ensemble/scores.json runs/ars_latch/ensemble/provenance.txt training/models/ars_latch/
	$(PY) training/leaderboard.py --sweeps runs/ars_latch --shipped training/models/ars_latch --suites test ood torque --out runs/ars_latch/leaderboard
	$(if $(wildcard runs/headroom),$(PY) training/leaderboard.py --sweeps runs/ars_latch --shipped training/models/ars_latch --suites test ood --headroom runs/headroom --out runs/ars_latch/leaderboard_headroom)

# make ars-latch's line with a rescue that also reads its memory (ars.py --features
# history-mean+memory: the mean observation since the latch opened and the open steps),
# five seeds and their ensemble, ranked on test, ood and torque, with the headroom where
# runs/headroom exists (run make ars-ood first; about 35 min on 2 cores).
ars-memory: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --scenario ood --nominal training/models/ars_mlp_ensemble --gate-feature position_error_peak --gate-threshold 0.6 --gate-width 0.3 --init runs/ars_ood/runs/s{}/best --features history-mean+memory --eval-suite validation+validation_ood --eval-every 2 --hidden 16 --directions 16 --top 8 --episodes 64 --iterations 8 --out runs/ars_memory_ood/runs/s{} --eval-suites test ood torque
	$(PY) training/ars.py --export-ensemble runs/ars_memory_ood/ensemble --runs runs/ars_memory_ood/runs
	$(PY) training/leaderboard.py --sweeps runs/ars_memory_ood --shipped runs/ars_memory_ood/ensemble --suites test ood torque --out runs/ars_memory_ood/leaderboard
	$(if $(wildcard runs/headroom),$(PY) training/leaderboard.py --sweeps runs/ars_memory_ood --shipped runs/ars_memory_ood/ensemble --suites test ood --headroom runs/headroom --out runs/ars_memory_ood/leaderboard_headroom)

# make ars-latch's line with every checkpoint kept (--eval-every 1 --keep-checkpoints) and
# scored on validation, validation_ood and validation_ood_large, then
# training/selection_probe.py: each checkpoint on ood, what each selection rule picks
# and scores there, beside the starts and the in-sample best checkpoint (PROBE_ITERATIONS=16
# for a longer run; run make ars-ood first; about 45 min on 2 cores for 8 iterations).
PROBE_ITERATIONS ?= 8
selection-probe: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --scenario ood --nominal training/models/ars_mlp_ensemble --gate-feature position_error_peak --gate-threshold 0.6 --gate-width 0.3 --init runs/ars_ood/runs/s{}/best --eval-suite validation+validation_ood+validation_ood_large --eval-every 1 --keep-checkpoints --hidden 16 --directions 16 --top 8 --episodes 64 --iterations $(PROBE_ITERATIONS) --out runs/ars_latch_k/runs/s{}
	$(PY) training/selection_probe.py --runs runs/ars_latch_k/runs $(if $(wildcard runs/headroom),--headroom runs/headroom) --out runs/selection_probe

# The tuned gains re-tuned in-sample on test and ood (training/grid_probe.py: one constant,
# one per fault kind, one per entry), with the share of the headroom each closes where make
# headroom's or make ars-headroom's bound exists (about 2 min on 2 cores).
grid-probe: build
	$(PY) training/grid_probe.py $(if $(wildcard runs/headroom),--headroom runs/headroom) --out runs/grid_probe

# The privileged teacher: make ars's recipe with the fault channel observed (ars.py
# --observe-fault), five seeds -> runs/ars_teacher/, ranked beside make ars's fair runs on
# test and ood (headroom closed where make ars-headroom's bound exists) and, in
# leaderboard_vs_fair/, paired against them on test, ood and torque (about 45 min on 2 cores; run make ars
# first for the fair rows; ARS_SEEDS="0 1 2" for three seeds of each).
# The leaderboard's label of make ars's runs (a variable: its commas would split $(if)).
ARS_LABEL := ARS gains / SMC (21760k) K0=tuned, H=10, ars
ars-teacher: build
	printf '%s\n' $(ARS_SEEDS) | xargs -P 2 -I{} $(PY) training/ars.py --seed {} --observe-fault --out runs/ars_teacher/runs/s{} --eval-suites test ood torque
	$(PY) training/leaderboard.py --sweeps $(wildcard runs/ars) runs/ars_teacher --suites test ood $(if $(wildcard runs/headroom),--headroom runs/headroom) --out runs/ars_teacher/leaderboard
	$(if $(wildcard runs/ars),$(PY) training/leaderboard.py --sweeps runs/ars runs/ars_teacher --suites test ood torque --reference "$(ARS_LABEL)" --out runs/ars_teacher/leaderboard_vs_fair)

# The shipped ARS agent's "headroom closed" with its CI, without training: the bound
# (the gains-mode oracle on test and ood, training/headroom.py --bound-only, cached in
# runs/headroom), the agent evaluated in a one-run sweep layout, and the leaderboard of
# it against the classical rows -> runs/ars_ship/leaderboard/leaderboard.md (about 10 min
# on 2 busy cores, most of it the oracle).
ars-headroom: build
	$(PY) training/headroom.py --bound-only --suites test ood
	mkdir -p runs/ars_ship/runs/s0
	cp training/models/ars_gains/config.json runs/ars_ship/runs/s0/config.json
	$(PY) training/evaluate.py --models training/models/ars_gains/policy.json --suites test ood --baselines --out runs/ars_ship/runs/s0/suites
	$(PY) training/leaderboard.py --sweeps runs/ars_ship --suites test ood --headroom runs/headroom --out runs/ars_ship/leaderboard

# The headroom table (training/headroom.py): the oracle's bound and the fair MPPI on every
# entry of test, ood and torque -> runs/headroom/, README.md and docs/headroom.md (about
# 75 min on 2 cores; rows are cached, so an interrupted run continues).
headroom: build
	$(PY) training/headroom.py --update-readme README.md --update-docs docs/headroom.md

sweep-smoke: build
	$(PY) training/sweep.py --smoke

# The leaderboard from the sweeps above (and make ars's runs, if there) -> runs/leaderboard/leaderboard.md and the tables of docs/leaderboard.md
leaderboard: build
	$(PY) training/leaderboard.py --sweeps $(addprefix runs/sweeps/,$(SWEEPS)) $(wildcard runs/ars) $(if $(wildcard runs/headroom),--headroom runs/headroom) --update-docs docs/leaderboard.md

clean:
	rm -rf $(VENV) target runs out
