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
# (tests/cluster/; it starts and stops its own daemons).
DEB_PACKAGES := cmake make g++ pkg-config libceres-dev libeigen3-dev \
  libsuitesparse-dev libgoogle-glog-dev libgflags-dev nlohmann-json3-dev \
  libgtest-dev libgmock-dev libbenchmark-dev chromium fonts-dejavu-core \
  munge slurmctld slurmd slurm-client

.PHONY: all deps configure build test demo bench install format clean

all: build

deps:
	@missing=""; \
	for p in $(DEB_PACKAGES); do \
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

format:
	clang-format -i $$(git ls-files '*.h' '*.cc')

clean:
	rm -rf $(BUILD)
