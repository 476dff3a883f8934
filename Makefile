# medrob_gym — the two set-up commands a new user needs: `make leaderboard` and `make test`.
# Each creates .venv when missing and installs the project (with its dev extras) into it.
# A second run reuses the venv: the install stamp is keyed on pyproject.toml's content.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell $(PYTHON) -c "import hashlib,sys;print(hashlib.sha1(open('pyproject.toml','rb').read()).hexdigest()[:12])")
# torch: the pinned CPU wheel is installed first (it is on the local disk); pyproject keeps an
# open range (torch>=2.3), which the pinned version satisfies, so pip installs no CUDA build.
TORCH_PIN := torch==2.13.0
export MUJOCO_GL ?= egl
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: venv test test-slow lint typecheck bench leaderboard clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH_PIN)
	$(BIN)/python -m pip install -q -e '.[dev]'
	@rm -f $(VENV)/.installed-*
	@touch $@

lint: $(STAMP)
	$(BIN)/ruff check medrob_gym baselines tests
	$(BIN)/ruff format --check medrob_gym baselines tests

typecheck: $(STAMP)
	$(BIN)/mypy medrob_gym baselines

test: lint typecheck
	$(BIN)/python -m pytest -q -m "not slow" -n 2 --dist loadfile

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

bench: $(STAMP)
	$(BIN)/medrob bench

leaderboard: $(STAMP)
	$(BIN)/medrob leaderboard --profile quick --out results/leaderboard

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
