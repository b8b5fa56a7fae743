#!/usr/bin/env bash
# The farm's benchmark (services/kiln/BENCH.md, section 8), with real processes on loopback:
#   1. per-job overhead of the farm path against the local executor: a level cut into many
#      tiny tile jobs, baked locally and by one worker (both one thread, cold caches); the
#      difference divided by the jobs the farm ran;
#   2. speed-up of 1 and 2 workers (--threads 1 each) on a many-tile level, for the whole bake
#      (the front jobs, about 2 s, run on the coordinator either way) and for the graph's run
#      on the farm alone (the coordinator's "in X s"), at 256 and 1024 samples.
# Each farm run gets a fresh nats-server (so no completion of an earlier run answers) and a
# fresh coordinator cache; the daemon serving the CAS is shared.
# Usage: scripts/farm-bench/run.sh [KILN_BINARY] [NATS_SERVER_BINARY]
set -euo pipefail
target=${CARGO_TARGET_DIR:-target}
kiln=${1:-$target/debug/kiln}
nats=${2:-$target/nats/nats-server-2.15.1}
work=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$work"; }
trap cleanup EXIT

level() { # DIR SAMPLES TILE_TEXELS
  "$kiln" example "$1" 2>/dev/null
  printf '[layout]\nmax_page_size = 128\n[bake]\nsamples = %s\nbounces = 1\ntile_texels = %s\n[sky]\nradiance = [0.1, 0.1, 0.1]\n' \
    "$2" "$3" > "$1/cornell.kiln.toml"
}
now() { date +%s.%N; }

mkdir -p "$work/cas"
"$kiln" serve "$work/cas" --addr 127.0.0.1:0 --threads 1 > "$work/daemon.out" 2>/dev/null &
pids+=($!)
for _ in $(seq 100); do grep -q listening "$work/daemon.out" 2>/dev/null && break; sleep 0.05; done
cas="http://$(sed -n 's/^listening on //p' "$work/daemon.out")"

start_nats() { # -> sets NATS_URL, NATS_PID
  local d; d=$(mktemp -d -p "$work")
  "$nats" -js -a 127.0.0.1 -p -1 --ports_file_dir "$d" -sd "$d/store" > /dev/null 2>&1 &
  NATS_PID=$!; pids+=($NATS_PID)
  for _ in $(seq 200); do ls "$d"/*_"$NATS_PID".ports > /dev/null 2>&1 && break; sleep 0.02; done
  NATS_URL=$(sed 's/.*"\(nats:[^"]*\)".*/\1/' "$d"/*_"$NATS_PID".ports)
}
start_workers() { # N
  WORKER_PIDS=()
  for i in $(seq "$1"); do
    "$kiln" worker --nats "$NATS_URL" --cas "$cas" --threads 1 --name "w$i" > "$work/w$i.out" 2>/dev/null &
    WORKER_PIDS+=($!); pids+=($!)
  done
  for i in $(seq "$1"); do
    for _ in $(seq 200); do grep -q ready "$work/w$i.out" 2>/dev/null && break; sleep 0.05; done
  done
}
stop_all() { for p in "${WORKER_PIDS[@]}" "$NATS_PID"; do kill "$p"; wait "$p" 2>/dev/null || true; done; }

bake_local() { # LEVEL -> seconds
  local c; c=$(mktemp -d -p "$work"); local t0; t0=$(now)
  "$kiln" bake "$1/cornell.gltf" -o "$c/out" --cache "$c/cache" --threads 1 --json > /dev/null
  echo "$(now) - $t0" | bc
}
bake_farm() { # LEVEL WORKERS -> "seconds jobs"
  start_nats; start_workers "$2"
  local c; c=$(mktemp -d -p "$work"); local t0; t0=$(now)
  "$kiln" bake "$1/cornell.gltf" -o "$c/out" --cache "$c/cache" --threads 1 --json \
    --farm "$NATS_URL" --cas "$cas" > /dev/null 2> "$c/err"
  local t; t=$(echo "$(now) - $t0" | bc)
  stop_all
  echo "$t $(sed -n 's/.* \([0-9]*\) on the farm.*/\1/p' "$c/err") $(sed -n 's/^farm: .* in \([0-9.]*\) s$/\1/p' "$c/err")"
}

echo "## per-job overhead (tiny tiles)"
level "$work/tiny" 1 64
for run in 1 2 3; do
  l=$(bake_local "$work/tiny"); read -r f jobs _ < <(bake_farm "$work/tiny" 1)
  echo "run $run: local ${l}s, farm (1 worker) ${f}s, farm jobs $jobs, overhead per job $(echo "scale=1; 1000 * ($f - $l) / $jobs" | bc) ms"
done

echo "## 1 and 2 workers (many tiles)"
for samples in 256 1024; do
  level "$work/big$samples" "$samples" 1024
  l=$(bake_local "$work/big$samples")
  read -r f1 jobs g1 < <(bake_farm "$work/big$samples" 1)
  read -r f2 _ g2 < <(bake_farm "$work/big$samples" 2)
  echo "samples $samples: local ${l}s; 1 worker ${f1}s (graph ${g1}s); 2 workers ${f2}s (graph ${g2}s); farm jobs $jobs; speed-up 1->2 $(echo "scale=2; $f1 / $f2" | bc)x whole, $(echo "scale=2; $g1 / $g2" | bc)x graph"
done
