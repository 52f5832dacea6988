#!/usr/bin/env bash
# rbvk set-up, idempotent. Usage:
#   ./setup.sh          install what is missing: Debian packages, .venv, shaders, rbvk
#   ./setup.sh demo     set-up, then `rbvk info` and a bake of the bundled Cornell box (CLI defaults)
#                       (examples/cornell_box.baked.usda + examples/textures/)
#   ./setup.sh test     set-up, then the test suite (extra arguments go to pytest)
#
# Environment: PYTHON (default python3, must be >= 3.11) creates .venv when missing.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")"
ROOT=$(pwd)
VENV="$ROOT/.venv"
PACKAGES=(mesa-vulkan-drivers glslang-tools vulkan-validationlayers libvulkan1 xvfb)  # xvfb: the window test

say() { printf '==> %s\n' "$*" >&2; }
die() { printf 'setup.sh: error: %s\n' "$*" >&2; exit 1; }

usage() {
    sed -n '2,7s/^# \{0,1\}//p' "$0" >&2
    exit "${1:-2}"
}

install_debian_packages() {
    local missing=() p
    for p in "${PACKAGES[@]}"; do
        if ! dpkg -s "$p" 2>/dev/null | grep -q '^Status: install ok installed'; then
            missing+=("$p")
        fi
    done
    if [ ${#missing[@]} -eq 0 ]; then
        say "Debian packages present: ${PACKAGES[*]}"
        return
    fi
    command -v apt-get >/dev/null 2>&1 ||
        die "missing ${missing[*]} and no apt-get: install them (or their equivalents) by hand"
    local sudo=()
    if [ "$(id -u)" -ne 0 ]; then
        command -v sudo >/dev/null 2>&1 || die "missing ${missing[*]}: run as root or install sudo"
        sudo=(sudo)
    fi
    say "installing ${missing[*]}"
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
}

create_venv() {
    if [ -x "$VENV/bin/python" ]; then
        say "virtual environment present: $VENV"
        return
    fi
    local python=${PYTHON:-python3}
    command -v "$python" >/dev/null 2>&1 || die "$python not found (set PYTHON to a Python >= 3.11)"
    "$python" -c 'import sys; sys.exit(sys.version_info < (3, 11))' ||
        die "$python is $("$python" -c 'import sys; print(sys.version.split()[0])'); rbvk needs Python >= 3.11"
    say "creating $VENV"
    "$python" -m venv "$VENV"
}

install_rbvk() {
    # Dependencies first (build_shaders.py reads rbvk/layouts.py, which needs numpy), then
    # the SPIR-V, then rbvk itself: the non-editable install copies rbvk/spv/ into the package.
    say "installing dependencies into $VENV"
    "$VENV/bin/python" - <<'PY' >"$VENV/rbvk-requirements.txt"
import tomllib
project = tomllib.load(open("pyproject.toml", "rb"))["project"]
print("\n".join(project["dependencies"] + project["optional-dependencies"]["test"]))
PY
    "$VENV/bin/python" -m pip install --quiet -r "$VENV/rbvk-requirements.txt"
    say "building shaders"
    "$VENV/bin/python" build_shaders.py
    # setuptools reuses build/lib: clear it so files deleted here cannot reach the wheel.
    rm -rf build/lib build/bdist.*
    say "installing rbvk into $VENV"
    "$VENV/bin/python" -m pip install --quiet ".[test]"
    # From outside the checkout, so the installed package (not ./rbvk) is what answers.
    (cd / && "$VENV/bin/rbvk" --version >/dev/null && "$VENV/bin/python" -c 'import rbvk.cli.main, rbvk.usd_io') ||
        die "the installed rbvk does not import"
}

setup() {
    install_debian_packages
    create_venv
    install_rbvk
}

command=${1:-}
[ $# -gt 0 ] && shift
case "$command" in
    "")
        setup
        say "done: .venv/bin/rbvk info"
        ;;
    demo)
        [ $# -eq 0 ] || usage
        setup
        "$VENV/bin/rbvk" info
        "$VENV/bin/rbvk" bake examples/cornell_box.usda
        ;;
    test)
        setup
        # Tests import the checkout's sources (tests/conftest.py puts the root first).
        env -u PYTHONPATH "$VENV/bin/python" -m pytest -q -p no:cacheprovider "$@"
        ;;
    -h | --help | help)
        usage 0
        ;;
    *)
        printf 'setup.sh: unknown command %q\n' "$command" >&2
        usage
        ;;
esac
