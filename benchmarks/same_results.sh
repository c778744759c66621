#!/usr/bin/env bash
# Do two revisions give the same results on the shipped tasks? A tiny `mbrl run` of every
# shipped task with the checkout and with OLD (a git revision), same settings and seeds, then
# the datasets (every array but the metadata, which holds times) and the evaluation
# trajectories compared array by array, bit for bit.
#
#   benchmarks/same_results.sh OLD_REV [TASK ...]      (needs `make test`'s .venv)
#
# Used for issue 13 (the generic adapter replaced most of the per-task adapter code).
set -euo pipefail
cd "$(dirname "$0")/.."
old=${1:?usage: benchmarks/same_results.sh OLD_REV [TASK ...]}
shift
tasks=("${@:-cartpole mountaincar acc parking fetchreach}")
read -r -a tasks <<< "${tasks[*]}"
root=$(pwd)
py=$root/.venv/bin/python
work=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$work/old" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git worktree add -q --detach "$work/old" "$old"
# the package data lives outside stlc/ in the tree; link it where the import system looks
ln -s ../specs "$work/old/stlc/specs"
ln -s ../grammar "$work/old/stlc/grammar"
ln -s ../docs/errors "$work/old/stlc/errors"
flags=(--n-traj 3 --max-epochs 2 --episodes 2 --episode-steps 12 --samples 20 --horizon 5 --quiet)
for task in "${tasks[@]}"; do
    for side in old new; do
        mkdir -p "$work/$side"
        if [ "$side" = old ]; then path=$work/old; else path=$root; fi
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
