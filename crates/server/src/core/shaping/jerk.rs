//! Jerk limiting, one joint at a time: small pure helpers the [`Shaper`](super::Shaper) calls
//! every cycle.
//!
//! A joint's command moves with a velocity `v` and an acceleration `a` (the differences of its
//! last commands over the period `dt`). Each cycle [`next_acceleration`] picks the next
//! acceleration within one jerk step of the last (`|a' − a| ≤ J·dt`) and within `±A`, so that the
//! velocity reaches the target (the acceleration-limited velocity the rest of shaping asks for)
//! without overshooting it, and so that a stop at full braking (jerk `J`, deceleration `A`)
//! always ends before the joint's position limit ([`stop_distance`]). With `J = ∞` the joint
//! takes its target at once (shaping without jerk limiting).
//!
//! The velocity tracking is the time-optimal rule for a double integrator with a bounded input
//! (the acceleration ramps at `J` and is taken back to zero just in time): the velocity gained
//! while an acceleration `a` is ramped to zero in steps of `J·dt` is `a²/(2J) − a·dt/2`, so the
//! largest acceleration that still lands on the target `e` away is the root of
//! `a·dt/2 + a²/(2J) = e`.

/// One joint's limits as the jerk stage uses them, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointBounds {
    /// Velocity limit, rad/s.
    pub velocity: f64,
    /// Acceleration limit, rad/s².
    pub acceleration: f64,
    /// Jerk limit, rad/s³ (`∞`: not limited).
    pub jerk: f64,
    /// Lower position limit, rad (−∞ for a continuous joint).
    pub lower: f64,
    /// Upper position limit, rad (+∞ for a continuous joint).
    pub upper: f64,
}

/// The distance a joint moving at `v` (≥ 0) with acceleration `a` (towards the motion positive)
/// covers before it stands still, braking as hard as `acceleration` and `jerk` allow: the
/// acceleration is ramped to `−A` at the jerk limit, held, and ramped back to zero as the
/// velocity reaches zero. An upper bound of the exact continuous-time distance (exact for
/// `a ≤ 0` at speeds where the profile reaches `−A`), without the one-period margin the caller
/// adds.
///
/// ```
/// use selfmotion_server::core::shaping::stop_distance;
/// // Without a jerk limit: v²/2A.
/// assert_eq!(stop_distance(1.0, 0.0, 10.0, f64::INFINITY), 0.05);
/// // With one, the ramp into the deceleration adds v·A/2J.
/// assert!((stop_distance(1.0, 0.0, 10.0, 5000.0) - (0.05 + 0.001)).abs() < 1e-12);
/// ```
pub fn stop_distance(v: f64, a: f64, acceleration: f64, jerk: f64) -> f64 {
    let (aa, j) = (acceleration, jerk);
    if v <= 0.0 && a <= 0.0 {
        return 0.0;
    }
    if a > 0.0 {
        // Ramp the acceleration down to zero first (time a/J), then stop from rest of a.
        let t0 = a / j;
        let v0 = v + a * a / (2.0 * j);
        let s0 = v * t0 + a * a * a / (3.0 * j * j);
        return s0 + v0 * v0 / (2.0 * aa) + v0 * aa / (2.0 * j);
    }
    // a ≤ 0, v > 0: ramp on to −A (time t1), hold, ramp back to zero.
    let t1 = (aa + a) / j;
    let v1 = v + (a * a - aa * aa) / (2.0 * j);
    if v1 >= aa * aa / (2.0 * j) {
        let s1 = v * t1 + a * t1 * t1 / 2.0 - j * t1 * t1 * t1 / 6.0;
        let s1 = if s1.is_finite() { s1 } else { 0.0 };
        let tail = if j.is_finite() {
            aa * aa * aa / (24.0 * j * j)
        } else {
            0.0
        };
        s1 + v1 * v1 / (2.0 * aa) + tail
    } else {
        // Slow: the stop ends within t1 plus the two ramps; the speed never exceeds v.
        v * (t1 + 2.0 * aa / j)
    }
}

/// The distance one period of `dt` adds to [`stop_distance`] for a joint whose next command
/// moves at `v`: that period's own step. (Braking after it in periods — each acceleration taken
/// for a whole period, each position at the period's end velocity — stops sooner than the
/// continuous profile [`stop_distance`] bounds; the property test checks it.)
pub fn period_margin(v: f64, dt: f64) -> f64 {
    v.abs() * dt
}

/// How fast the last part of a re-sync's transition closes, 1/s: within a few millimetres of
/// its target the speed is at most this × the distance left, so the gap shrinks with a 20 ms
/// time constant — slow enough for the jerk stage to follow without ringing.
pub const LANDING_GAIN: f64 = 50.0;

/// Rounding the braking check forgives, rad (a target at the braking speed is not a violation).
const ROUNDING: f64 = 1e-12;

/// The largest speed towards a limit `distance` away (≥ 0) from which the joint still stops
/// before it, braking from zero acceleration: the inverse of [`stop_distance`] plus
/// [`period_margin`] (the root of `v·dt + v²/2A + v·A/2J = distance`; exact where the braking
/// profile reaches `−A`, conservative below).
///
/// ```
/// use selfmotion_server::core::shaping::braking_speed;
/// // At the limit only rest is safe; far away the cap grows as √(2·A·d).
/// assert_eq!(braking_speed(0.0, 10.0, 5000.0, 0.001), 0.0);
/// assert!(braking_speed(0.5, 10.0, 5000.0, 0.001) < (2.0f64 * 10.0 * 0.5).sqrt());
/// ```
pub fn braking_speed(distance: f64, acceleration: f64, jerk: f64, dt: f64) -> f64 {
    if distance <= 0.0 {
        return 0.0;
    }
    let a = acceleration;
    let k = dt + a / (2.0 * jerk);
    a * ((k * k + 2.0 * distance / a).sqrt() - k)
}

/// The acceleration that reaches a velocity change `e` (≥ 0) fastest without overshooting it,
/// at jerk `jerk` in periods of `dt` (no acceleration limit applied).
fn landing_acceleration(e: f64, jerk: f64, dt: f64) -> f64 {
    let last = jerk * dt * dt;
    if e <= last {
        // Within one jerk step of the target: land on it exactly.
        e / dt
    } else {
        // The quadratic undercounts the velocity the discrete ramp-down gains by up to J·dt²/8.
        let e = (e - last / 8.0).max(last);
        jerk * ((dt * dt / 4.0 + 2.0 * e / jerk).sqrt() - dt / 2.0)
    }
}

/// The next acceleration of a joint at `q` moving at `v` with acceleration `a`, tracking the
/// velocity `target` within `bounds` over the period `dt`: within one jerk step of `a`, within
/// `±A`, landing on the target without overshoot, and braking at the jerk limit whenever the
/// motion would otherwise come closer to a position limit than it can stop in.
pub fn next_acceleration(
    q: f64,
    v: f64,
    a: f64,
    target: f64,
    bounds: &JointBounds,
    dt: f64,
) -> f64 {
    let (vmax, amax, jerk) = (bounds.velocity, bounds.acceleration, bounds.jerk);
    let step = jerk * dt;
    // An acceleration outside ±A (a step the clamp cut short) counts as the limit itself.
    let a = a.clamp(-amax, amax);
    let (lo, hi) = ((a - step).max(-amax), (a + step).min(amax));
    // The target no faster than the joint can still stop from before either position limit.
    let cap = |room: f64| braking_speed(room, amax, jerk, dt).min(vmax);
    let (up, down) = (cap(bounds.upper - q), cap(q - bounds.lower));
    let e = target.clamp(-down, up) - v;
    let wanted = landing_acceleration(e.abs(), jerk, dt)
        .min(amax)
        .copysign(e);
    let mut next = wanted.clamp(lo, hi);
    // Braking before the position limits: this period's step and the stop after it must fit.
    // The stop grows with the acceleration, so the largest acceleration that fits is found by
    // bisection between the most braking one and the wanted one (only near a limit).
    let towards = |a: f64| {
        let v_next = v + a * dt;
        if v_next > 0.0 {
            (v_next, a, bounds.upper - q)
        } else {
            (-v_next, -a, q - bounds.lower)
        }
    };
    let fits = |a: f64| {
        let (speed, accel, room) = towards(a);
        speed <= 0.0
            || stop_distance(speed, accel, amax, jerk) + period_margin(speed, dt) <= room + ROUNDING
    };
    if !fits(next) {
        // The most braking acceleration against the direction the step would take.
        let brake = if v + next * dt > 0.0 { lo } else { hi };
        if fits(brake) {
            let (mut safe, mut unsafe_) = (brake, next);
            for _ in 0..24 {
                let mid = 0.5 * (safe + unsafe_);
                if fits(mid) {
                    safe = mid;
                } else {
                    unsafe_ = mid;
                }
            }
            next = safe;
        } else {
            next = brake;
        }
    }
    next
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const DT: f64 = 0.001;

    fn bounds(jerk: f64) -> JointBounds {
        JointBounds {
            velocity: 1.71,
            acceleration: 10.0,
            jerk,
            lower: -2.96,
            upper: 2.96,
        }
    }

    /// Integrates a joint from (q, v, a) towards `targets` (one per period) as the shaper does;
    /// every (q, v, a) visited.
    fn run(
        mut q: f64,
        mut v: f64,
        mut a: f64,
        targets: &[f64],
        b: &JointBounds,
    ) -> Vec<(f64, f64, f64)> {
        let mut out = Vec::with_capacity(targets.len());
        for &t in targets {
            a = next_acceleration(q, v, a, t, b, DT);
            v += a * DT;
            q += v * DT;
            out.push((q, v, a));
        }
        out
    }

    #[test]
    fn from_rest_to_full_speed_the_acceleration_ramps_at_the_jerk_limit() {
        let b = bounds(5000.0);
        let states = run(0.0, 0.0, 0.0, &[1.0; 400], &b);
        assert!((states[0].2 - 5.0).abs() < 1e-9, "{:?}", states[0]);
        assert!((states[1].2 - 10.0).abs() < 1e-9);
        let last = states.last().unwrap();
        assert!(
            (last.1 - 1.0).abs() < 1e-12,
            "settles on the target: {last:?}"
        );
        assert!(last.2.abs() < 1e-12);
        assert!(states.iter().all(|s| s.1 <= 1.0 + 1e-12), "no overshoot");
    }

    #[test]
    fn a_stop_from_full_speed_ends_within_the_documented_distance() {
        // 1.71 rad/s at 10 rad/s² and 5000 rad/s³: v²/2A + v·A/2J + the period margin.
        let b = bounds(5000.0);
        let states = run(0.0, 1.71, 0.0, &[0.0; 400], &b);
        let stopped = states.iter().position(|s| s.1.abs() < 1e-9).unwrap();
        let distance = states[stopped].0;
        let documented = stop_distance(1.71, 0.0, 10.0, 5000.0) + period_margin(1.71, DT);
        assert!(
            distance <= documented,
            "{distance} > {documented} (after {stopped} ms)"
        );
        assert!(
            distance > 0.146 && documented < 0.152,
            "{distance} {documented}"
        );
    }

    #[test]
    fn without_a_jerk_limit_the_target_is_taken_within_the_acceleration() {
        let b = bounds(f64::INFINITY);
        let a = next_acceleration(0.0, 0.0, 0.0, 0.005, &b, DT);
        assert!((a - 5.0).abs() < 1e-9);
        let a = next_acceleration(0.0, 0.0, 0.0, 1.0, &b, DT);
        assert_eq!(a, 10.0);
    }

    #[test]
    fn a_joint_driven_at_its_limit_brakes_and_stops_before_it() {
        let b = bounds(5000.0);
        let states = run(2.5, 1.71, 0.0, &[1.71; 2000], &b);
        let top = states.iter().map(|s| s.0).fold(f64::MIN, f64::max);
        assert!(top <= b.upper, "{top}");
        assert!(top > b.upper - 0.01, "stops close to the limit: {top}");
        let last = states.last().unwrap();
        assert!(last.1.abs() < 1e-9 && last.2.abs() < 1e-9, "{last:?}");
    }

    #[test]
    fn the_braking_speed_is_the_stop_distance_inverted() {
        for d in [0.0, 1e-4, 0.01, 0.3, 2.0] {
            let v = braking_speed(d, 10.0, 5000.0, DT);
            let s = stop_distance(v, 0.0, 10.0, 5000.0) + period_margin(v, DT);
            if v > 0.06 {
                // Where the closed form is exact (the profile reaches −A).
                assert!((s - d).abs() < 1e-9, "{d}: {s}");
            } else {
                assert!(s <= d + 1e-12 || v * DT < 1e-6, "{d}: {s}");
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Whatever the targets do, every step keeps the jerk, acceleration, velocity and
        /// position limits.
        #[test]
        fn any_target_sequence_keeps_every_limit(
            q0 in -2.9f64..2.9,
            v0 in -1.0f64..1.0,
            jerk in prop::sample::select(vec![500.0, 3750.0, 5000.0, 10000.0]),
            targets in prop::collection::vec((-3.0f64..3.0, 1usize..400), 1..8),
        ) {
            let b = bounds(jerk);
            // Start from a state that can still stop before its limit.
            let room = if v0 > 0.0 { b.upper - q0 } else { q0 - b.lower };
            prop_assume!(stop_distance(v0.abs(), 0.0, 10.0, jerk) + period_margin(v0, DT) < room);
            let seq: Vec<f64> = targets.iter().flat_map(|&(t, n)| std::iter::repeat_n(t, n)).collect();
            let states = run(q0, v0, 0.0, &seq, &b);
            let mut a_prev = 0.0;
            for (k, &(q, v, a)) in states.iter().enumerate() {
                prop_assert!(q >= b.lower && q <= b.upper, "step {k}: q {q}");
                prop_assert!(v.abs() <= b.velocity + 1e-9, "step {k}: v {v}");
                prop_assert!(a.abs() <= b.acceleration + 1e-9, "step {k}: a {a}");
                prop_assert!((a - a_prev).abs() <= jerk * DT * (1.0 + 1e-9), "step {k}: jerk");
                a_prev = a;
            }
        }
    }
}
