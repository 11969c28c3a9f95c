# One command for the main job, one for the tests; both set up on first use.
PYTHON ?= python3
VENV ?= .venv
VPY := $(VENV)/bin/python

.PHONY: setup demo test test-fast bench soak golden eval clean

setup:
	@$(PYTHON) tools/bootstrap.py

demo: setup
	$(VPY) -m catheter_bringup.demo $(DEMO_ARGS)

# Every test, two at a time (each on its own ROS domain: about 10 minutes on 2 cores), then the
# 15 slowest. TEST_JOBS=0 runs them one by one (about 20 minutes).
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

# The navigator against the kinematic baseline on 30 generated aortas (about 10-15 minutes on 2 cores),
# every target from each access the scene allows (a table per access): EVAL_ARGS="--anatomies 4 --jobs 1"
# for a short run; --family normal|aaa|fevar (default normal) picks the generated family, --scene FILE...
# evaluates a lab's own scene files instead, --targets NAME... only those targets.
# Writes build/eval/results.json and figures.png.
eval: setup
	$(VPY) -m catheter_evaluation.evaluate $(EVAL_ARGS)

clean:
	rm -rf $(VENV) $(VENV).lock build install log
