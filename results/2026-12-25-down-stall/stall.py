"""At a Down trial that seed 1 loses (two-source, seed 10003), what each Two-Source model asks
for the base yaw at the carry's start, and whether the state's yaw matters.

Observations of each model's own run at 3.6 s (lifting), 4.2 s (lifted: seed 0 carries from
here) and, of seed 1, at 8.0 s (stalled); each model answers each of them as it is, with the
state dropped (normalised to 0, as the training's state dropout does) and with the yaw angle
set to -0.76 rad. Prints the chunk's yaw at rows 0, 25 and 49 (0.0, 0.25, 0.49 s ahead).
Needs the checkpoints of `bivla reproduce --seeds 0,1` in runs/reproduce. Run from the
repository root: .venv/bin/python results/2026-12-25-down-stall/stall.py
"""

from services.simulator import gl

gl.configure()  # before mujoco is imported

import numpy as np  # noqa: E402

from services.evaluation.trials.results import TrialSpec  # noqa: E402
from services.evaluation.trials.trial import TrialRunner  # noqa: E402
from services.policy.inference import Policy  # noqa: E402

RUNS = "runs/reproduce/checkpoints/bi-vla-minilm-two-source"
CHECKPOINTS = {"s0": RUNS, "s1": f"{RUNS}-seed-1"}
MOMENTS = [("s0", 3.6), ("s0", 4.2), ("s1", 3.6), ("s1", 4.2), ("s1", 8.0)]
SPEC = TrialSpec("down", 10003, "pick ball downward")


def chunk_yaw(policy: Policy, observation, mode: str) -> np.ndarray:
    """(k,) leader yaw of the chunk, rad, for ``observation`` altered by ``mode``."""
    state, images, text = policy.prepare(observation)
    if mode == "no-state":
        state = np.zeros_like(state)
    elif mode == "yaw-0.76":
        raw = observation.follower.reshape(-1).astype(np.float32).copy()
        raw[0] = -0.76
        state = ((raw - policy.stats.state_mean) / policy.stats.state_std).astype(np.float32)
    out = policy.runtime.run(state[None], images[None], None if text is None else text[None])
    return (out[0] * policy.stats.action_std + policy.stats.action_mean)[:, 0]


def main() -> None:
    policies = {k: Policy.load(v, "cpu", 1, "openvino") for k, v in CHECKPOINTS.items()}
    for run, at_s in MOMENTS:
        runner = TrialRunner(CHECKPOINTS[run], "two-source", runtime="openvino")
        try:
            obs = runner.observe_at(SPEC, at_s)
        finally:
            runner.close()
        f = obs.follower[0]
        print(f"obs from {run} run at {at_s}s: follower yaw {f[0]:+.3f} grip {f[4]:+.4f} "
              f"joint2-4 {np.round(f[1:4], 2)}")  # fmt: skip
        for name, policy in policies.items():
            for mode in ("real", "no-state", "yaw-0.76"):
                y = chunk_yaw(policy, obs, mode)
                print(f"   policy {name} {mode:9s} yaw rows 0/25/49: "
                      f"{y[0]:+.3f} {y[25]:+.3f} {y[49]:+.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
