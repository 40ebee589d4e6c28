//! iceoryx2 plumbing: the service names and every port the processes open ([`services`], the
//! only place a service is set up), the external robot's link ([`link`]), and the operator
//! [`client`].

pub mod client;
pub mod link;
pub mod services;

pub use client::{Client, ClientError};
pub use services::{IpcError, STATE_BUFFER};
