# handbridge: `make demo` runs the demo, `make test` the test suite; both install into .venv first.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
EXTRAS ?= dev

.PHONY: demo test install lint proto models figures bench clients
install: $(VENV)/.installed-$(EXTRAS)

$(VENV)/.installed-$(EXTRAS): pyproject.toml setup.py bridge/ik/_dls_kernel.cpp bridge/tracking/_shape_kernel.cpp \
                              bridge/labeling/_view_kernel.cpp bridge/numpy_sum.hpp
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[$(EXTRAS)]"
	touch $@

demo: install                       ## publisher, bridge and live view on loopback, 20 s
	$(BIN)/handbridge demo

test: install                       ## the test suite (CI runs this)
	$(BIN)/python -m pytest -q

lint: install
	$(BIN)/ruff check bridge tests

proto: install                      ## regenerate the protobuf bindings from proto/
	$(BIN)/python -m bridge.wire.generate

# each shipped network's training, once: run by `make models` and written into its model card
PALMP_1 := train --method palmp --downsample stride --epochs 30 --threads 2 --out runs/palmp_s
PALMP_2 := train --method palmp --downsample stride --epochs 12 --lr 5e-4 --threads 2 \
  --init-from runs/palmp_s/best.pt --out runs/palmp_s2
PCA_1   := train --method pca --downsample stride --epochs 30 --threads 2 --out runs/pca_s
RPA_1   := train --method rpa --epochs 16 --threads 1 --out runs/rpa
RPA_2   := train --method rpa --epochs 6 --lr 1e-3 --threads 2 --init-from runs/rpa/best.pt --out runs/rpa2
RPA_3   := train --method rpa --epochs 8 --lr 5e-4 --threads 2 --init-from runs/rpa2/best.pt --out runs/rpa3
RPA_4   := train --method rpa --epochs 20 --lr 5e-4 --threads 2 --init-from runs/rpa3/best.pt --out runs/rpa4
RPA_5   := train --method rpa --epochs 14 --lr 3e-4 --threads 2 --init-from runs/rpa4/best.pt --out runs/rpa5
PALMP_STEPS := PALMP_1 PALMP_2
PCA_STEPS   := PCA_1
RPA_STEPS   := RPA_1 RPA_2 RPA_3 RPA_4 RPA_5
# the steps (names of the variables above) as one shell line, joined by &&
card_command = $(patsubst %;,%,$(subst ; , && ,$(foreach s,$(1),handbridge $($(s));)))

models:                             ## train and export the shipped models (hours on 2 CPU cores)
	$(MAKE) install EXTRAS=train,dev
	for s in $(foreach s,$(PALMP_STEPS) $(PCA_STEPS) $(RPA_STEPS),"$($(s))"); do \
	  $(BIN)/handbridge $$s || exit 1; done
	$(BIN)/handbridge export runs/palmp_s2/best.pt --out models --command "$(call card_command,$(PALMP_STEPS))"
	$(BIN)/handbridge export runs/pca_s/best.pt --out models --command "$(call card_command,$(PCA_STEPS))"
	$(BIN)/handbridge export runs/rpa5/best.pt --out models --command "$(call card_command,$(RPA_STEPS))"
	$(BIN)/python -m bridge.train.quantize models models --methods palmp pca

figures: install                    ## the README's labeling tables and plots (docs/figures)
	$(BIN)/handbridge figures --data ../shared/data/han2018/User4 --out docs/figures

clients: install                    ## build the native client and run the C#, C++ and Python client tests
	clients/check
