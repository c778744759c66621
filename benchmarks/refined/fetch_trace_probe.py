"""What the MPC predicts on FetchReach for a spec, control step by control step.

Per step: the real distance to the goal, the best plan's predicted distance at each predicted
step, its robustness, the first action, and how much the objective cares about that first
action (the best score when it is replaced by 20 random ones and the rest of the plan kept).
It is the evidence for `reach_and_stay`'s receding terminal cost (docs/results.md, FetchReach).

usage: python benchmarks/refined/fetch_trace_probe.py MODEL SPEC HORIZON [SEED] [SMOOTH]
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from mbrl.config import PlanConfig
from mbrl.envs import get_adapter
from mbrl.evaluate import compile_spec, load_spec, make_planner, plan_objective
from mbrl.model import load_checkpoint


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    checkpoint, spec_name, H = argv[0], argv[1], int(argv[2])
    seed = int(argv[3]) if len(argv) > 3 else 1000
    smooth = float(argv[4]) if len(argv) > 4 else 0.0
    adapter = get_adapter("fetchreach")
    model, _ = load_checkpoint(checkpoint)
    plan = PlanConfig(horizon=H, iterations=3, samples=100, spec=spec_name, smooth=smooth)
    spec = load_spec(adapter, spec_name)
    objective = plan_objective(adapter, spec, smooth=smooth)
    planner = make_planner(adapter, model, plan, 0, objective)
    kernel = compile_spec(spec, "numpy")
    names = adapter.schema.names
    ix = [names.index(n) for n in ("x", "y", "z")]
    ig = [names.index(n) for n in ("xg", "yg", "zg")]
    env = adapter.make_env(seed)
    obs, info = env.reset(seed=seed)
    planner.reset()
    states = [adapter.state_from_obs(obs)]
    rng = np.random.default_rng(0)
    low, high = adapter.action_low, adapter.action_high
    print(f"spec {spec_name}, H = {H}, smooth {smooth}, seed {seed}")
    print("step | real dist [cm] | predicted dist per step [cm] | plan rho | first action | "
          "rho with a random first action: median / max")
    for step in range(50):
        a = planner.act(states[-1])
        info_plan = planner.last_plan
        assert info_plan is not None
        sig = adapter.signals(info_plan.trajectory)
        d = np.linalg.norm(sig[:, ix] - sig[:, ig], axis=1) * 100
        acts = np.repeat(info_plan.actions[None], 20, axis=0)
        acts[:, 0] = rng.uniform(low, high, size=(20, low.size))
        with torch.inference_mode():
            s = torch.as_tensor(states[-1], dtype=torch.float32).expand(20, -1)
            trace = [s]
            for t in range(H):
                u = adapter.model_action(torch.as_tensor(acts[:, t], dtype=torch.float32))
                s = model.predict(s, u)
                trace.append(s)
            scores = objective(torch.stack(trace, 1)).numpy()
        now = adapter.signals(states[-1])
        real = np.linalg.norm(now[ix] - now[ig]) * 100
        if step % 5 == 0 or step >= 45:
            print(f"{step:4d} | {real:5.1f} | {' '.join(f'{v:4.1f}' for v in d[1:])} | "
                  f"{info_plan.robustness:+.4f} | {np.array2string(a, precision=2)} | "
                  f"{np.median(scores):+.4f} / {scores.max():+.4f}")
        obs, _, term, trunc, info = env.step(adapter.env_action(np.asarray(a, np.float32)))
        states.append(adapter.state_from_obs(obs))
        if term or trunc:
            break
    sig = adapter.signals(np.stack(states))
    dist = np.linalg.norm(sig[:, ix] - sig[:, ig], axis=1) * 100
    rho = float(kernel(adapter.signals(np.stack(states).astype(np.float64))))
    print(f"episode rho {rho:+.4f}, final distance {dist[-1]:.1f} cm, closest {dist.min():.1f} cm, "
          f"success {info.get('is_success')}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
