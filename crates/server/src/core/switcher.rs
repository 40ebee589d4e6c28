//! The controller switcher (thesis' `controller_switcher`): Hold, EndEffector, NullSpace.
//!
//! Rules:
//! - a clutch engages when its trigger reaches `clutch.engage` and releases when it falls to
//!   `clutch.release` (hysteresis, so a trigger resting near one threshold does not chatter);
//! - right clutch engaged → EndEffector; left clutch engaged with a group selected → NullSpace;
//!   nothing engaged → Hold;
//! - **both engaged**: the mode that was already active keeps control until its own clutch is
//!   released; when both engage in the same cycle from Hold, EndEffector wins (the right hand is
//!   the primary hand). When the active clutch releases while the other is still held, control
//!   passes to the other mode (which re-anchors, so nothing jumps).

use crate::core::config::ClutchConfig;

/// Control mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum Mode {
    /// The arm holds its last commanded position.
    #[default]
    Hold = 0,
    /// The right hand drives the flange pose.
    EndEffector = 1,
    /// The left hand turns a joint group with the flange position held.
    NullSpace = 2,
}

impl Mode {
    /// Every mode, in wire-number order.
    pub const ALL: [Mode; 3] = [Mode::Hold, Mode::EndEffector, Mode::NullSpace];

    /// The mode with wire number `code` (as in the state message), if there is one.
    pub fn from_code(code: u32) -> Option<Mode> {
        Mode::ALL.into_iter().find(|m| *m as u32 == code)
    }

    /// `"hold"`, `"end_effector"` or `"null_space"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Hold => "hold",
            Mode::EndEffector => "end_effector",
            Mode::NullSpace => "null_space",
        }
    }
}

/// One dual-stage trigger used as a clutch, with hysteresis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Clutch {
    engaged: bool,
    /// Set by [`Clutch::require_release`]: the trigger must fall to the release threshold before
    /// it may engage again.
    blocked: bool,
}

impl Clutch {
    /// Feeds a trigger value; returns whether the clutch is engaged.
    pub fn update(&mut self, trigger: f64, config: &ClutchConfig) -> bool {
        if self.blocked {
            if trigger <= config.release {
                self.blocked = false;
            }
            self.engaged = false;
            return false;
        }
        if self.engaged {
            if trigger <= config.release {
                self.engaged = false;
            }
        } else if trigger >= config.engage {
            self.engaged = true;
        }
        self.engaged
    }

    /// Releases the clutch and keeps it released until the trigger has been let go (a fresh
    /// clutch is needed, e.g. after a re-sync).
    pub fn require_release(&mut self) {
        self.engaged = false;
        self.blocked = true;
    }

    /// Whether the clutch waits for its trigger to be let go.
    pub fn blocked(&self) -> bool {
        self.blocked
    }

    /// Whether the clutch is engaged.
    pub fn engaged(&self) -> bool {
        self.engaged
    }
}

/// The switcher's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Switcher {
    right: Clutch,
    left: Clutch,
    mode: Mode,
}

impl Switcher {
    /// Feeds both triggers and the selected group; returns the new mode.
    pub fn update(
        &mut self,
        right: f64,
        left: f64,
        group_selected: bool,
        config: &ClutchConfig,
    ) -> Mode {
        let ee = self.right.update(right, config);
        let ns = self.left.update(left, config) && group_selected;
        self.mode = match (self.mode, ee, ns) {
            (Mode::EndEffector, true, _) => Mode::EndEffector,
            (Mode::NullSpace, _, true) => Mode::NullSpace,
            (_, true, _) => Mode::EndEffector,
            (_, false, true) => Mode::NullSpace,
            (_, false, false) => Mode::Hold,
        };
        self.mode
    }

    /// Forces Hold (after a refused input); clutches keep their state, so holding a trigger
    /// re-engages — and re-anchors — on the next valid input.
    pub fn hold(&mut self) {
        self.mode = Mode::Hold;
    }

    /// Forces Hold and requires both triggers to be let go before either clutch engages again.
    pub fn require_release(&mut self) {
        self.mode = Mode::Hold;
        self.right.require_release();
        self.left.require_release();
    }

    /// Whether a clutch waits for its trigger to be let go.
    pub fn awaiting_release(&self) -> bool {
        self.right.blocked() || self.left.blocked()
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Whether the left clutch is engaged (whatever the group selection).
    pub fn left_engaged(&self) -> bool {
        self.left.engaged()
    }
}
