#!/usr/bin/env bash
# Do two revisions give the same results on the shipped tasks? A tiny `mbrl run` of every
# shipped task with the checkout and with OLD (a git revision), same settings and seeds, then
# the datasets (every array but the metadata, which holds times) and the evaluation
# trajectories compared array by array, bit for bit.
#
#   benchmarks/same_results.sh OLD_REV [TASK ...]      (needs `make test`'s .venv)
#   NEW_REV=REV benchmarks/same_results.sh OLD_REV ...  (the new side a revision too, not the
#                                                        checkout with whatever is uncommitted)
#
# Used for issue 13 (the generic adapter replaced most of the per-task adapter code) and 15.
set -euo pipefail
cd "$(dirname "$0")/.."
old=${1:?usage: benchmarks/same_results.sh OLD_REV [TASK ...]}
shift
tasks=("${@:-cartpole mountaincar acc parking fetchreach}")
read -r -a tasks <<< "${tasks[*]}"
root=$(pwd)
py=$root/.venv/bin/python
work=$(mktemp -d)
cleanup() {
    for tree in old new; do
        git -C "$root" worktree remove --force "$work/tree_$tree" >/dev/null 2>&1 || true
    done
    rm -rf "$work"
}
trap cleanup EXIT
checkout() {  # a detached worktree of $2 at $work/tree_$1
    git worktree add -q --detach "$work/tree_$1" "$2"
    # the package data lives outside stlc/ in the tree; link it where the import system looks
    ln -s ../specs "$work/tree_$1/stlc/specs"
    ln -s ../grammar "$work/tree_$1/stlc/grammar"
    ln -s ../docs/errors "$work/tree_$1/stlc/errors"
}
checkout old "$old"
new_path=$root
if [ -n "${NEW_REV:-}" ]; then checkout new "$NEW_REV"; new_path=$work/tree_new; fi
flags=(--n-traj 3 --max-epochs 2 --episodes 2 --episode-steps 12 --samples 20 --horizon 5 --quiet)
for task in "${tasks[@]}"; do
    for side in old new; do
        mkdir -p "$work/$side"
        if [ "$side" = old ]; then path=$work/tree_old; else path=$new_path; fi
        (cd "$work/$side" && PYTHONPATH=$path MUJOCO_GL=egl "$py" -m mbrl.cli run "$task" \
            "${flags[@]}" --run-dir "$task" > "$task.log" 2>&1) \
            || { echo "$task ($side) failed:"; tail -5 "$work/$side/$task.log"; exit 1; }
    done
done
"$py" - "$work" "${tasks[@]}" <<'PY'
import sys
import numpy as np
work, tasks = sys.argv[1], sys.argv[2:]
for task in tasks:
    verdict = []
    for name in ("dataset.npz", "eval/trajectories.npz"):
        a, b = (np.load(f"{work}/{side}/{task}/{name}") for side in ("old", "new"))
        keys = [k for k in a.files if k != "metadata"]  # metadata: times and versions
        same = a.files == b.files and all(np.array_equal(a[k], b[k]) for k in keys)
        verdict.append(f"{name}: {'identical' if same else 'DIFFERENT'}")
    print(f"{task:12s}", " | ".join(verdict))
PY
