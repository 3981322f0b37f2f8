# The README's two commands are `make demo` and `make test`. Both set everything up
# from scratch: a virtualenv in .venv, the Rust extension built by maturin (release),
# and the Python dependencies (the `test` extra brings stable-baselines3 and torch).
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.ddmr-deps
export VIRTUAL_ENV := $(abspath $(VENV))

.PHONY: demo test rust-test py-test build bench train paper tune-baselines sweep sweep-smoke leaderboard clean

# Python extras the build installs: `test` (SB3 + torch, Ray Tune, Optuna, RLlib, pytest)
# unless a target needs less; `make demo` only runs the shipped policy (`sb3`).
EXTRAS ?= test

# The shipped policy training/models/ppo_gains is seed 2 of `make sweep` (the lowest validation
# score of seeds 0-4, chosen by `training/sweep.py --export-best`); `make train` retrains that run alone.
TRAIN_ARGS ?= --algo ppo --action-mode gains --seed 2 --total-timesteps 1000000 --num-envs 16 --batch-size 512 --target-kl 0.02 --eval-freq 25000

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "maturin>=1.5,<2"
	touch $(STAMP)

# Builds the extension into the venv (cargo is incremental: fast when nothing changed).
build: $(STAMP)
	$(VENV)/bin/maturin develop --release --extras $(EXTRAS) --quiet

# The main job: the shipped PPO gain scheduler against fixed gains and the NN tuner
# (under ASMC, SMC, PID) on the paper, test and ood suites, plus a rendered episode.
demo: EXTRAS := sb3
demo: build
	$(PY) -m ddmr_env.demo --out runs/demo/render
	$(PY) training/evaluate.py --models training/models/ppo_gains/model.zip --suites paper test ood --out runs/demo

test: build rust-test py-test

rust-test:
	cargo test --release

py-test: build
	$(PY) -m pytest tests

bench:
	cargo bench --bench episode

train: build
	$(PY) training/train.py $(TRAIN_ARGS) --export training/models/ppo_gains

paper: build
	$(PY) training/reproduce_paper.py --out runs/paper

# The classical baselines: Optuna TPE as Ray Tune trials on the validation suite
# -> ddmr_env/baselines/tuned_gains.json (about 6 min on 2 cores).
tune-baselines: build
	$(PY) training/tune_baselines.py

# The default grid of trainings (PPO, gains mode, seeds 0-4, 1 M steps) on Ray Tune,
# resumable: rerun after an interruption.
sweep: build
	$(PY) training/sweep.py --name ppo_gains_1M

sweep-smoke: build
	$(PY) training/sweep.py --smoke

# The README's leaderboard from the sweep above -> runs/leaderboard/leaderboard.md
leaderboard: build
	$(PY) training/leaderboard.py --sweeps runs/sweeps/ppo_gains_1M

clean:
	rm -rf $(VENV) target runs out
