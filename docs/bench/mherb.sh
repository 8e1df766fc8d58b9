#!/usr/bin/env bash
# Same-run comparison with the C++ peer for docs/performance.md: builds
# docs/bench/mherb_step.cpp against a checkout of mherb/kalman
# (https://github.com/mherb/kalman, headers only) and Eigen 3.4 (the PyPI
# wheel `cmeel-eigen` ships the headers), at -O3 and -O3 -march=native (both
# with -DNDEBUG), builds ukf-core's step_loop example for the default target,
# for -C target-cpu=native, and for -C target-cpu=native with ukf-core's
# `fma` feature (fused multiply-adds; other last bits), then runs all of
# them interleaved, ROUNDS rounds of STEPS steps (300,000 unless given; many short rounds catch more
# of a shared machine's quiet moments), and prints each build's best and
# worst ns per predict+update. With valgrind on the PATH it also counts the peer's
# instructions per step (-O3 build; valgrind cannot run the AVX-512 one).
#
#   pip download --no-deps cmeel-eigen -d /tmp/eigen && unzip -q /tmp/eigen/*.whl -d /tmp/eigen
#   bash docs/bench/mherb.sh /path/to/kalman /tmp/eigen/cmeel.prefix/include/eigen3 [ROUNDS [STEPS]]
set -euo pipefail
kalman=${1:?path to a checkout of mherb/kalman}
eigen=${2:?path to the Eigen 3.4 include directory}
rounds=${3:-5}
steps=${4:-300000}
root=$(cd "$(dirname "$0")/../.." && pwd)
out=$(mktemp -d)
inc=(-I"$kalman/include" -I"$eigen")
g++ -O3 -DNDEBUG "${inc[@]}" "$root/docs/bench/mherb_step.cpp" -o "$out/mherb_o3"
g++ -O3 -march=native -DNDEBUG "${inc[@]}" "$root/docs/bench/mherb_step.cpp" -o "$out/mherb_native"
(cd "$root" && env -u RUSTFLAGS cargo build --release -q -p ukf-core --example step_loop)
(cd "$root" && RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR=target/bench-native \
    cargo build --release -q -p ukf-core --example step_loop)
(cd "$root" && RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR=target/bench-native-fma \
    cargo build --release -q -p ukf-core --features fma --example step_loop)
ours=$root/target/release/examples/step_loop
native=$root/target/bench-native/release/examples/step_loop
fused=$root/target/bench-native-fma/release/examples/step_loop
runs=(
  "ukf-core additive, default target|$ours $steps additive"
  "ukf-core reuse, default target|$ours $steps reuse"
  "ukf-core additive, target-cpu=native|$native $steps additive"
  "ukf-core reuse, target-cpu=native|$native $steps reuse"
  "ukf-core additive, target-cpu=native, feature fma|$fused $steps additive"
  "ukf-core reuse, target-cpu=native, feature fma|$fused $steps reuse"
  "ukf-core additive, FactorOrder::Sequential, default target|$ours $steps sequential"
  "ukf-core reuse, FactorOrder::Sequential, default target|$ours $steps reuse_sequential"
  "ukf-core additive, FactorOrder::Sequential, target-cpu=native|$native $steps sequential"
  "ukf-core reuse, FactorOrder::Sequential, target-cpu=native|$native $steps reuse_sequential"
  "mherb/kalman, -O3|$out/mherb_o3 $steps"
  "mherb/kalman, -O3 -march=native|$out/mherb_native $steps"
)
for r in $(seq 1 "$rounds"); do
  for run in "${runs[@]}"; do
    name=${run%%|*}
    # shellcheck disable=SC2086
    us=$(${run#*|} | sed -E 's/.*steps, ([0-9.]+) µs.*/\1/')
    echo "$name|$us"
  done
done | awk -F'|' '{v = $2 * 1000; if (!($1 in lo) || v < lo[$1]) lo[$1] = v; if (!($1 in hi) || v > hi[$1]) hi[$1] = v}
  END {for (k in lo) printf "| %s | %.0f | %.0f |\n", k, lo[k], hi[k]}' | sort
if command -v valgrind > /dev/null; then
  count() { valgrind --tool=callgrind --callgrind-out-file=/dev/null "$@" 2>&1 | sed -n 's/.*Collected : //p' | tr -d ,; }
  a=$(count "$out/mherb_o3" 2000)
  b=$(count "$out/mherb_o3" 12000)
  echo "mherb/kalman -O3: $(( (b - a) / 10000 )) instructions per predict+update"
fi
rm -rf "$out"
