"""The thesis scenario by hand: end-effector control along the straight line until A6 stalls at its
limit, a null-space turn of group 1 (A1–A3) with the flange held, then on to the finish sphere.
Records the run and computes the thesis' metrics from the recording."""

from __future__ import annotations

import math

import numpy as np

import selfmotion
from selfmotion import metrics
from selfmotion.logs import vector_column
from selfmotion.study import Scenario

sc = Scenario.thesis()
direction = (sc.end - sc.start) / sc.length
kin = selfmotion.Kinematics.iiwa7()
session = selfmotion.Session(backend="rapier", q0=sc.q_start, record="offline_session.mcap", record_every=10)

hand = np.array([0.3, -0.25, 1.0])
level = (0.0, 0.0, 0.0, 1.0)
left = (0.0, 0.3, 1.0)
turns = 0
state = session.step()
while state.t < 60.0:
    hand = hand + direction * sc.hand_speed * 0.01
    state = session.step(right=selfmotion.Hand(position=hand, trigger=1.0), periods=10)
    if np.linalg.norm(state.flange[:3, 3] - sc.end) < sc.sphere_radius:
        print(f"finished at t = {state.t:.2f} s after {turns} null-space turn(s)")
        break
    if state.status == "halt_joint_limit":
        joint = kin.joint_names[state.status_joint] if state.status_joint is not None else "?"
        print(f"t = {state.t:.2f} s: stalled, {joint} at its limit — turning group 1")
        session.step(right=None, periods=50)  # let go of the right trigger
        session.step(left=selfmotion.Hand(position=left, orientation=level, trigger=1.0), group=0, periods=20)
        a = 0.6 if turns % 2 == 0 else -0.6
        for k in range(1, 21):  # turn the hand over 0.2 s (the server refuses jumps > 30°)
            b = a * k / 20
            partial = (math.sin(b / 2), 0.0, 0.0, math.cos(b / 2))
            session.step(left=selfmotion.Hand(position=left, orientation=partial, trigger=1.0), group=0, periods=10)
        twist = (math.sin(a / 2), 0.0, 0.0, math.cos(a / 2))
        turned = session.step(left=selfmotion.Hand(position=left, orientation=twist, trigger=1.0), group=0, periods=3000)
        session.step(periods=50)  # release both
        print(f"  A1–A3 now {np.degrees(turned.q[:3]).round(1)} °, flange moved "
              f"{1000 * np.linalg.norm(turned.flange[:3, 3] - state.flange[:3, 3]):.1f} mm")
        turns += 1
session.finish()

log = selfmotion.read_log("offline_session.mcap", channels=["/state"])
q = vector_column(log["/state"], "q", kin.dof)
path = np.array([kin.fk(np.ascontiguousarray(row))[:3, 3] for row in q])
ta = metrics.trajectory_accuracy(path, sc.start, sc.end)
ct = metrics.completion_time(path, log["/state"]["t"].to_numpy(), sc.start, sc.end, sc.sphere_radius)
print(f"trajectory accuracy {1000 * ta.value:.1f} mm ({len(ta.empty_planes)} empty planes), completion time {ct} s")
