# mrslam: one-command set-up, build, test and demo on Debian 12 (run as root on a fresh machine).
#   make demo   - install what is missing, build, run the simulated three-robot team mission
#   make test   - install what is missing, build, run every test suite (gtest, pytest, rostest)
SHELL := /bin/bash
.DEFAULT_GOAL := help
ROOT := $(CURDIR)
VENV := $(ROOT)/.venv
PY := $(VENV)/bin/python
WS := $(ROOT)/.ws
STAMPS := $(ROOT)/.stamps
JOBS ?= 2
WORLD ?= arena2
ROBOTS ?=
export PATH := $(VENV)/bin:$(PATH)

.PHONY: help deps venv build build-tests test demo bench clean

help:
	@echo "make demo    simulated team mission -> out/ (maps, figures, metrics.json)"
	@echo "make test    all tests (gtest, pytest, rostest); per-suite counts"
	@echo "make build   install dependencies and build the catkin workspace .ws/"
	@echo "make bench   run the benchmarks under bench/"

$(STAMPS)/deps: tools/debian-packages.txt tools/install-deps
	@bash tools/install-deps tools/debian-packages.txt
	@mkdir -p $(STAMPS) && touch $@

$(STAMPS)/venv: requirements.txt $(STAMPS)/deps
	@test -x $(PY) || /usr/bin/python3 -m venv --system-site-packages $(VENV)
	@echo "mrslam: installing pinned PyPI packages into .venv"
	@$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	@$(PY) -c "import rospy, numpy, cv2, rosbags, matplotlib" \
	  || { echo "mrslam: .venv cannot import rospy/numpy/cv2/rosbags/matplotlib" >&2; exit 1; }
	@touch $@

deps: $(STAMPS)/deps
venv: $(STAMPS)/venv

build: $(STAMPS)/venv
	@mkdir -p $(WS)/src
	@bash tools/link-package $(ROOT) $(WS)/src/mrslam
	@cd $(WS) && catkin_make -j$(JOBS) -DPYTHON_EXECUTABLE=$(PY) -DCMAKE_BUILD_TYPE=Release \
	  -DCATKIN_ENABLE_TESTING=ON > $(WS)/build.log 2>&1 \
	  || { tail -n 60 $(WS)/build.log; echo "mrslam: catkin_make failed, full log in .ws/build.log" >&2; exit 1; }
	@echo "mrslam: workspace built (source .ws/devel/setup.bash)"

build-tests: build
	@cd $(WS) && catkin_make -j$(JOBS) tests >> $(WS)/build.log 2>&1 \
	  || { tail -n 60 $(WS)/build.log; echo "mrslam: building tests failed, full log in .ws/build.log" >&2; exit 1; }

test: build-tests
	@bash tools/run-tests

demo: build
	@source $(WS)/devel/setup.bash && $(PY) tools/demo.py --world $(WORLD) $(if $(ROBOTS),--robots $(ROBOTS)) --out $(ROOT)/out

bench: build
	@source $(WS)/devel/setup.bash && for b in bench/*; do [ -x "$$b" ] && [ -f "$$b" ] && { echo "== $$b"; "$$b" || exit 1; }; done

clean:
	rm -rf $(WS) $(STAMPS) out test-results
