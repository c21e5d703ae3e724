# msk-pipeline: every target sets up .venv from pyproject.toml on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
SYNTH  := data/raw/synthetic_shoulder/ground_truth.json
RUNS   := abduction flexion
# Recorded movements (issue 13): two Seth 2019 trials vendored in data/reference/seth2019, the other
# six written from configs/seth2019_template.yaml.in (they read ../shared), and the pyomeca C3D trial.
RECORDED := seth2019_abd01 seth2019_flx01
SETH_SHARED := seth2019_abd02 seth2019_abd03 seth2019_abd21 seth2019_flx02 seth2019_flx03 seth2019_flx21
# the loaded trials' kinematics without the load (docs/recorded_trials.md compares them)
SETH_ZERO := seth2019_abd21_0kg seth2019_flx21_0kg
THESIS := thesis_abduction thesis_flexion thesis_abduction_literal thesis_flexion_literal \
          thesis_abduction_axis thesis_flexion_axis
PYTEST_ARGS ?= -n 2

.PHONY: all setup run test test-fast lint bench profile reproduce synth browser docs clean

all: run

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,lint,dask,mujoco,opensim,mocap,fast]"
	@# compile the interior point's numba kernel into its cache now, not in the first run
	$(BIN)/python -c "from msk_pipeline.core.optimisation import warm_up; print('interior point:', warm_up())"
	touch $(STAMP)

setup: $(STAMP)

# The bundled raw subject is generated, deterministically, not stored.
$(SYNTH): $(STAMP) msk_pipeline/mesh/synth.py scripts/make_synthetic_subject.py
	$(BIN)/python scripts/make_synthetic_subject.py --out data/raw/synthetic_shoulder
synth: $(SYNTH)

## The main job: the pipeline on the bundled subject, both movements, with reports.
run: $(STAMP) $(SYNTH) browser
	for r in $(RUNS) $(THESIS) $(RECORDED); do $(BIN)/msk run configs/$$r.yaml || exit 1; done
	$(BIN)/msk sensitivity configs/thesis_abduction.yaml
	$(BIN)/python scripts/compare_synthetic.py --run abduction
	$(BIN)/python scripts/make_reproduction.py
	$(BIN)/python scripts/check_reports.py reports $(RUNS) $(THESIS) $(RECORDED)

## The test suite (what CI runs).
test: $(STAMP) $(SYNTH) browser
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

## The quick suite while editing: no slow tests, none that need ../shared (under ~2 minutes on 2 cores).
FAST_MARKERS ?= not slow and not shared and not browser
test-fast: $(STAMP) $(SYNTH)
	$(BIN)/python -m pytest -q $(PYTEST_ARGS) -m "$(FAST_MARKERS)"

## Lint and type checks (what CI runs before the tests; configuration in pyproject.toml).
lint: $(STAMP)
	$(BIN)/ruff check msk_pipeline tests scripts benchmarks
	$(BIN)/mypy msk_pipeline

## Headless Chromium for the report test (Debian package; skipped by the test when absent).
browser:
	@command -v chromium >/dev/null 2>&1 || { command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ] && \
	  (apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	  || echo "chromium not installed: the browser test will be skipped"; }

## Speed and memory figures (BENCH name=value unit).  The Dask scale-out check runs a 100,000-evaluation
## Sobol study on 1 and 2 local workers (several minutes on 2 cores; DASK_EVALUATIONS=10000 for a quick look).
DASK_EVALUATIONS ?= 100000
bench: $(STAMP) $(SYNTH)
	for b in benchmarks/bench_*.py; do \
	  case $$b in *bench_dask.py) args="--evaluations $(DASK_EVALUATIONS)";; *) args="";; esac; \
	  $(BIN)/python $$b $$args || exit 1; done

## Where clean-mesh and validate spend their time: cProfile top lines on the bundled subject (and
## BodyParts3D when ../shared is there); the .prof files go to reports/profile/.
profile: $(STAMP) $(SYNTH)
	$(BIN)/python benchmarks/profile_stages.py

## The configs of the Seth 2019 trials read from ../shared (trials 21 carry 2 kg in the hand).
$(SETH_SHARED:%=configs/%.yaml): configs/seth2019_%.yaml: configs/seth2019_template.yaml.in
	sed -e 's/@TRIAL@/$(shell echo $* | tr a-z A-Z)/g; s/@trial@/$*/g; s/@LOAD@/$(if $(filter %21,$*),2,0)/g' $< > $@

$(SETH_ZERO:%=configs/%.yaml): configs/seth2019_%_0kg.yaml: configs/seth2019_template.yaml.in
	sed -e 's/@TRIAL@/$(shell echo $* | tr a-z A-Z)/g; s/@trial@/$*_0kg/g; s/@LOAD@/0/g' $< > $@

## Regenerate every report and the reproduction document from scratch (all eight Seth 2019 trials too).
reproduce: $(STAMP) $(SYNTH) $(SETH_SHARED:%=configs/%.yaml) $(SETH_ZERO:%=configs/%.yaml)
	for r in $(RUNS) $(THESIS) $(RECORDED) $(SETH_SHARED) $(SETH_ZERO); do $(BIN)/msk run --force configs/$$r.yaml || exit 1; done
	if $(BIN)/python -c "import ezc3d" 2>/dev/null; then $(BIN)/msk run --force configs/pyomeca_boxlift.yaml; \
	  else echo "pyomeca_boxlift skipped: reading C3D needs ezc3d (pip install -e '.[mocap]')"; fi
	$(BIN)/python scripts/recorded_trials_summary.py
	$(BIN)/msk sensitivity --no-resume configs/thesis_abduction.yaml
	$(BIN)/msk sensitivity --no-resume configs/abduction.yaml
	$(BIN)/python scripts/fit_origin_offset.py
	$(BIN)/python scripts/make_reproduction.py

clean:
	rm -rf data/processed/*/ data/processed/.msk_cache reports/*/ data/raw/synthetic_shoulder
