# Two commands on a fresh machine: `make run` (set up + the main job) and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test docs bench calibrate pictures clean

$(STAMP): requirements.txt requirements-ros.txt requirements-dev.txt setup.py test/recording/foxglove/package.json
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements-dev.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	$(BIN)/rerun analytics disable >/dev/null 2>&1  # no internet here: Rerun must not try to report usage (its first-run banner goes to stderr)
	# Foxglove's MCAP reader for the tests; without Node.js those tests skip, saying why
	-command -v npm >/dev/null && cd test/recording/foxglove && npm install --silent --no-audit --no-fund
	touch $(STAMP)

# the main job on the built-in default: the node driven by the paper's overshoot run (MODEL.md s5,
# experiment 1) in real time, recording a bag and saving the Rerun view beside it; then the
# offline figures of the same run
run: $(STAMP)
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST $(BIN)/damper_node --ros-args --params-file config/default.yaml \
	  -p scenario:=paper_step -p record.enabled:=true -p record.path:=out/run -p rerun:=save
	$(BIN)/clutch-damper simulate --scenario paper_step --out out/paper_step

test: $(STAMP) docs
	$(BIN)/python -m pytest -q test

# the documentation (doc/, Sphinx + MyST); warnings are errors, so a broken link fails the tests
docs: $(STAMP)
	$(BIN)/python -m sphinx -W --keep-going -q -b html doc out/doc

bench: $(STAMP)
	$(BIN)/clutch-damper bench --json out/bench.json

# the pictures (doc/images/), from real runs; the Rerun view through Debian's chromium
pictures: $(STAMP)
	$(BIN)/python -m pip install --quiet playwright
	$(BIN)/python doc/scripts/make_pictures.py

calibrate: $(STAMP)
	$(BIN)/clutch-damper calibrate --write config/default.yaml

clean:
	rm -rf $(VENV) out
