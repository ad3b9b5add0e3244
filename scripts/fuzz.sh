#!/usr/bin/env bash
# A long fuzzing campaign over every reader (runtime/tests/fuzz.rs): the same driver the test
# command runs for 4 s per reader, here for SECONDS per reader (default 600), in a child process
# capped at 3 GiB of address space. Writes the table of executions, accepted / rejected inputs,
# panics and the slowest execution per reader to scripts/fuzz.last.md with the machine facts.
# The test binary is built first and then run on its own (a copy, outside cargo), so the build
# directory stays free for other builds during a long campaign.
# Inputs that panic are saved under CRASHES (default /tmp/sgnn-fuzz-crashes); replay one with
#   SGNN_FUZZ_CHILD=1 SGNN_FUZZ_REPLAY=FILE SGNN_FUZZ_TARGET="depth PNG" \
#     cargo test -p sgnn-runtime --test runtime -- fuzz::fuzz_child --exact --ignored --nocapture
#
# Usage:  scripts/fuzz.sh [SECONDS]
# Env:    EXECS=N  stop each reader after N executions (e.g. 1000000; default: run SECONDS)
#         ONLY="depth PNG,pose text"  only these readers (names as in the table)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
crashes=${CRASHES:-/tmp/sgnn-fuzz-crashes}
mkdir -p "$crashes"
report=$(mktemp)
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/sgnn-target}"
# The readers' inputs are written to a scratch folder per execution: on tmpfs where there is one
# (5 readers × 10⁶ executions took 431 s there: about 3× the rate of the same readers on the
# ext4 /tmp in the campaign before, under a similar load).
if [ -z "${TMPDIR:-}" ] && [ -d /dev/shm ] && [ -w /dev/shm ]; then
  export TMPDIR=/dev/shm
fi
bin=$(cargo test -q -p sgnn-runtime --test runtime --no-run --message-format=json \
  | python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "runtime" and m.get("executable"):
        print(m["executable"])' | tail -1)
[ -x "$bin" ] || { echo "fuzz.sh: no test binary found" >&2; exit 1; }
copy=$(mktemp /tmp/sgnn-fuzz-bin.XXXXXX)
cp "$bin" "$copy"
chmod +x "$copy"
trap 'rm -f "$copy" "$report"' EXIT
start=$(date +%s)
(cd runtime && SGNN_FUZZ_SECONDS=$seconds SGNN_FUZZ_CRASHES=$crashes SGNN_FUZZ_REPORT=$report \
  SGNN_FUZZ_EXECS=${EXECS:-} SGNN_FUZZ_ONLY=${ONLY:-} \
  "$copy" -q fuzz::readers_survive_mutated_inputs --exact)
end=$(date +%s)
limit=""
[ -n "${EXECS:-}" ] && limit=", at most ${EXECS} executions per reader"
{
  echo "# Fuzzing campaign: ${seconds} s per reader${limit}"
  echo
  echo "$(date -u +%Y-%m-%d), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'),"
  echo "commit $(git rev-parse --short HEAD), $((end - start)) s in all (test profile: dependencies at opt-level 3)."
  echo "Command: \`${EXECS:+EXECS=$EXECS }${ONLY:+ONLY=\"$ONLY\" }scripts/fuzz.sh ${seconds}\`."
  echo
  cat "$report"
} > scripts/fuzz.last.md
cat scripts/fuzz.last.md
