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

.PHONY: venv test test-slow lint typecheck bench leaderboard mutation clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH_PIN)
	$(BIN)/python -m pip install -q -e '.[dev]'
	@rm -f $(VENV)/.installed-*
	@touch $@

lint: $(STAMP)
	$(BIN)/ruff check medrob_gym baselines configs tests docs/scripts
	$(BIN)/ruff format --check medrob_gym baselines configs tests docs/scripts

# mypy cannot follow pyproject's package-dir mapping (baselines/ -> medrob_gym.baselines,
# configs/ -> medrob_gym.configs), so it checks a tree of symlinks laid out as the wheel is
typecheck: $(STAMP)
	@rm -rf build/typecheck && $(BIN)/python -c "import os, shutil; \
	  link = lambda a, b: shutil.copytree(a, b, copy_function=os.symlink, dirs_exist_ok=True, \
	    ignore=shutil.ignore_patterns('__pycache__', 'data', 'trained')); \
	  link(os.path.abspath('medrob_gym'), 'build/typecheck/medrob_gym'); \
	  link(os.path.abspath('baselines'), 'build/typecheck/medrob_gym/baselines'); \
	  link(os.path.abspath('configs'), 'build/typecheck/medrob_gym/configs')"
	cd build/typecheck && $(CURDIR)/$(BIN)/mypy --config-file $(CURDIR)/pyproject.toml -p medrob_gym

test: lint typecheck
	$(BIN)/python -m pytest -q -m "not slow" -n 2 --dist loadfile

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

bench: $(STAMP)
	$(BIN)/medrob bench

# Mutation testing of the core modules ([tool.mutmut] in pyproject.toml lists them). A whole run
# takes hours on 2 cores; MUTANTS narrows it to mutant names, e.g.
#   make mutation MUTANTS='medrob_gym.models.control*'
MUTANTS ?=
mutation: $(STAMP)
	@mkdir -p build
	$(BIN)/mutmut run $(MUTANTS) > build/mutmut.log 2>&1 || (tail -20 build/mutmut.log; exit 1)
	@$(BIN)/python -c "import collections, subprocess; \
	  out = subprocess.run(['$(BIN)/mutmut', 'results', '--all', 'true'], capture_output=True, text=True).stdout; \
	  c = collections.Counter(l.rsplit(': ', 1)[1] for l in out.splitlines() if ': ' in l); \
	  n = sum(c.values()); print(dict(c)); print(f'mutation score: {c[\"killed\"]} of {n} killed ({100 * c[\"killed\"] / max(n, 1):.1f} %)')"

leaderboard: $(STAMP)
	$(BIN)/medrob leaderboard --profile quick --out results/leaderboard

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
