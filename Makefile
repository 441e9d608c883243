# iloc: the two commands of the quick start, and a few more.
#   make demo   build, then run the main job on the bundled sample in data/
#   make test   build, then run every test (ctest)
# Both first install missing Debian packages when run as root; otherwise
# they print the apt-get line to run and stop.

MAKEFLAGS += --no-print-directory
BUILD ?= build
JOBS ?= 2
ILOC := $(BUILD)/bin/iloc
DEMO_OUT ?= $(BUILD)/demo

# Everything the build, the tests and the benchmarks need (Debian 12);
# chromium (and a font) only for the test that opens the HTML report;
# munge and Slurm only for the test that runs a plan as a job array
# (tests/cluster/; it starts and stops its own daemons); OpenBLAS for
# CHOLMOD's dense kernels (CMakeLists.txt says why).
DEB_PACKAGES := cmake make g++ pkg-config libceres-dev libeigen3-dev \
  libsuitesparse-dev libopenblas-dev libgoogle-glog-dev libgflags-dev nlohmann-json3-dev \
  libgtest-dev libgmock-dev libbenchmark-dev libsimdjson-dev chromium fonts-dejavu-core \
  munge slurmctld slurmd slurm-client

# make fuzz / make sanitize only: clang with libFuzzer and the sanitizers;
# make format / format-check: clang-format.
CHECK_PACKAGES := clang libclang-rt-14-dev clang-format
FUZZ_BUILD ?= build-fuzz
FUZZ_SECONDS ?= 60
# FUZZ_RUNS=N: N inputs per target from a fixed seed instead (reproducible: CI).
FUZZ_RUNS ?=
FUZZ_LIMIT = $(if $(FUZZ_RUNS),-runs=$(FUZZ_RUNS) -seed=1,-max_total_time=$(FUZZ_SECONDS))
SANITIZE_BUILD ?= build-sanitize

.PHONY: all deps check-deps configure build test demo bench install format format-check clean fuzz sanitize

all: build

deps check-deps:
	@missing=""; \
	for p in $(if $(filter check-deps,$@),$(CHECK_PACKAGES),$(DEB_PACKAGES)); do \
	  dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q '^install ok installed' || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "Installing missing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	  else \
	    echo "Missing Debian packages. Install them as root with:"; \
	    echo "  apt-get install -y$$missing"; \
	    exit 1; \
	  fi; \
	fi

$(BUILD)/CMakeCache.txt: | deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release

configure: deps $(BUILD)/CMakeCache.txt

build: configure
	cmake --build $(BUILD) -j $(JOBS)

test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

demo: build
	@sh tools/demo.sh $(ILOC) data $(DEMO_OUT)

bench: build
	@sh bench/run.sh $(BUILD)

install: build
	cmake --install $(BUILD) --prefix $(or $(PREFIX),/usr/local)

# .clang-format is the style the code follows (Google's, 100 columns, the
# includes in the order written). format rewrites the tree; format-check
# (run by .ci/run) fails, naming the lines, where a file is not so formatted.
format: check-deps
	clang-format -i $$(git ls-files '*.h' '*.cc')

format-check: check-deps
	clang-format --dry-run --Werror $$(git ls-files '*.h' '*.cc')

# The readers under libFuzzer with AddressSanitizer and UBSan: the
# differential session reader (fast path = nlohmann::json alone) and the
# file readers (ILC trace, map.json, floor plan, radio map, truth, Plaza,
# Oxford, the WiFi sets), each FUZZ_SECONDS from the
# seeds in tests/fuzz/seeds, data/ and the first 4 KB of a few files of
# ../shared when it is there. A finding stops make, its input in
# $(FUZZ_BUILD)/artifacts/.
SHARED ?= ../shared/data
SHARED_SEEDS = $(SHARED)/ilc/site2/F3/path_data_files/5dd38ffd27889b0006b76aca.txt \
  $(SHARED)/ilc/site2/F4/geojson_map.json $(SHARED)/plaza/Plaza1_TD.txt \
  $(SHARED)/plaza/Plaza1_GT.txt $(SHARED)/steps/oxford/validation/user2_hand_1506421987098.csv \
  $(SHARED)/wifi/feng/database_office_train.csv $(SHARED)/wifi/feng/AP_position.txt \
  $(SHARED)/wifi/sodindoorloc/CETC331/Training_CETC331.csv \
  $(SHARED)/wifi/mannheim/accessPointLocations.txt
fuzz: deps check-deps
	CC=clang CXX=clang++ cmake -S . -B $(FUZZ_BUILD) -DILOC_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
	cmake --build $(FUZZ_BUILD) -j $(JOBS)
	@mkdir -p $(FUZZ_BUILD)/artifacts $(FUZZ_BUILD)/corpus/session $(FUZZ_BUILD)/corpus/files
	@cp tests/fuzz/seeds/*.jsonl data/*/*.session.jsonl $(FUZZ_BUILD)/corpus/session/
	@cp tests/fuzz/seeds/* $(FUZZ_BUILD)/corpus/files/
	@# Small real files too, when ../shared is there: the first 4 KB of a few
	@# of its recordings (read in place, never committed).
	@for f in $(SHARED_SEEDS); do \
	  if [ -f "$$f" ]; then head -c 4096 "$$f" > $(FUZZ_BUILD)/corpus/files/shared-$$(echo "$$f" | tr '/' '_'); fi; \
	done
	GLOG_minloglevel=3 $(FUZZ_BUILD)/bin/session_fuzz $(FUZZ_LIMIT) -max_len=4096 -rss_limit_mb=2048 \
	  -print_final_stats=1 -artifact_prefix=$(FUZZ_BUILD)/artifacts/ $(FUZZ_BUILD)/corpus/session
	GLOG_minloglevel=3 $(FUZZ_BUILD)/bin/file_readers_fuzz $(FUZZ_LIMIT) -max_len=16384 -rss_limit_mb=2048 \
	  -print_final_stats=1 -artifact_prefix=$(FUZZ_BUILD)/artifacts/ $(FUZZ_BUILD)/corpus/files

# The library's tests built with AddressSanitizer and UBSan (gcc, -O1) and
# run: a report fails the test. SANITIZE_TESTS are those that exercise the
# readers, models, factors and filters quickly; the solver and command
# tests are left to make test (their Ceres solves run for minutes under
# ASan on two cores).
SANITIZE_TESTS ?= core_test io_test sim_test factors_test motion_test filters_test radio_test
# Three fingerprinting benches on the public WiFi sets (KNN over thousands
# of scans, 2 minutes in make test) take several times that under ASan; their readers
# run in io_test and under make fuzz.
SANITIZE_SKIP ?= RadioRealData.MannheimSingleAndAveraged:RadioRealData.UjiIndoorLocValidation:RadioRealData.UjiWithRowNumberedBuildingsSetsThemAside
sanitize: deps
	cmake -S . -B $(SANITIZE_BUILD) -DILOC_SANITIZE=ON -DILOC_BUILD_BENCHMARKS=OFF \
	  -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O1 > /dev/null
	cmake --build $(SANITIZE_BUILD) -j $(JOBS) --target $(SANITIZE_TESTS)
	@for t in $(SANITIZE_TESTS); do \
	  echo "== $$t (ASan, UBSan)"; \
	  ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	    $(SANITIZE_BUILD)/bin/$$t --gtest_brief=1 --gtest_filter=-$(SANITIZE_SKIP) || exit 1; \
	done

clean:
	rm -rf $(BUILD) $(FUZZ_BUILD) $(SANITIZE_BUILD)
