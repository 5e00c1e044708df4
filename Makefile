# kpwork: every stage is a notebook executed with papermill; see README.md.
# make reproduce  - all stages in PROFILE (default), then reports/index.html
# make test       - ruff, unit tests + every notebook in the smoke profile
PROFILE ?= default
PYTHON3 ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# make test runs pytest in this many processes (pytest-xdist); one file stays on one worker
TEST_WORKERS ?= 2
STAMP := $(VENV)/.kpwork-installed

# default writes reports/, other profiles reports/<profile>/ so they never mix
ifeq ($(PROFILE),default)
REPORTS := reports
else
REPORTS := reports/$(PROFILE)
endif
export KPWORK_REPORTS := $(abspath $(REPORTS))

RUN = $(PY) -m kpwork.run $(1) --profile $(PROFILE)
METRICS = $(REPORTS)/metrics/$(1).json
# a stage reruns when its notebook, its params, the package modules it imports (followed
# through the package's own imports: src/kpwork/deps.py) or the package's assets change;
# deps.py reads the notebook's .py, since make reads this before it updates the .ipynb from it
STAGE_DEPS = notebooks/$(1).ipynb params/$(PROFILE)/$(1).yaml \
	$(shell $(PYTHON3) src/kpwork/deps.py notebooks/$(1).py) $(STAMP)

.PHONY: all reproduce test unit smoke lab notebooks params-cells index check-reports clean venv calibration pairs inpaint keypoints pose solvepnp control operator discovery verify

all: reproduce

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON3) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $@

venv: $(STAMP)

# ---- notebooks: NN_<name>.py (jupytext percent format) is the source, NN_<name>.ipynb its
# pair, both committed (notebooks/jupytext.toml); an edited .py updates its .ipynb's cells,
# keeping the .ipynb's cell ids (tests/test_notebook_sources.py checks that the two agree)
NOTEBOOKS := $(patsubst %.py,%.ipynb,$(wildcard notebooks/[0-9][0-9]_*.py))

notebooks/%.ipynb: notebooks/%.py | $(STAMP)
	$(VENV)/bin/jupytext --quiet --update --to ipynb $<
	@touch $@

notebooks: $(NOTEBOOKS)

# every notebook's parameters cell written from params/default/<stem>.yaml, then its .ipynb
params-cells: | $(STAMP)
	$(VENV)/bin/python -m kpwork.params
	$(MAKE) notebooks

# ---- stages (one target each; an unchanged stage is skipped) ----
$(call METRICS,01_camera_calibration): $(call STAGE_DEPS,01_camera_calibration)
	$(call RUN,01_camera_calibration)

calibration: $(call METRICS,01_camera_calibration)

# 02 renders through the camera that 01 calibrated
$(call METRICS,02_synthetic_pairs): $(call STAGE_DEPS,02_synthetic_pairs) $(call METRICS,01_camera_calibration)
	$(call RUN,02_synthetic_pairs)

pairs: $(call METRICS,02_synthetic_pairs)

$(call METRICS,03_inpainting): $(call STAGE_DEPS,03_inpainting) $(call METRICS,02_synthetic_pairs)
	$(call RUN,03_inpainting)

inpaint: $(call METRICS,03_inpainting)

$(call METRICS,04_train_keypoints): $(call STAGE_DEPS,04_train_keypoints) $(call METRICS,03_inpainting)
	$(call RUN,04_train_keypoints)

keypoints: $(call METRICS,04_train_keypoints)

# 06 renders its own scene: it reads no file of 01-05
$(call METRICS,06_solvepnp_failure): $(call STAGE_DEPS,06_solvepnp_failure)
	$(call RUN,06_solvepnp_failure)

solvepnp: $(call METRICS,06_solvepnp_failure)

# pose recovery reads stage 01's cameras (data/calibration/<profile>/camera*.json), written
# with its metrics file; the excavator dataset (02) and detector (04) are used when they exist
$(call METRICS,05_pose_recovery): $(call STAGE_DEPS,05_pose_recovery) $(call METRICS,01_camera_calibration) $(call METRICS,04_train_keypoints)
	$(call RUN,05_pose_recovery)

pose: $(call METRICS,05_pose_recovery)

# 07 reads stage 01's cameras and stage 04's detectors (it falls back to projected keypoints
# where a checkpoint is missing, so it must not start while 04 is writing them: make -j)
$(call METRICS,07_control_simulation): $(call STAGE_DEPS,07_control_simulation) $(call METRICS,01_camera_calibration) $(call METRICS,04_train_keypoints)
	$(call RUN,07_control_simulation)

control: $(call METRICS,07_control_simulation)

# 08 and 09 render their own scenes and train their own models: they read no file of 01-07
ifneq ($(wildcard notebooks/08_operator_localisation.py),)
$(call METRICS,08_operator_localisation): $(call STAGE_DEPS,08_operator_localisation)
	$(call RUN,08_operator_localisation)
NEW_STAGES += operator
endif

operator: $(call METRICS,08_operator_localisation)

ifneq ($(wildcard notebooks/09_keypoint_discovery.py),)
$(call METRICS,09_keypoint_discovery): $(call STAGE_DEPS,09_keypoint_discovery)
	$(call RUN,09_keypoint_discovery)
NEW_STAGES += discovery
endif

discovery: $(call METRICS,09_keypoint_discovery)

STAGES := calibration pairs inpaint keypoints pose solvepnp control $(NEW_STAGES)

# the wall time of the whole run goes to $(REPORTS)/run.json and the index
reproduce:
	@mkdir -p $(REPORTS)
	@date +%s.%N > $(REPORTS)/.reproduce-started
	$(MAKE) $(STAGES) PROFILE=$(PROFILE)
	$(PY) -m kpwork.report --started "$$(cat $(REPORTS)/.reproduce-started)"

index: $(STAMP)
	$(PY) -m kpwork.report

smoke:
	$(MAKE) reproduce PROFILE=smoke

# loads index.html and every stage report of $(REPORTS) in headless chromium and checks each
# page (src/kpwork/report_check.py: results block, no stderr, every image loads, modes);
# skips with a message where no chromium is installed
check-reports: $(STAMP)
	$(PY) -m kpwork.report
	$(PY) -m kpwork.report_check --reports $(REPORTS)

# compares the last run's metrics ($(REPORTS)/metrics) with reference/$(PROFILE)/
verify: $(STAMP)
	$(PY) -m kpwork.verify --profile $(PROFILE)

# ---- tests ----
test: $(STAMP)
	$(VENV)/bin/ruff check src tests notebooks tools experiments
	$(VENV)/bin/ruff format --check src tests notebooks tools experiments
	$(PY) -m pytest -q --durations=15 -n $(TEST_WORKERS) --dist loadfile

unit: $(STAMP)
	$(PY) -m pytest -q -m "not notebook"

# OMP_WAIT_POLICY and the AVX2 cap (kpwork.isa) before numpy and torch load: notebooks
# may import them before kpwork sets both; JupyterLab opens the .ipynb and, through
# jupytext, saves its .py with it
lab: $(STAMP) notebooks
	OMP_WAIT_POLICY=PASSIVE $(PY) -c 'import sys, kpwork.isa as i; i.main(sys.argv[1:])' \
		$(VENV)/bin/jupyter lab notebooks/

clean:
	rm -rf reports/*.ipynb reports/*.html reports/figures reports/metrics reports/smoke reports/paper reports/.partial reports/interactive reports/run.json
	rm -rf data/calibration data/models data/inpainted
	find data/synthetic -mindepth 1 -maxdepth 1 ! -name README.md -exec rm -rf {} +
