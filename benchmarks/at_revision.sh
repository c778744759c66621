#!/usr/bin/env bash
# A command run against an older revision's packages: the "before" side of a before/after
# measurement. Makes a detached git worktree of REV (with the package-data links that an
# installed stlc has), runs COMMAND from the checkout's root with PYTHONPATH set to that tree,
# so `stlc` and `mbrl` (and what COMMAND's subprocesses import) come from REV while the
# benchmark script named in COMMAND is the checkout's, then removes the worktree.
#
#   benchmarks/at_revision.sh REV COMMAND [ARG ...]
#   e.g. OMP_NUM_THREADS=1 benchmarks/at_revision.sh 8e27ea6 \
#            .venv/bin/python benchmarks/bench_numba_operators.py --steps 1e5,1e6,1e7
#
# To run a benchmark script as it was at another revision too, write it out first:
#   git show effe58f:benchmarks/bench_numba_operators.py > /tmp/bench_before.py
# (docs/benchmarks.md and docs/planner.md say which revisions their before/after rows used.)
set -euo pipefail
cd "$(dirname "$0")/.."
rev=${1:?usage: benchmarks/at_revision.sh REV COMMAND [ARG ...]}
shift
[ $# -gt 0 ] || { echo "usage: benchmarks/at_revision.sh REV COMMAND [ARG ...]" >&2; exit 2; }
root=$(pwd)
work=$(mktemp -d)
cleanup() {
    git -C "$root" worktree remove --force "$work/tree" >/dev/null 2>&1 || true
    rm -rf "$work"
}
trap cleanup EXIT
git worktree add -q --detach "$work/tree" "$rev"
# the package data lives outside stlc/ in the tree; link it where the import system looks
for data in specs grammar docs/errors; do
    link=$work/tree/stlc/$(basename "$data")
    if [ -e "$work/tree/$data" ] && [ ! -e "$link" ]; then ln -s "../$data" "$link"; fi
done
echo "# PYTHONPATH=<worktree of $(git rev-parse --short "$rev")> $*" >&2
# PYTHONSAFEPATH: `python -m`/`-c` would otherwise put the checkout (the current folder) first
PYTHONSAFEPATH=1 PYTHONPATH=$work/tree "$@"
