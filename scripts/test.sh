#!/usr/bin/env bash
# The test command of the README, and what .ci/run calls: provisions what the
# tests need on a fresh machine, then runs every test.
#   - Python with pyarrow (the Parquet cross-checks read our tables from
#     Python): a project-local virtual environment, .venv-test/, put first on
#     PATH so the tests' `python3` is its interpreter.
#   - Debian's chromium (the report page is opened headless): installed with
#     apt-get when missing and we are root (or have sudo without a password).
# Extra arguments go to `cargo test` (e.g. `bash scripts/test.sh -p dem`).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv-test
if ! "$venv/bin/python3" -c 'import pyarrow' >/dev/null 2>&1; then
    echo "test.sh: preparing $venv with pyarrow" >&2
    python3 -m venv "$venv"
    "$venv/bin/python3" -m pip install --quiet --disable-pip-version-check pyarrow
fi
export PATH="$PWD/$venv/bin:$PATH"
if ! command -v chromium >/dev/null 2>&1 && [ "${REPRO_NO_BROWSER:-}" != 1 ]; then
    sudo=""
    if [ "$(id -u)" -ne 0 ]; then
        if sudo -n true 2>/dev/null; then sudo="sudo -n"; else
            echo "test.sh: chromium is missing and I cannot install it (not root); install Debian's chromium or set REPRO_NO_BROWSER=1" >&2
            exit 1
        fi
    fi
    echo "test.sh: installing Debian's chromium" >&2
    $sudo apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium >/dev/null
fi
exec cargo test --release --workspace "$@"
