"""Drive a running `selfmotion serve` (same machine; default services, or those of the TOML file
given as the first argument): clutch the right hand, move it 5 cm up over one second, let go, and
print what the server reports."""

from __future__ import annotations

import sys
import time

import numpy as np

import selfmotion

try:
    client = selfmotion.Client(timeout=2.0, config=sys.argv[1] if len(sys.argv) > 1 else None)
except TimeoutError as e:
    raise SystemExit(f"{e}\nstart one with: selfmotion serve --backend kinematic") from None

with client:
    start = client.state()
    print(f"connected: mode {start.mode}, flange at {start.flange[:3, 3].round(4)} m")
    # The clutch engages on a press edge: the hand comes in released, then presses.
    client.send(right=selfmotion.Hand(position=(0.3, -0.2, 1.0), trigger=0.0))
    time.sleep(0.05)
    for k in range(131):  # 100 Hz: 0.8 s moving, then hold the pose for 0.5 s
        z = 1.0 + 0.05 * min(1.0, k / 80)
        client.send(right=selfmotion.Hand(position=(0.3, -0.2, z), trigger=1.0))
        time.sleep(0.01)
    state = client.state()
    client.send(right=selfmotion.Hand(position=(0.3, -0.2, 1.05), trigger=0.0))
    moved = state.flange[:3, 3] - start.flange[:3, 3]
    print(f"after the move: mode {state.mode}, status {state.status}, flange moved {(1000 * moved).round(1)} mm")
    fb = client.feedback()
    names = selfmotion.Kinematics.iiwa7().joint_names
    print("joint bars:", ", ".join(f"{n} {c}" for n, c in zip(names, fb.colors)))
    print(f"σ_min = {state.sigma_min:.3f}, joint status {state.joint_status}")
    if not np.allclose(moved, [0.0, 0.0, 0.05], atol=3e-3):
        raise SystemExit(f"the flange did not move 5 cm up: {moved}")
