# The two set-up commands of the README: `make demo` (the main job on the synthetic benchmark) and `make test`.
# Each creates the virtual environment it needs in .venv on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# torch first, pinned: on the project's CPU machines this is a local CPU wheel; a bare `torch` would pull a
# multi-GB CUDA build. On a GPU machine set TORCH_SPEC to the build you want (e.g. TORCH_SPEC=torch).
TORCH_SPEC ?= torch==2.13.0
DEMO_OUT ?= runs/demo

.PHONY: venv demo test test-fast notebooks lab clean

venv: $(BIN)/.installed

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q $(TORCH_SPEC)
	$(BIN)/pip install -q -e ".[all,dev]"
	# TrackEval (reference HOTA in tests, comparison in `mttjdt bench eval`): its declared deps are not needed.
	$(BIN)/pip install -q --no-deps trackeval==1.3.0
	-$(BIN)/rerun analytics disable >/dev/null 2>&1
	touch $@

demo: venv
	$(BIN)/mttjdt demo --out $(DEMO_OUT)

test: venv
	MTTJDT_NB_SIZE=$${MTTJDT_NB_SIZE:-ci} $(BIN)/python -m pytest -q tests notebooks --nbval-lax --nbval-current-env

test-fast: venv
	$(BIN)/python -m pytest -q tests -m "not slow"

# JupyterLab on 127.0.0.1 only; as root (as on the project's machines) it needs --allow-root, given only then.
lab: venv
	$(BIN)/jupyter lab notebooks/ --ip 127.0.0.1 $$( [ "$$(id -u)" = 0 ] && echo --allow-root )

clean:
	rm -rf $(VENV) runs
