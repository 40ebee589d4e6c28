"""Simulated participants: an operator model that drives a :class:`selfmotion.Session` through
the trajectory-following task the way the thesis describes its participants.

The model (all parameters drawn per participant from a seeded generator):

- **perception** with a reaction delay: decisions use the robot state of ``reaction_delay``
  seconds ago (the operator sees the arm in the headset, reacts later);
- **hand motion** as a visual servo: the hand moves so the perceived flange follows a point that
  runs along the straight trajectory at the participant's speed (varying from trial to trial),
  limited to a comfortable hand speed; with physiological **tremor** (8–12 Hz, sub-millimetre)
  and slow drift on top;
- the **clutch**: when the hand has run ahead of an arm that does not follow (more than 3 cm),
  the operator lets go of the trigger, waits, and grabs again (re-anchoring);
- **end-effector only (condition 1)**: when the arm stalls at a joint limit the operator first
  pushes on, then searches around the stall — detours in random directions perpendicular to the
  trajectory and turns of the hand about random axes, both growing with every failed attempt —
  until the arm moves on, and returns to the line (keeping the hand's new orientation);
- **novel controller (condition 2)**: when the arm stalls the operator releases the right trigger,
  selects group 1, holds the left trigger and twists the left hand (in the direction of the hint
  arrow if there is one; the other way if the arm does not move, or if the last turn did not free
  the path) for a participant-specific time, releases, and carries on with the right hand;
- **learning**: delay and speed variability shrink over a participant's trials in a condition.

The model is a stand-in for people, good for exercising the whole pipeline and for seeing the
direction of effects; its numbers are not the thesis' measurements.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .. import _native
from .design import Scenario

__all__ = ["OPERATOR_RATE", "ParticipantModel", "TrialOutcome", "run_trial"]

#: How often the simulated operator updates its hands, Hz (the thesis sampled at 100 Hz).
OPERATOR_RATE = 100.0

Vec = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ParticipantModel:
    """One simulated participant."""

    reaction_delay: float  # s
    tremor: float  # m, amplitude of the 8–12 Hz component
    tremor_hz: float
    drift: float  # m, amplitude of the slow hand drift
    speed: float  # m/s along the trajectory
    speed_variability: float  # relative SD of the speed between trials
    gain: float  # 1/s, how strongly the hand corrects the flange towards the target point
    push_time: float  # s spent pushing on after a stall (condition 1)
    search_amplitude: float  # m, first detour amplitude (condition 1)
    twist: float  # rad, left-hand twist during a null-space adjustment (condition 2)
    adjust_time: float  # s, how long one null-space adjustment turns group 1 (condition 2)
    acceptance_bias: float  # individual offset of questionnaire answers

    @classmethod
    def sample(cls, rng: np.random.Generator) -> ParticipantModel:
        """Draws a participant."""
        return cls(
            reaction_delay=float(rng.uniform(0.15, 0.35)),
            tremor=float(rng.uniform(0.1e-3, 0.5e-3)),
            tremor_hz=float(rng.uniform(8.0, 12.0)),
            drift=float(rng.uniform(1e-3, 4e-3)),
            speed=float(np.clip(rng.normal(0.08, 0.015), 0.04, 0.12)),
            speed_variability=float(rng.uniform(0.05, 0.2)),
            gain=float(rng.uniform(2.0, 4.0)),
            push_time=float(rng.uniform(0.5, 1.5)),
            search_amplitude=float(rng.uniform(0.03, 0.08)),
            twist=float(rng.uniform(0.45, 0.9)),
            adjust_time=float(rng.uniform(2.0, 4.0)),
            acceptance_bias=float(rng.normal(0.0, 0.35)),
        )

    def learned(self, experience: int) -> ParticipantModel:
        """The participant after ``experience`` earlier trials of the same condition."""
        f = 1.0 + 0.6 * 0.6**experience
        return ParticipantModel(
            **{
                **self.__dict__,
                "reaction_delay": self.reaction_delay * f,
                "speed_variability": self.speed_variability * f,
            }
        )


@dataclass
class TrialOutcome:
    """What a simulated trial did (the analysis recomputes the metrics from the recording)."""

    completed: bool
    duration: float
    stalls: int
    adjustments: int
    reclutches: int
    max_fraction: float


def _unit_perpendicular(direction: Vec, rng: np.random.Generator) -> Vec:
    v = rng.normal(size=3)
    v -= direction * float(v @ direction)
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])


def _random_unit(rng: np.random.Generator) -> Vec:
    v = rng.normal(size=3)
    return v / max(float(np.linalg.norm(v)), 1e-9)


def _twist_quaternion(angle: float) -> tuple[float, float, float, float]:
    return (math.sin(angle / 2), 0.0, 0.0, math.cos(angle / 2))


def _rotation_quaternion(rotvec: Vec) -> tuple[float, float, float, float]:
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return (0.0, 0.0, 0.0, 1.0)
    axis = rotvec / angle
    s = math.sin(angle / 2)
    return (float(axis[0] * s), float(axis[1] * s), float(axis[2] * s), math.cos(angle / 2))


def run_trial(
    session: _native.Session,
    scenario: Scenario,
    condition: int,
    model: ParticipantModel,
    rng: np.random.Generator,
    time_limit: float,
    trace: Callable[[float, str, str], None] | None = None,
) -> TrialOutcome:
    """Runs one trial of ``condition`` (1: end-effector only, 2: novel) on ``session``;
    ``trace(t, phase, detail)`` is called at every change of the operator's phase."""
    dt = 1.0 / OPERATOR_RATE
    periods = max(1, round(dt / session.period))
    dt = periods * session.period
    start, end = scenario.start, scenario.end
    length = scenario.length
    direction = (end - start) / length
    speed = model.speed * float(np.clip(1.0 + rng.normal(0.0, model.speed_variability), 0.5, 1.5))
    hand = np.array([0.3, -0.25, 1.0]) + rng.normal(0.0, 0.02, 3)
    left_hand = np.array([0.0, 0.3, 1.0])
    tremor_phase = rng.uniform(0, 2 * math.pi, 3)
    drift_phase = rng.uniform(0, 2 * math.pi, 3)
    drift_hz = rng.uniform(0.1, 0.3, 3)

    delay_steps = max(1, round(model.reaction_delay / dt))
    seen: deque[tuple[Vec, str, int | None, Vec, list[int]]] = deque(maxlen=delay_steps + 1)

    phase = "follow"
    last_phase = phase
    phase_since = 0.0
    trigger = 0.0
    clutch_hand = hand.copy()
    clutch_flange = start.copy()
    progress_target = 0.0  # arc length of the point the operator steers to
    detour = np.zeros(3)
    detour_dir = np.zeros(3)
    detour_amp = model.search_amplitude
    rotation = np.zeros(3)  # hand orientation as a rotation vector, rad
    rotation_target = np.zeros(3)
    turn_amp = 0.25
    stalled_since: float | None = None
    best_fraction = 0.0
    fraction_at_stall = 0.0
    twist_sign = 1.0
    flipped = False
    last_adjust_fraction = -1.0
    q_engaged = np.zeros(session.dof)
    outcome = TrialOutcome(False, 0.0, 0, 0, 0, 0.0)
    t = 0.0
    state = session.step(right=None, periods=periods)
    flange = state.flange[:3, 3].copy()
    while t < time_limit:
        # What the operator sees: the state of `reaction_delay` ago.
        fb = session.feedback()
        hints = list(fb.hints) if fb is not None else []
        seen.append((flange.copy(), state.status, state.status_joint, state.q, hints))
        p_flange, p_status, p_joint, p_q, p_hints = seen[0]
        p_arc = float((p_flange - start) @ direction)
        fraction = p_arc / length
        best_fraction = max(best_fraction, float((flange - start) @ direction) / length)

        halted = p_status in ("halt_joint_limit", "halt_singularity")
        if halted and stalled_since is None:
            stalled_since = t
        elif not halted and phase == "follow":
            stalled_since = None

        left_trigger = 0.0
        group = None
        twist_angle = 0.0

        if phase == "follow":
            progress_target = min(max(progress_target, p_arc) + speed * dt, length)
            if stalled_since is not None and t - stalled_since > model.reaction_delay:
                outcome.stalls += 1
                fraction_at_stall = fraction
                phase = "push" if condition == 1 else "release_right"
                phase_since = t
        elif phase == "push":
            # Condition 1: push on for a while (the arm does not follow), then search.
            progress_target = min(progress_target + 1.5 * speed * dt, length)
            if t - phase_since > model.push_time:
                phase, phase_since = "search", t
                detour_dir = _unit_perpendicular(direction, rng)
                rotation_target = rotation + _random_unit(rng) * turn_amp
                progress_target = p_arc + 0.02
        elif phase == "search":
            ramp = min(1.0, (t - phase_since) / 1.0)
            detour = detour_dir * detour_amp * ramp
            progress_target = min(max(progress_target, p_arc) + 0.5 * speed * dt, length)
            if fraction > fraction_at_stall + 0.04 and not halted:
                phase, phase_since = "return", t
            elif t - phase_since > 2.5:
                detour_dir = _unit_perpendicular(direction, rng)
                detour_amp = min(detour_amp * 1.3, 0.25)
                turn_amp = min(turn_amp * 1.3, 0.8)
                rotation_target = _random_unit(rng) * turn_amp
                phase_since = t
        elif phase == "return":
            detour *= math.exp(-dt / 1.5)
            progress_target = min(max(progress_target, p_arc) + speed * dt, length)
            if float(np.linalg.norm(detour)) < 2e-3:
                detour[:] = 0.0
                phase = "follow"
                stalled_since = None
            elif halted and t - phase_since > model.reaction_delay + 0.3:
                fraction_at_stall = fraction
                phase, phase_since = "search", t
                detour_dir = _unit_perpendicular(direction, rng)
                rotation_target = rotation + _random_unit(rng) * turn_amp
        elif phase == "release_right":
            if t - phase_since > 0.15:
                phase, phase_since = "adjust", t
                hint = p_hints[0] if p_hints else 0
                if hint != 0:
                    twist_sign = float(hint)
                elif outcome.adjustments > 0 and fraction < last_adjust_fraction + 0.01:
                    twist_sign = -twist_sign  # the last turn did not free the path: try the other way
                last_adjust_fraction = fraction
                flipped = False
                q_engaged = p_q.copy()
                outcome.adjustments += 1
        elif phase == "adjust":
            # Turn group 1 for a while, watching the arm; if it does not move, turn the other way.
            group = 0
            left_trigger = 1.0
            ramp = min(1.0, max(0.0, (t - phase_since - 0.1) / 0.3))
            twist_angle = twist_sign * model.twist * ramp
            moved = float(np.max(np.abs(p_q - q_engaged)))
            if not flipped and t - phase_since > 0.6 + model.reaction_delay and moved < 0.01:
                twist_sign, flipped, phase_since = -twist_sign, True, t
            elif t - phase_since > model.adjust_time:
                phase, phase_since = "release_left", t
        elif phase == "release_left":
            group = 0
            if t - phase_since > model.reaction_delay:
                phase, phase_since = "follow", t
                stalled_since = None
                progress_target = p_arc

        if trace is not None and phase != last_phase:
            trace(t, phase, f"fraction {fraction:.3f} status {p_status} joint {p_joint}")
            last_phase = phase

        # Steer the hand so the perceived flange goes to the target point (plus any detour).
        target = start + direction * min(progress_target, length) + detour
        right_active = phase in ("follow", "push", "search", "return")
        if right_active:
            lead = (hand - clutch_hand) - (p_flange - clutch_flange)
            if trigger > 0.5 and float(np.linalg.norm(lead)) > 0.03:
                trigger = 0.0  # the arm is not following: let go and grab again
                outcome.reclutches += 1
            elif trigger < 0.5:
                trigger = 1.0
                clutch_hand = hand.copy()
                clutch_flange = p_flange.copy()
            velocity = model.gain * (target - p_flange)
            top = 2.5 * speed if phase != "push" else 4.0 * speed
            norm = float(np.linalg.norm(velocity))
            if norm > top:
                velocity *= top / norm
            hand = hand + velocity * dt
        else:
            trigger = 0.0

        step = rotation_target - rotation
        turn = float(np.linalg.norm(step))
        if turn > 0.5 * dt:  # the hand turns at up to 0.5 rad/s
            step *= 0.5 * dt / turn
        rotation = rotation + step

        tremor = model.tremor * np.sin(2 * math.pi * model.tremor_hz * t + tremor_phase)
        drift = model.drift * np.sin(2 * math.pi * drift_hz * t + drift_phase)
        shown = hand + tremor + drift
        right = _native.Hand(position=shown, orientation=_rotation_quaternion(rotation), trigger=trigger)
        left = _native.Hand(
            position=left_hand + tremor, orientation=_twist_quaternion(twist_angle), trigger=left_trigger
        )
        state = session.step(right=right, left=left, group=group, periods=periods)
        t = state.t
        flange = state.flange[:3, 3].copy()
        if float(np.linalg.norm(flange - end)) <= scenario.sphere_radius:
            outcome.completed = True
            break
    outcome.duration = t
    outcome.max_fraction = best_fraction
    return outcome
