# Two commands set everything up on a fresh machine: `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
OUT    ?= out

.PHONY: run test bench sweep diagrams clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

venv: $(VENV)/.installed

## run: the default mission (2.i and 2.ii: both source tables, beacons, house_2022), headless; outputs in $(OUT)/run/
run: $(VENV)/.installed
	$(VENV)/bin/youbot-drake run --scenario house_2022 --out $(OUT)/run --record $(OUT)/run/replay.html

## test: every unit and integration test (CI runs this)
test: $(VENV)/.installed
	$(PY) -m pytest -q

## bench: measured figures (speed, quality); slower than the tests
bench: $(VENV)/.installed
	$(PY) -m benchmarks.station_speed --out $(OUT)/bench
	$(PY) -m benchmarks.grasp_speed --out $(OUT)/bench
	$(PY) -m benchmarks.sensor_speed --out $(OUT)/bench
	$(PY) -m benchmarks.planning_speed --out $(OUT)/bench
	$(PY) -m benchmarks.filter_speed --out $(OUT)/bench
	$(PY) -m benchmarks.scan_matching_speed --out $(OUT)/bench
	$(PY) -m benchmarks.perception_speed --out $(OUT)/bench
	$(PY) -m benchmarks.exploration --localization gps --out $(OUT)/bench
	$(PY) -m benchmarks.exploration --localization beacons --out $(OUT)/bench
	$(PY) -m benchmarks.exploration --localization beacons-5m --out $(OUT)/bench
	$(PY) -m benchmarks.exploration --localization slam --scenarios house_2022 house_diagonal --out $(OUT)/bench
	$(PY) -m benchmarks.phases --localization gps --runs 3 --out $(OUT)/bench
	$(PY) -m benchmarks.second_core --runs 3 --duration 60 --out $(OUT)/bench
	$(PY) -m benchmarks.mission --out $(OUT)/bench
	$(PY) -m benchmarks.mission --tables all --out $(OUT)/bench/all

## sweep: a small sweep on a local Ray (2 workers): 4 random houses, 1.i gps, seeds 0-1; out/sweep/report.md
sweep: $(VENV)/.installed
	$(VENV)/bin/youbot-drake houses --count 4 --seed 0 --out $(OUT)/sweep/houses
	$(VENV)/bin/youbot-drake sweep --scenarios $(OUT)/sweep/houses --seeds 0-1 --localization gps --command explore \
		--max-sim-time 400 --workers 2 --out $(OUT)/sweep

## diagrams: redraw diagrams/ from the built systems
diagrams: $(VENV)/.installed
	$(PY) -m youbot_drake.diagrams diagrams

clean:
	rm -rf $(VENV) $(OUT) *.egg-info
