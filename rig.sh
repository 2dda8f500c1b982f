#!/usr/bin/env bash
# RelayRig's one entry point. On a fresh Debian 12 machine:
#   ./rig.sh demo   installs what is missing, builds, and runs the demo
#   ./rig.sh test   installs what is missing, builds, and runs the whole test suite
# Other verbs: setup, build, bench, help.
set -euo pipefail
cd "$(dirname "$(readlink -f "$0")")"
ROOT=$PWD
BUILD=${RELAYRIG_BUILD_DIR:-$ROOT/build}
JOBS=${RELAYRIG_JOBS:-2}

# Debian packages the project builds and runs with (README, "Dependencies").
DEBIAN_PACKAGES=(
  g++ cmake ninja-build pkg-config git
  libboost-dev nlohmann-json3-dev libeigen3-dev libcli11-dev libspdlog-dev libfmt-dev
  liblcm-dev liblcm-bin
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  libsqlite3-dev sqlite3 libssl-dev
  iproute2 util-linux
  nodejs chromium python3 python3-websockets
)

say() { printf 'rig.sh: %s\n' "$*" >&2; }
# Runs a phase and says how long it took (the README's cold-start figures).
timed() {
  local name=$1; shift
  local t0=$SECONDS
  "$@"
  say "$name took $((SECONDS - t0)) s"
}
die() { say "error: $*"; exit 1; }

as_root() {
  if [ "$(id -u)" = 0 ]; then "$@"
  elif command -v sudo >/dev/null 2>&1; then sudo "$@"
  else die "installing packages needs root (or sudo): $*"; fi
}

setup() {
  local missing=()
  for p in "${DEBIAN_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  # The machine's Node.js may come with its own npm (not Debian's package).
  command -v npm >/dev/null 2>&1 || missing+=(npm)
  if [ ${#missing[@]} -gt 0 ]; then
    say "installing ${#missing[@]} Debian packages: ${missing[*]}"
    local t0=$SECONDS
    as_root apt-get update -qq || die "apt-get update failed: is the Debian package archive reachable?"
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" \
      >/dev/null || die "apt-get install failed for: ${missing[*]}"
    say "apt-get update and install took $((SECONDS - t0)) s"
  fi
  # The Node.js on PATH runs the headless-browser test (tests/web): say here, not in a failing test, when it is
  # outside the engines.node of a package web/package-lock.json pins (Debian 12's nodejs is 18).
  local node_check
  node_check=$(node web/check_pins.cjs engines --lock web/package-lock.json 2>&1) || die "$node_check"
  # npm ci again when web/node_modules is absent or holds other versions than the lock (after a pin changed).
  if ! node web/check_pins.cjs installed --lock web/package-lock.json --node-modules web/node_modules 2>/dev/null; then
    say "installing the dashboard's npm packages (web/package-lock.json)"
    (cd web && npm ci --no-audit --no-fund --loglevel=error) || die "npm ci failed in web/"
  fi
}

build() {
  if [ ! -f "$BUILD/build.ninja" ]; then
    cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRELAYRIG_WERROR=ON >/dev/null \
      || die "cmake configure failed (see above)"
  fi
  cmake --build "$BUILD" -j "$JOBS" || die "build failed (see above)"
}

# Runs "$@" in a private network namespace with only loopback, and a multicast
# route on it, so that LCM's UDP multicast stays inside (and ttl=0 keeps it on
# the host anyway). Root uses a plain net namespace; others a user namespace.
in_private_net() {
  local inner='ip link set lo up && ip route add 239.0.0.0/8 dev lo && exec "$@"'
  if [ "$(id -u)" = 0 ]; then unshare --net -- bash -c "$inner" bash "$@"
  else unshare -rn -- bash -c "$inner" bash "$@"; fi
}

run_tests() {
  in_private_net ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" --timeout 300 --no-tests=error
}

# The real-time path and everything that parses outside input, again under
# AddressSanitizer and UBSan (the fuzz tests of the codec run here too).
SANITIZED_TESTS=(test_bus test_codec_fuzz test_firmware test_link test_store test_rig test_accept plantsim_input_test)
sanitize() {
  local dir=$ROOT/build-sanitize
  if [ ! -f "$dir/build.ninja" ]; then
    cmake -S "$ROOT" -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS="-O1" -DRELAYRIG_SANITIZE=ON \
      -DRELAYRIG_BUILD_BENCHMARKS=OFF -DRELAYRIG_TEST_FOLDERS="bus;firmware;link;store;rig;accept;plantsim" >/dev/null \
      || die "cmake configure of the sanitizer build failed"
  fi
  cmake --build "$dir" -j "$JOBS" --target "${SANITIZED_TESTS[@]}" || die "sanitizer build failed"
  local t
  for t in "${SANITIZED_TESTS[@]}"; do
    say "sanitizers: $t"
    in_private_net env ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
      "$dir/tests/$t" --gtest_brief=1 || die "$t failed under the sanitizers"
  done
}

case "${1:-help}" in
  setup) setup ;;
  build) setup; build ;;
  # The sanitizer stage first, so that CTest's summary closes the output.
  test) timed setup setup; timed build build; timed sanitizers sanitize; timed tests run_tests ;;
  demo) timed setup setup; timed build build; shift; exec "$BUILD/bin/rig" demo "$@" ;;
  bench) setup; build; shift; exec scripts/bench.sh "$@" ;;
  sanitize) setup; sanitize ;;
  _in-private-net) shift; in_private_net "$@" ;;
  help|-h|--help)
    sed -n '2,5p' "$0" | sed 's/^# \{0,1\}//' ;;
  *) die "unknown command '$1': expected demo, test, setup, build, bench or help" ;;
esac
