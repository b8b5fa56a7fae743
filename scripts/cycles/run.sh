#!/usr/bin/env bash
# Kiln's own outside reference (issue 12, step 4): Blender Cycles bakes of three scenes Kiln has
# never seen, and the table of Kiln against them (crates/bake/CYCLES.md). Not part of CI.
#
# Steps (each can be run alone: `run.sh verify|scenes|refs|compare`; no argument runs all):
#   verify   the analytic checks of what a Cycles DIFFUSE bake measures (verify.py)
#   scenes   builds the scenes in Blender (scenes.py): ref/NAME/NAME.gltf + .bin + .kiln.toml +
#            scene.json (committed), work/NAME.blend; then every node's Kiln region
#            (`cycles_compare layout`) into ref/NAME/layout.json
#   refs     the Cycles bakes of every scene into ref/NAME/<bake>/: position (the mapping check),
#            seed1 and seed2 (the reference, REF_SAMPLES each), s16 s64 s256 s1024 (seed 3)
#   timing   only s16 s64 s256 s1024 again (their times, on a quieter machine)
#   compare  Kiln's preview and final bakes of every scene against them: out/table.md
# Blender is Debian's 3.4, installed with apt-get by install_blender.sh when missing.
#
# Knobs: REF_SAMPLES (default 4096), THREADS (default 2, both Cycles and Kiln), SCENES (default
# "boxes_sky sun_room panel_room"), CARGO_TARGET_DIR (the usual).
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
cd "$root"
ref_samples="${REF_SAMPLES:-4096}"
threads="${THREADS:-2}"
scenes="${SCENES:-boxes_sky sun_room panel_room}"
ref="$here/ref"
work="$here/work"
out="$here/out"
target="${CARGO_TARGET_DIR:-$root/target}"
compare_bin="$target/release/examples/cycles_compare"
mkdir -p "$ref" "$work" "$out"

"$here/install_blender.sh"
cargo build --release -p kiln --example cycles_compare

blender_run() { # blender_run [BLEND] SCRIPT ARGS...: Blender without its start-up noise
    local log="$work/blender.log"
    if ! blender -b "$@" >"$log" 2>&1; then
        tail -40 "$log" >&2
        return 1
    fi
    grep -E '^(VERIFY|SCENE|BAKE) ' "$log" || true
}

step_verify() {
    blender_run --factory-startup -t "$threads" -P "$here/verify.py" -- "$out/verify.json"
}

step_scenes() {
    blender_run --factory-startup -P "$here/scenes.py" -- "$ref" $scenes
    for s in $scenes; do
        mv "$ref/$s/$s.blend" "$work/$s.blend"
        "$compare_bin" layout "$ref/$s/$s.gltf" >"$ref/$s/layout.json"
    done
}

bake() { # bake SCENE KIND SAMPLES SEED DIR
    blender_run "$work/$1.blend" -t "$threads" -P "$here/bake.py" -- \
        --layout "$ref/$1/layout.json" --kind "$2" --samples "$3" --seed "$4" \
        --threads "$threads" --out "$ref/$1/$5"
    echo "  $1/$5: $(uptime)"
}

step_refs() {
    for s in $scenes; do
        [[ -f "$work/$s.blend" ]] || { echo "no $work/$s.blend: run the scenes step" >&2; exit 1; }
        bake "$s" POSITION 1 1 position
        for n in 16 64 256 1024; do bake "$s" DIFFUSE "$n" 3 "s$n"; done
        bake "$s" DIFFUSE "$ref_samples" 1 seed1
        bake "$s" DIFFUSE "$ref_samples" 2 seed2
    done
}

step_timing() {
    for s in $scenes; do
        for n in 16 64 256 1024; do bake "$s" DIFFUSE "$n" 3 "s$n"; done
    done
}

step_compare() {
    echo "compare: $(uptime)"
    "$compare_bin" compare "$ref" $scenes --threads "$threads" | tee "$out/table.md"
    echo "compare done: $(uptime)"
}

case "${1:-all}" in
    verify) step_verify ;;
    scenes) step_scenes ;;
    refs) step_refs ;;
    timing) step_timing ;;
    compare) step_compare ;;
    all) step_verify; step_scenes; step_refs; step_compare ;;
    *) echo "usage: $0 [verify|scenes|refs|timing|compare]" >&2; exit 2 ;;
esac
