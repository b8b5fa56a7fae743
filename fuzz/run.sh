#!/usr/bin/env bash
# Runs every fuzz target for a bounded time and appends a table to fuzz/RESULTS.md (issue 17,
# item 6).
#
#   fuzz/run.sh [SECONDS_PER_TARGET]        default 60; TARGETS="dds ktx2" picks targets
#
# Installs cargo-fuzz if missing, seeds fuzz/corpus/ (fuzz/seed.sh), builds all targets once,
# then runs them one after another, each as one libFuzzer process (its default: `-jobs=1` would
# only move the output to fuzz-0.log), with `-max_total_time`. Crash, timeout and out-of-memory
# inputs land in fuzz/artifacts/<target>/; logs in fuzz/logs/. Not part of CI: a minute per
# target is already longer than the rest of .ci/run's budget allows for it.
#
# Environment: SANITIZER (default none: the code under test is safe Rust, so AddressSanitizer
# would mostly halve the speed; `address` to use it), CARGO_FUZZ_TARGET_DIR (default
# fuzz/target), FUZZ_ARGS (extra libFuzzer flags), COMMIT (named in RESULTS.md; default HEAD).
set -euo pipefail
fuzz=$(cd "$(dirname "$0")" && pwd)
cd "$fuzz/.."
seconds=${1:-60}
sanitizer=${SANITIZER:-none}
all=(gltf_import gltf_dependencies exr_sky dds ktx2 sidecar bc6h_block http_range_etag)
read -r -a targets <<<"${TARGETS:-${all[*]}}"
target_dir=${CARGO_FUZZ_TARGET_DIR:-$fuzz/target}

# cargo fuzz passes nightly-only flags (-Zsanitizer, -Cpasses=sancov-module); the only
# toolchain here is stable, which accepts them with RUSTC_BOOTSTRAP.
export RUSTC_BOOTSTRAP=1
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked

"$fuzz/seed.sh" >/dev/null
build=(-s "$sanitizer" --target-dir "$target_dir")
cargo fuzz build "${build[@]}"

mkdir -p "$fuzz/logs"
rows=()
for t in "${targets[@]}"; do
  corpus=$fuzz/corpus/$t
  before=$(find "$corpus" -type f | wc -l)
  artifacts=$fuzz/artifacts/$t
  mkdir -p "$artifacts"
  found_before=$(find "$artifacts" -type f | wc -l)
  extra=()
  if [ -f "$fuzz/dicts/$t.dict" ]; then
    extra+=(-dict="$fuzz/dicts/$t.dict")
  fi
  case $t in
    # Only the headers matter to these parsers; larger inputs are just slower to copy and
    # decode (seed files are cut to this length when loaded).
    dds | ktx2) extra+=(-max_len=8192) ;;
    # Block and header text targets: a few hundred bytes exercise everything.
    bc6h_block | http_range_etag) extra+=(-max_len=512) ;;
    # Room for the DWAB sky (107 KiB); the ZIP skies are cut, or each run would be 100 per second.
    exr_sky) extra+=(-max_len=131072) ;;
  esac
  log=$fuzz/logs/$t.log
  echo "== $t: ${seconds}s from $before corpus files"
  start=$(date +%s)
  set +e
  # shellcheck disable=SC2086 # FUZZ_ARGS is a list of flags
  cargo fuzz run "${build[@]}" "$t" "$corpus" -- \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    "${extra[@]}" ${FUZZ_ARGS:-} >"$log" 2>&1
  rc=$?
  set -e
  elapsed=$(($(date +%s) - start))
  final_stat() { grep -oE "stat::$1: +[0-9]+" "$log" | tail -1 | awk '{print $2}'; }
  execs=$(final_stat number_of_executed_units)
  if [ -z "$execs" ]; then # a crash ends the run before the final stats
    execs=$(grep -oE '^#[0-9]+' "$log" | tail -1 | tr -d '#')
  fi
  speed=$(final_stat average_exec_per_sec)
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | awk '{print $2}')
  after=$(find "$corpus" -type f | wc -l)
  found=$(($(find "$artifacts" -type f | wc -l) - found_before))
  outcome=$([ "$rc" = 0 ] && echo "ok" || echo "stopped (exit $rc): see logs/$t.log")
  echo "   $outcome; ${execs:-?} executions, corpus $before -> $after, $found new artifacts"
  rows+=("| \`$t\` | $elapsed | ${execs:-?} | ${speed:-?} | $before -> $after | ${cov:-?} | $found | $outcome |")
done

results=$fuzz/RESULTS.md
if [ ! -f "$results" ]; then
  {
    echo "# Fuzzing results"
    echo
    echo "One section per run of \`fuzz/run.sh\`, appended by it. Executions are libFuzzer's"
    echo "\`stat::number_of_executed_units\`; corpus is files before and after the run (the run"
    echo "adds what reaches new coverage; it starts from the previous runs' corpus); cov is"
    echo "libFuzzer's last coverage count; artifacts are new crash, timeout or out-of-memory"
    echo "inputs in \`fuzz/artifacts/<target>/\`. Every crash becomes a regression test in the"
    echo "crate that owns the code, named \`issue_17_fuzz_<target>_<what>\`."
  } >"$results"
fi
{
  echo
  echo "## $(date -u +%Y-%m-%d), commit ${COMMIT:-$(git rev-parse --short HEAD 2>/dev/null || echo '?')}: \`TARGETS=\"${targets[*]}\" fuzz/run.sh $seconds\`"
  echo
  echo "$(nproc) cores (shared), sanitizer \`$sanitizer\`, one libFuzzer process per target, one"
  echo "target at a time, seeds from \`fuzz/seed.sh\`${FUZZ_ARGS:+, extra flags \`$FUZZ_ARGS\`}."
  echo
  echo "| target | seconds | executions | exec/s | corpus | cov | artifacts | outcome |"
  echo "|---|---|---|---|---|---|---|---|"
  printf '%s\n' "${rows[@]}"
} >>"$results"
echo "appended to fuzz/RESULTS.md"
