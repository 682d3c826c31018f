#!/usr/bin/env bash
# Set up kbs on a fresh machine: uv (from PyPI), the locked Python environment in .venv/ with the
# project installed (so .venv/bin/kbs is the CLI), and, when run as root on Debian, the system
# libraries for offscreen rendering (OSMesa) and graph rendering (Graphviz's `dot`).
# Usage: scripts/setup.sh [--dev] [--no-rerun]
#   --dev adds pytest, hypothesis, ruff and the `cluster` extra (Ray, ~200 MB: the tests start a Ray
#   head for `kbs eval --cluster`); --no-rerun leaves out the `rerun` extra (rerun-sdk, about 660 MB
#   with pyarrow: the recordings of `kbs up --rerun`/`--record` and `kbs view`). Where cargo is
#   present, the reasoner's compiled core (native/, the `native` extra) is built too.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v uv >/dev/null 2>&1 && ! python3 -m uv --version >/dev/null 2>&1; then
  python3 -m pip install --quiet --disable-pip-version-check uv
fi
UV="uv"
command -v uv >/dev/null 2>&1 || UV="python3 -m uv"

# System packages are optional: without them the demo still runs, but writes DOT instead of SVG
# graphs and skips rendered frames.
need=()
command -v dot >/dev/null 2>&1 || need+=(graphviz)
{ ldconfig -p 2>/dev/null | grep libOSMesa >/dev/null; } || need+=(libosmesa6)  # no -q: SIGPIPE under pipefail
if [ ${#need[@]} -gt 0 ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "setup: installing system packages: ${need[*]}"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}") \
    >/dev/null 2>&1 || echo "setup: could not install ${need[*]} (optional, continuing)"
elif [ ${#need[@]} -gt 0 ]; then
  echo "setup: optional system packages missing: ${need[*]} (install them for SVG graphs and frames)"
fi

dev="--no-dev"
rerun=(--extra rerun)
cluster=()
for arg in "$@"; do
  case "$arg" in
    --dev) dev=""; cluster=(--extra cluster) ;;
    --no-rerun) rerun=() ;;
    *) echo "setup: unknown option $arg (usage: scripts/setup.sh [--dev] [--no-rerun])" >&2; exit 2 ;;
  esac
done
# The reasoner's compiled core (native/, Rust): built where a Rust toolchain is present.
native=()
if command -v cargo >/dev/null 2>&1; then
  native=(--extra native)
else
  echo "setup: no Rust toolchain (cargo): the reasoner runs its pure-Python engine"
fi
if ! $UV sync --frozen --quiet $dev "${rerun[@]}" "${cluster[@]}" "${native[@]}"; then
  [ ${#native[@]} -gt 0 ] || exit 1
  echo "setup: building the compiled core (native/) failed: the reasoner runs its pure-Python engine"
  $UV sync --frozen --quiet $dev "${rerun[@]}" "${cluster[@]}"
fi
echo "setup: ready, the CLI is .venv/bin/kbs"
