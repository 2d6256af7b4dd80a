# `make demo` and `make test` each create .venv (Python >= 3.12, found by scripts/find-python) when it is
# missing and install the project editable with its test extra; a changed pyproject.toml reinstalls.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test benchmarks clean

$(STAMP): pyproject.toml
	@test -x $(PY) || { python=$$(scripts/find-python) && echo "creating $(VENV) with $$python" && $$python -m venv $(VENV); }
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $@

demo: $(STAMP)
	$(PY) scripts/demo.py

test: $(STAMP)
	$(PY) -m pytest

benchmarks: $(STAMP)
	$(PY) benchmarks/render.py
	$(PY) benchmarks/encoders.py
	$(PY) benchmarks/task_space.py
	$(PY) benchmarks/control.py

clean:
	rm -rf outputs .pytest_cache
