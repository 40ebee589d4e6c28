//! The core's settings (`TeleopConfig` and its sections, `[[obstacles]]`): defined with every
//! other setting in [`crate::config::teleop`] and re-exported here, where the core's users look
//! for them.

pub use crate::config::teleop::*;
