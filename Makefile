# Quick start: `make demo` (Table 1 of the paper beside the model) and `make test`.
# Each target creates .venv and installs what is missing (ROS 2 Jazzy wheels included).
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench venv clean

venv: $(STAMP)

$(STAMP): setup.py package.xml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[ros-wheels,test,plots,fast,scale]"
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m srms_core table1
	$(PY) examples/slew_demo.py

test: $(STAMP)
	bash test/run_tests.sh $(PY)

bench: $(STAMP)
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV) build install log *.egg-info
