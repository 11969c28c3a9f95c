# One command for the main job, one for the tests; both set up on first use.
PYTHON ?= python3
VENV ?= .venv
VPY := $(VENV)/bin/python

.PHONY: setup demo test test-fast bench soak golden eval clean

setup:
	@$(PYTHON) tools/bootstrap.py

demo: setup
	$(VPY) -m catheter_bringup.demo $(DEMO_ARGS)

# Every test, two at a time (each on its own ROS domain: 15-18 minutes on 2 cores), then the
# 15 slowest. TEST_JOBS=0 runs them one by one (about twice as long).
TEST_JOBS ?= 2
test: setup
	$(VPY) -m pytest -n $(TEST_JOBS) --dist worksteal --durations=15 $(PYTEST_ARGS)

# The pure logic only: no process, no ROS node (about a minute and a half).
test-fast: setup
	$(VPY) -m pytest -m "not processes and not slow" $(PYTEST_ARGS)

# BENCH_ARGS=--quick for a short run, --profile to py-spy the nodes (optional).
bench: setup
	$(VPY) -m bench.run_all $(BENCH_ARGS)

# A soak run of the whole graph on the servo emulator (30 minutes; not part of make test):
# SOAK_ARGS="--minutes 5" for a shorter one. Writes build/soak/results.json.
soak: setup
	$(VPY) -m bench.soak $(SOAK_ARGS)

# Re-record the replay tests' golden bags after a deliberate change of behaviour.
golden: setup
	$(VPY) -m tests.replay.record_golden $(GOLDEN_ARGS)

# The navigator's planner beside its ablation (the reactive entry alone) and the kinematic baseline on 30
# generated anatomies of each family (normal, aaa, fevar) and the bundled scenes, every target from each
# access the scene allows, a control attempt for each OUT_OF_REACH (a table per family and access; the
# costlier methods on the first anatomies only, to fit about 30 minutes on 2 cores): EVAL_ARGS="--quick"
# for a run of a few minutes; --family F... picks the families, --no-bundled leaves out the bundled scenes,
# --scene FILE... evaluates a lab's own scene files instead, --targets NAME... only those targets.
# Writes build/eval/results.json and figures_<family>.png.
eval: setup
	$(VPY) -m catheter_evaluation.evaluate $(EVAL_ARGS)

clean:
	rm -rf $(VENV) $(VENV).lock build install log
