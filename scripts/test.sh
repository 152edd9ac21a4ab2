#!/usr/bin/env bash
# Runs the whole test suite (unit tests of the pure cores, then the nodes as real
# processes over real DDS). Sets up whatever is missing first. Extra arguments go to pytest.
cd "$(dirname "$0")/.." || exit 1
# shellcheck source=setup.sh
source scripts/setup.sh || exit 1
exec "$TILTWING_PYTHON" -m pytest test "$@"
