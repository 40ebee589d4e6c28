"""The kinematics alone: walk along group 1's self-motion (A1–A3 with the flange position held)
and watch the singular values, the null-space basis and the group vectors change."""

from __future__ import annotations

import numpy as np

import selfmotion

kin = selfmotion.Kinematics.iiwa7()
q = np.radians([0.0, 40.0, 0.0, -80.0, 0.0, 50.0, 0.0])
p0 = kin.fk(q)[:3, 3]
print(f"{kin.name}: {kin.dof} joints, groups {kin.groups}")
print(f"{'step':>4} {'A1 °':>7} {'A2 °':>7} {'A3 °':>7} {'σ_min(J)':>9} {'|Δp| mm':>8} {'|J_p·N|':>9}")
for step in range(11):
    s = kin.singular_values(q)
    N = kin.nullspace(q)
    print(f"{step:>4} {np.degrees(q[0]):7.1f} {np.degrees(q[1]):7.1f} {np.degrees(q[2]):7.1f} {s[-1]:9.4f} "
          f"{1000 * np.linalg.norm(kin.fk(q)[:3, 3] - p0):8.3f} {np.abs(kin.position_jacobian(q) @ N).max():9.1e}")
    v = kin.group_vectors(q)[:, 0]  # unit joint velocity moving group 1 with the flange held
    for _ in range(20):  # integrate 0.05 rad in small steps, re-projecting as we go
        q = q + 0.0025 * kin.group_vectors(q)[:, 0]
    assert np.dot(v, kin.group_vectors(q)[:, 0]) > 0, "the group vector keeps its sign"
