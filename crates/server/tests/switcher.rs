//! The switcher on its own: clutch hysteresis, mode priority, the both-pressed rule, hold.

use selfmotion_server::{Clutch, ClutchConfig, Mode, Switcher};

const C: ClutchConfig = ClutchConfig {
    engage: 0.6,
    release: 0.4,
};

#[test]
fn clutch_engages_at_the_engage_threshold_and_releases_only_at_the_release_threshold() {
    let mut clutch = Clutch::default();
    assert!(!clutch.update(0.59, &C));
    assert!(clutch.update(0.6, &C));
    // Between the thresholds the clutch keeps its state (no chatter).
    assert!(clutch.update(0.45, &C));
    assert!(clutch.update(0.41, &C));
    assert!(!clutch.update(0.4, &C));
    assert!(!clutch.update(0.55, &C));
    assert!(!clutch.engaged());
}

#[test]
fn right_clutch_selects_end_effector_and_left_with_a_group_selects_null_space() {
    let mut s = Switcher::default();
    assert_eq!(s.update(0.0, 0.0, true, &C), Mode::Hold);
    assert_eq!(s.update(1.0, 0.0, false, &C), Mode::EndEffector);
    assert_eq!(s.update(0.0, 0.0, false, &C), Mode::Hold);
    assert_eq!(s.update(0.0, 1.0, true, &C), Mode::NullSpace);
}

#[test]
fn left_clutch_without_a_group_holds_but_counts_as_engaged() {
    let mut s = Switcher::default();
    assert_eq!(s.update(0.0, 1.0, false, &C), Mode::Hold);
    assert!(s.left_engaged());
    // Selecting a group while the clutch stays pressed engages null space.
    assert_eq!(s.update(0.0, 1.0, true, &C), Mode::NullSpace);
}

#[test]
fn the_active_mode_keeps_control_when_the_other_clutch_is_pressed_too() {
    let mut s = Switcher::default();
    assert_eq!(s.update(1.0, 0.0, true, &C), Mode::EndEffector);
    assert_eq!(s.update(1.0, 1.0, true, &C), Mode::EndEffector);
    // Releasing the active clutch hands control to the one still held.
    assert_eq!(s.update(0.0, 1.0, true, &C), Mode::NullSpace);
    assert_eq!(s.update(1.0, 1.0, true, &C), Mode::NullSpace);
    assert_eq!(s.update(1.0, 0.0, true, &C), Mode::EndEffector);
}

#[test]
fn both_clutches_engaging_together_from_hold_give_end_effector() {
    let mut s = Switcher::default();
    assert_eq!(s.update(1.0, 1.0, true, &C), Mode::EndEffector);
}

#[test]
fn hold_forces_hold_and_a_still_pressed_clutch_re_engages_on_the_next_update() {
    let mut s = Switcher::default();
    s.update(1.0, 0.0, false, &C);
    s.hold();
    assert_eq!(s.mode(), Mode::Hold);
    assert_eq!(s.update(1.0, 0.0, false, &C), Mode::EndEffector);
}

#[test]
fn mode_codes_round_trip() {
    for m in [Mode::Hold, Mode::EndEffector, Mode::NullSpace] {
        assert_eq!(Mode::from_code(m as u32), Some(m));
    }
    assert_eq!(Mode::from_code(3), None);
    assert_eq!(Mode::NullSpace.as_str(), "null_space");
}
