# shellcheck shell=bash
# Shared by the experiment scripts in train/ and eval/; source it after `set -euo pipefail`:
#
#   source "$(dirname "${BASH_SOURCE[0]}")/_lib.sh"          # eval/*.sh
#   source "$(dirname "${BASH_SOURCE[0]}")/../eval/_lib.sh"  # train/*.sh
#
# - biped-mj is called from PATH. If it is not there, the project's environment is put on PATH:
#   $VIRTUAL_ENV/bin if it holds biped-mj, else <repo>/.venv/bin (what `make test` creates).
#   Still not found (and not a dry run): one line on stderr, exit status 2.
# - Dry run: DRY_RUN=1 in the environment, or --dry-run as the script's first argument (removed
#   before the script reads its own arguments). `run CMD ARGS...` then prints the command,
#   shell-quoted, as one line "+ CMD ARGS..." on stdout instead of running it; nothing is
#   installed, simulated or written. Every command that writes (biped-mj, mkdir, cp) goes
#   through `run`.
# - Physics mode: PHYSICS=exact (the default, the paper's model: RK4 at 1e-4 s) or PHYSICS=fast
#   (implicitfast at 5e-4 s, docs/results/fast_mode.md) in the environment; the scripts pass
#   "${PHYSICS_ARGS[@]}" to every simulating command. SELECT_PHYSICS (default fast) is the mode
#   of the checkpoint-selection scans in train/*.sh, whose final evaluations use PHYSICS.

BIPED_REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

if [ "${1:-}" = "--dry-run" ]; then
  DRY_RUN=1
  shift
fi
case "${DRY_RUN:-0}" in
  "" | 0 | no | false) DRY_RUN=0 ;;
  *) DRY_RUN=1 ;;
esac
export DRY_RUN

if ! command -v biped-mj >/dev/null 2>&1; then
  if [ -n "${VIRTUAL_ENV:-}" ] && [ -x "$VIRTUAL_ENV/bin/biped-mj" ]; then
    PATH="$VIRTUAL_ENV/bin:$PATH"
  elif [ -x "$BIPED_REPO/.venv/bin/biped-mj" ]; then
    PATH="$BIPED_REPO/.venv/bin:$PATH"
  fi
  export PATH
fi
if [ "$DRY_RUN" = 0 ] && ! command -v biped-mj >/dev/null 2>&1; then
  echo "$(basename "$0"): biped-mj not found on PATH, in \$VIRTUAL_ENV/bin or" \
    "$BIPED_REPO/.venv/bin (run \`make test\` or activate the project's environment;" \
    "DRY_RUN=1 only prints the commands)" >&2
  exit 2
fi

PHYSICS=${PHYSICS:-exact}
SELECT_PHYSICS=${SELECT_PHYSICS:-fast}
for _mode in "$PHYSICS" "$SELECT_PHYSICS"; do
  case "$_mode" in
    exact | fast) ;;
    *)
      echo "$(basename "$0"): PHYSICS and SELECT_PHYSICS must be exact or fast, got '$_mode'" >&2
      exit 2
      ;;
  esac
done
PHYSICS_ARGS=(--physics "$PHYSICS")
export PHYSICS SELECT_PHYSICS

# _quote ARG: ARG as one shell word (bare when it is made of safe characters, else in '...').
_quote() {
  local sq="'"
  if [[ -n $1 && $1 =~ ^[A-Za-z0-9_./:=,+@%-]+$ ]]; then
    printf '%s' "$1"
  else
    printf "'%s'" "${1//$sq/$sq\\$sq$sq}"
  fi
}

# run CMD ARGS...: run it, or in a dry run print it as "+ CMD ARGS..." (shell-quoted).
run() {
  if [ "$DRY_RUN" = 1 ]; then
    local line="+" arg
    for arg in "$@"; do line+=" $(_quote "$arg")"; done
    printf '%s\n' "$line"
  else
    "$@"
  fi
}
