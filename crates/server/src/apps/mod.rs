//! The applications built on the cycle: [`serve`] (the real-time loop over iceoryx2),
//! [`session`] (the same cycle stepped in-process), [`demo`] (the thesis scenario with the
//! scripted operator), [`probe`] (an operator client for smoke tests) and [`robot_sim`] (a
//! simulated robot in its own process). [`build`] turns the configuration into the things they
//! run: the robot model, the backends, the recorder.

pub mod build;
pub mod demo;
#[cfg(feature = "fri")]
pub mod fri_sim;
pub mod probe;
pub mod robot_sim;
pub mod serve;
pub mod session;
pub use crate::signals;
