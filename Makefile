# medrob_gym — the two set-up commands a new user needs: `make leaderboard` and `make test`.
# Each creates .venv when missing and installs the project (with its dev extras) into it.
# A second run reuses the venv: the install stamp is keyed on pyproject.toml's and
# constraints.txt's content. constraints.txt fixes the exact versions of every dependency (the
# stack the CI gate's expected scores were recorded with); pyproject.toml keeps open ranges.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell $(PYTHON) -c "import hashlib;print(hashlib.sha1(open('pyproject.toml','rb').read()+open('constraints.txt','rb').read()).hexdigest()[:12])")
# torch: the pinned CPU wheel is installed first (it is on the local disk); pyproject keeps an
# open range (torch>=2.3), which the pinned version satisfies, so pip installs no CUDA build.
TORCH_PIN := torch==2.13.0
# constraints.txt was frozen on Python 3.11 (some pins, e.g. NumPy 2.4, need >= 3.11): another
# Python installs the newest versions pyproject allows instead, and says so.
LOCK_PY   := 3.11
CONSTRAIN := $(shell $(PYTHON) -c "import sys;print('-c constraints.txt' if '%d.%d' % sys.version_info[:2] == '$(LOCK_PY)' else '')")
export MUJOCO_GL ?= egl
# NumPy's AVX2 kernels on every CPU (its AVX-512 ones differ in the last bits, enough to move a
# recorded score past the CI gate's tolerance): medrob_gym.numpy_kernels.NUMPY_KERNELS_OFF
export NPY_DISABLE_CPU_FEATURES ?= X86_V4 AVX512_ICL AVX512_SPR
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: venv test test-slow lint typecheck bench leaderboard mutation clean

venv: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH_PIN)
	@test -n "$(CONSTRAIN)" || echo "note: constraints.txt is for Python $(LOCK_PY), $(PYTHON) is not; installing the newest allowed versions (the CI gate's expected scores may then differ in their last digits)"
	$(BIN)/python -m pip install -q $(CONSTRAIN) -e '.[dev]'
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

# Mutation testing, one core module at a time (docs/testing.md): its mutants run against the fast
# test files that exercise it (table below; per mutant, mutmut runs only those of these tests that
# call the mutated function). One worker at nice 19; a module takes minutes, e.g.
#   make mutation MODULE=models.control
# MUTANTS (a mutant-name glob; MODULE is then its package.module) and MUTATION_TESTS (test
# files) override the table's choice, e.g. make mutation MUTANTS='medrob_gym.models.control*'
ifdef MUTANTS
_mutants_words := $(subst ., ,$(subst *,,$(patsubst medrob_gym.%,%,$(MUTANTS))))
MODULE ?= $(word 1,$(_mutants_words)).$(word 2,$(_mutants_words))
endif
MODULE ?= models.control
MUTATION_TESTS.models.control       := test_control.py test_mutation_control.py
MUTATION_TESTS.models.kinematics    := test_kinematics.py test_mutation_kinematics.py
MUTATION_TESTS.models.dynamics      := test_dynamics.py test_mutation_dynamics.py
MUTATION_TESTS.predictors.metrics   := test_metrics.py test_mutation_predictors.py
MUTATION_TESTS.predictors.lms       := test_predictors.py test_mutation_predictors.py
MUTATION_TESTS.predictors.kalman    := test_predictors.py test_kalman_reference.py
MUTATION_TESTS.predictors.svr       := test_predictors.py test_svr_reference.py
MUTATION_TESTS.predictors.simple    := test_predictors.py test_mutation_predictors.py
MUTATION_TESTS.predictors.ridge     := test_ridge.py test_predictors.py test_mutation_ridge.py
MUTATION_TESTS.predictors.fast_lane := test_predictors.py test_mutation_ridge.py
MUTATION_TESTS.predictors.protocol  := test_predict_cli.py test_causal.py test_mutation_protocol.py
MUTATION_TESTS.pid.metrics          := test_pid_sim.py test_mutation_pid.py
MUTATION_TESTS.pid.experiments      := test_pid_sim.py test_mutation_pid.py
MUTATION_TESTS.predictors.base      := test_predictors.py test_mutation_predictors.py test_predictor_base.py
MUTATION_TESTS.signals.pairs        := test_signals.py
MUTATION_TESTS.signals.splits       := test_splits.py
MUTATION_TESTS.signals.causal       := test_causal.py test_mutation_signals.py
MUTATION_TESTS.signals.trace        := test_signals.py test_grid_phase.py test_mutation_signals.py
MUTATION_TESTS.teleop.channel       := test_teleop_channel.py test_mutation_teleop_channel.py
MUTATION_TESTS.envs._tracking_core  := test_tracking_env.py test_tracking_causal.py test_mutation_tracking_core.py
MUTATION_TESTS.leaderboard.gate     := test_leaderboard_gate.py test_mutation_gate.py
MUTATION_TESTS.leaderboard.stats    := test_leaderboard_stats.py
MUTANTS ?= medrob_gym.$(MODULE).*
MUTATION_TESTS ?= $(MUTATION_TESTS.$(MODULE))
mutation: $(STAMP)
	@test -n "$(MUTATION_TESTS)" || (echo "mutation: no test files for MODULE=$(MODULE) (Makefile table)"; exit 1)
	@# mutmut caches which test calls which function: a new test selection needs a fresh cache
	@echo "$(MUTATION_TESTS)" | cmp -s - build/mutants/.medrob-tests || rm -rf build/mutants
	@mkdir -p build/mutants && echo "$(MUTATION_TESTS)" > build/mutants/.medrob-tests
	MEDROB_MUTATION_TESTS="$(MUTATION_TESTS)" nice -n 19 $(BIN)/mutmut run --max-children 1 '$(MUTANTS)' \
	  > build/mutmut-$(MODULE).log 2>&1 || (tail -20 build/mutmut-$(MODULE).log; exit 1)
	@$(BIN)/python -c "import collections, fnmatch, subprocess; \
	  out = subprocess.run(['$(BIN)/mutmut', 'results', '--all', 'true'], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True).stdout; \
	  rows = [l.strip().rsplit(': ', 1) for l in out.splitlines() if ': ' in l]; \
	  c = collections.Counter(s for m, s in rows if fnmatch.fnmatch(m, '$(MUTANTS)')); \
	  n = sum(c.values()); print(dict(c)); \
	  print(f'mutation score $(MUTANTS): {c[\"killed\"]} of {n} killed ({100 * c[\"killed\"] / max(n, 1):.1f} %)')" \
	  | tee build/mutation-$(MODULE).txt

leaderboard: $(STAMP)
	$(BIN)/medrob leaderboard --profile quick --out results/leaderboard

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
