#!/usr/bin/env bash
# Installs Debian's blender (3.4, Cycles on the CPU) and the numpy its Python reads images with,
# by apt-get, when they are missing. Run by run.sh; also runnable alone. Needs root (or sudo)
# and the Debian archive. Not part of CI.
set -euo pipefail
need=()
command -v blender >/dev/null 2>&1 || need+=(blender)
# Debian's blender runs the system Python (/usr/bin/python3.11): ask Blender itself.
if ! command -v blender >/dev/null 2>&1 ||
    ! blender -b --factory-startup --python-exit-code 1 --python-expr 'import numpy' >/dev/null 2>&1; then
    need+=(python3-numpy)
fi
if ((${#need[@]})); then
    echo "installing ${need[*]} with apt-get" >&2
    sudo_=""
    [[ "$(id -u)" -ne 0 ]] && sudo_="sudo"
    $sudo_ apt-get update -q
    DEBIAN_FRONTEND=noninteractive $sudo_ apt-get install -y -q --no-install-recommends "${need[@]}"
fi
blender --version | head -1
