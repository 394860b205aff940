# Shared set-up for the scripts: where builds go. Sourced, not run.
# The target directory lives outside the clone so a fresh clone still builds incrementally.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/learning-to-fly/target}"
