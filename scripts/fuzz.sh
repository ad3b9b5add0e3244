#!/usr/bin/env bash
# A long fuzzing campaign over every reader (runtime/tests/fuzz.rs): the same driver the test
# command runs for 4 s per reader, here for SECONDS per reader (default 600), in a child process
# capped at 3 GiB of address space. Writes the table of executions, accepted / rejected inputs,
# panics and the slowest execution per reader to scripts/fuzz.last.md with the machine facts.
# Inputs that panic are saved under CRASHES (default /tmp/sgnn-fuzz-crashes); replay one with
#   SGNN_FUZZ_CHILD=1 SGNN_FUZZ_REPLAY=FILE SGNN_FUZZ_TARGET="depth PNG" \
#     cargo test -p sgnn-runtime --test runtime -- fuzz::fuzz_child --exact --ignored --nocapture
#
# Usage:  scripts/fuzz.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
crashes=${CRASHES:-/tmp/sgnn-fuzz-crashes}
mkdir -p "$crashes"
report=$(mktemp)
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/sgnn-target}"
start=$(date +%s)
SGNN_FUZZ_SECONDS=$seconds SGNN_FUZZ_CRASHES=$crashes SGNN_FUZZ_REPORT=$report \
  cargo test -q -p sgnn-runtime --test runtime -- fuzz::readers_survive_mutated_inputs --exact
end=$(date +%s)
{
  echo "# Fuzzing campaign: ${seconds} s per reader"
  echo
  echo "$(date -u +%Y-%m-%d), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'),"
  echo "commit $(git rev-parse --short HEAD), $((end - start)) s in all (test profile: dependencies at opt-level 3)."
  echo "Command: \`scripts/fuzz.sh ${seconds}\`."
  echo
  cat "$report"
} > scripts/fuzz.last.md
rm -f "$report"
cat scripts/fuzz.last.md
