# Shared set-up for the scripts: where builds go, and the Python venv. Sourced, not run.
# The target directory and the venv live outside the clone so a fresh clone reuses them.
cache="${XDG_CACHE_HOME:-$HOME/.cache}/learning-to-fly"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$cache/target}"

# Makes (once) and updates the venv, and exports SITL_PYTHON. `ensure_venv demo` installs what
# the demo runs (gcs-scripts/requirements.txt: pymavlink, MAVSDK, rerun-sdk); `ensure_venv
# test` adds the checks' tests/requirements.txt (ruff, MAVProxy) and the Python package's
# python/requirements.txt (maturin, Gymnasium, pytest, Ray Tune). Every version is pinned.
ensure_venv() {
  local venv="${SITL_VENV:-$cache/venv}"
  local requirements=(-r gcs-scripts/requirements.txt)
  if [ "${1:-test}" = test ]; then
    requirements+=(-r tests/requirements.txt -r python/requirements.txt)
  fi
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check "${requirements[@]}"
  export SITL_PYTHON="$venv/bin/python"
}

# Builds the Python package (python/, PyO3 + maturin, release) and installs it into the venv,
# with the venv's pinned maturin (no build isolation: nothing unpinned is fetched).
install_package() {
  local bin
  bin="$(dirname "$SITL_PYTHON")"
  PATH="$bin:$PATH" "$bin/pip" install --quiet --disable-pip-version-check \
    --no-build-isolation ./python
}
