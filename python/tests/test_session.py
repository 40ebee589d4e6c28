"""selfmotion.Session: the control core and a simulated arm stepped offline."""

from __future__ import annotations

import math

import numpy as np
import pytest

import selfmotion
from selfmotion import errors

Q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0])
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def hand(p: tuple[float, float, float], trigger: float = 1.0, q: tuple[float, ...] = IDENTITY) -> selfmotion.Hand:
    return selfmotion.Hand(position=p, orientation=q, trigger=trigger)


@pytest.mark.parametrize("backend", ["kinematic", "rapier"])
def test_clutch_and_move_10_cm_moves_the_flange_10_cm(backend: str) -> None:
    s = selfmotion.Session(backend=backend, q0=Q0)
    s.step(right=hand((0.3, -0.2, 1.0), trigger=0.0))  # released first: a press edge engages
    first = s.step(right=hand((0.3, -0.2, 1.0)))
    assert first.mode == "end_effector" and first.status == "ok"
    p0 = first.flange[:3, 3].copy()
    # Move the hand 10 cm along +y over one second, then hold still for half a second.
    for k in range(1, 1001):
        st = s.step(right=hand((0.3, -0.2 + 0.1 * k / 1000, 1.0)))
    st = s.step(right=hand((0.3, -0.1, 1.0)), periods=500)
    moved = st.flange[:3, 3] - p0
    np.testing.assert_allclose(moved, [0, 0.1, 0], atol=2e-3)
    assert st.t == pytest.approx(1.502)
    assert st.q.shape == (7,) and st.q_cmd.shape == (7,)
    assert len(st.joint_status) == 7 and set(st.joint_status) <= {"ok", "near", "lower_limit", "upper_limit"}
    assert st.sigma_min > 0


def test_releasing_the_trigger_holds() -> None:
    s = selfmotion.Session(q0=Q0)
    s.step(right=hand((0.3, -0.2, 1.0), trigger=0.0))
    s.step(right=hand((0.3, -0.2, 1.0)), periods=10)
    held = s.step(right=hand((0.5, -0.2, 1.0), trigger=0.0), periods=200)
    assert held.mode == "hold"
    np.testing.assert_allclose(held.q_cmd, s.step(right=None, periods=10).q_cmd)


def test_null_space_turn_keeps_the_flange_position() -> None:
    s = selfmotion.Session(q0=Q0)
    before = s.step(right=None)
    p0 = before.flange[:3, 3].copy()
    left = (0.0, 0.3, 1.0)
    s.step(left=hand(left), group=0, periods=20)  # engage level
    # The hand turns to 0.6 rad over 20 ms (a turn of more than 30° between inputs is refused).
    for k in range(1, 21):
        a = 0.03 * k
        s.step(left=hand(left, q=(math.sin(a / 2), 0.0, 0.0, math.cos(a / 2))), group=0)
    twist = (math.sin(0.3), 0.0, 0.0, math.cos(0.3))
    st = s.step(left=hand(left, q=twist), group=0, periods=1000)
    assert st.mode == "null_space" and st.status == "ok"
    assert np.max(np.abs(st.q[:3] - before.q[:3])) > 0.1, "group 1 (A1–A3) turned"
    np.testing.assert_allclose(st.flange[:3, 3], p0, atol=1e-3)


def test_invalid_input_is_refused_with_a_status_and_a_hold() -> None:
    s = selfmotion.Session(q0=Q0)
    s.step(right=hand((0.3, -0.2, 1.0)), periods=10)
    bad = s.step(right=hand((0.3, -0.2, 1.05), q=(0.0, 0.0, 0.0, 2.0)), periods=10)
    assert bad.status == "input_bad_quaternion" and bad.mode == "hold"
    nan = s.step(right=hand((math.nan, -0.2, 1.05)))
    assert nan.status == "input_non_finite"
    unknown = s.step(left=hand((0, 0.3, 1.0)), group=7)
    assert unknown.status == "input_unknown_group"


def test_joint_commands_never_leave_the_limits(rng: np.random.Generator) -> None:
    kin = selfmotion.Kinematics.iiwa7()
    s = selfmotion.Session(q0=Q0)
    p = np.array([0.3, -0.2, 1.0])
    for _ in range(3000):
        p = p + rng.normal(0, 0.01, 3)  # a wild hand, 1 cm jumps every period
        st = s.step(right=selfmotion.Hand(position=p, trigger=1.0))
        assert np.all(st.q_cmd >= kin.lower) and np.all(st.q_cmd <= kin.upper)
        assert np.all(np.isfinite(st.q_cmd))


def test_sessions_are_deterministic() -> None:
    def run() -> np.ndarray:
        s = selfmotion.Session(backend="rapier", q0=Q0)
        for k in range(300):
            st = s.step(right=hand((0.3, -0.2 + 1e-4 * k, 1.0)))
        return st.q

    np.testing.assert_array_equal(run(), run())


def test_feedback_reports_bars_and_haptics_at_a_limit() -> None:
    # A6 starts 2° from its upper limit; a hand motion that needs more A6 stops the arm there.
    kin = selfmotion.Kinematics.iiwa7()
    q0 = Q0.copy()
    q0[5] = kin.upper[5] - math.radians(2)
    s = selfmotion.Session(q0=q0)
    assert s.feedback() is None
    pulses, statuses = 0, set()
    for axis in range(3):
        for sign in (1, -1):
            base = s.step(right=None, periods=5).flange[:3, 3]
            s.step(right=selfmotion.Hand(position=(0, 0, 0), trigger=1.0))
            for k in range(1, 400):
                d = np.zeros(3)
                d[axis] = sign * 0.3 * k / 400
                st = s.step(right=selfmotion.Hand(position=d, trigger=1.0))
                statuses.add(st.status)
                f = s.feedback()
                pulses += f.haptic is not None
            s.step(right=None, periods=5)
            del base
    fb = s.feedback()
    assert fb is not None and len(fb.colors) == 7 and fb.normalized.shape == (7,)
    assert "halt_joint_limit" in statuses
    assert pulses > 0


def test_bad_arguments_raise_typed_errors() -> None:
    with pytest.raises(ValueError, match="`backend`"):
        selfmotion.Session(backend="gazebo")
    with pytest.raises(ValueError, match="`q0`"):
        selfmotion.Session(q0=np.zeros(6))
    with pytest.raises(ValueError, match="`q0`"):
        selfmotion.Session(q0=np.full(7, 3.0))
    with pytest.raises(TypeError, match="`right`"):
        selfmotion.Session().step(right=(0.3, 0.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="`group`"):
        selfmotion.Session().step(group="one")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="`position`"):
        selfmotion.Hand(position=(0.0, 1.0))
    with pytest.raises(ValueError, match="`periods`"):
        selfmotion.Session().step(periods=0)
    with pytest.raises(errors.ConfigError):
        selfmotion.Session(config_toml="[loop]\nrate_hz = -5\n")


def test_a_finished_session_refuses_steps() -> None:
    s = selfmotion.Session()
    assert s.finish() is None
    with pytest.raises(errors.SessionFinishedError):
        s.step()


def test_an_obstacle_in_the_configuration_slows_and_stops_the_flange_before_it() -> None:
    # A box 10 cm ahead (+x) of the flange at Q0.
    flange = selfmotion.Kinematics.iiwa7().fk(Q0)[:3, 3]
    config = (
        "[[obstacles]]\nname = \"box\"\nshape = \"box\"\nsize = [0.1, 0.4, 0.4]\n"
        f"position = [{flange[0] + 0.15}, {flange[1]}, {flange[2]}]\n"
    )
    s = selfmotion.Session(q0=Q0, config_toml=config)
    seen = set()
    s.step(right=hand((0.3, -0.2, 1.0), trigger=0.0))  # released first: a press edge engages
    st = s.step(right=hand((0.3, -0.2, 1.0)))
    for k in range(1, 3001):
        st = s.step(right=hand((0.3 + 0.1 * k / 1000, -0.2, 1.0)))
        seen.add(st.clearance)
    assert {"near", "stopped"} <= seen
    assert st.status == "clearance_stop" and st.status_pair is not None
    assert st.status_pair[1] == "obstacle 0"
    closest = st.closest
    assert closest is not None and closest[1] == "obstacle 0"
    assert 0.009 <= closest[2] <= 0.0115
