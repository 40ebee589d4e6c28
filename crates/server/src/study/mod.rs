//! Study tools: the thesis [`scenario`] as data, the [`scripted`] operator that runs it, and
//! the thesis' [`metrics`] (trajectory accuracy, completion time, effort, acceptance).

pub mod metrics;
pub mod scenario;
pub mod scripted;
