//! The external robot over iceoryx2: the server's [`ExternalLink`].

use crate::robot::{ExternalLink, JointCommand};
use crate::wire::{JointCommandMsg, MAX_JOINTS, MeasuredStateMsg};

use super::services::RobotLinkPorts;

impl ExternalLink for RobotLinkPorts {
    fn publish(&mut self, command: &JointCommand) {
        let mut q = [0.0; MAX_JOINTS];
        q.copy_from_slice(command.q.as_slice());
        let msg = JointCommandMsg {
            seq: command.seq,
            t: command.t,
            dof: command.dof as u32,
            reserved: 0,
            q,
        };
        if let Ok(sample) = self.command.loan_uninit() {
            let _ = sample.write_payload(msg).send();
        }
    }

    fn receive(&mut self) -> Option<MeasuredStateMsg> {
        match self.state.receive() {
            Ok(Some(sample)) => Some(*sample.payload()),
            _ => None,
        }
    }
}
