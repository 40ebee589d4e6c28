//! The relay thread: owns the iceoryx2 [`Client`], forwards the controller's inputs (bridging
//! short browser stalls), and fans state messages out to every page.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use selfmotion_kinematics::Chain;

use super::hub::{Hub, Outbound, RelayInput};
use super::messages::{self, PageInput};
use crate::config::ServiceNames;
use crate::core::input::Hand;
use crate::ipc::client::Client;

/// How long the relay keeps repeating a silent controller's newest input.
pub const KEEPALIVE_FOR: Duration = Duration::from_millis(250);

/// How often it repeats it (the server's input timeout is 100 ms by default).
pub const KEEPALIVE_PERIOD: Duration = Duration::from_millis(20);

pub(super) fn relay(
    hub: Arc<Hub>,
    services: ServiceNames,
    chain: Chain,
    inputs: Receiver<RelayInput>,
    period: Duration,
) {
    let mut client: Option<Client> = None;
    let mut last_try = Instant::now() - Duration::from_secs(10);
    // (server seq, page seq, controller id) of inputs not yet reflected in a state.
    let mut pending: std::collections::VecDeque<(u64, u64, u64)> = Default::default();
    let mut last_sent = Instant::now();
    let mut last_cycle = 0u64;
    let mut ack: Option<(u64, u64)> = None; // (controller id, page seq)
    // The controller's newest input, when it came, and when it was last sent to the server.
    let mut newest: Option<(u64, PageInput, Instant)> = None;
    let mut last_relayed = Instant::now();
    loop {
        if client.is_none() && last_try.elapsed() > Duration::from_millis(500) {
            last_try = Instant::now();
            client = Client::connect(&services, Duration::from_millis(200), chain.clone()).ok();
            hub.server_up.store(client.is_some(), Ordering::Relaxed);
        }
        let mut fresh_ack = false;
        match inputs.recv_timeout(Duration::from_millis(1)) {
            Ok(msg) => {
                let mut batch = vec![msg];
                batch.extend(inputs.try_iter());
                for msg in batch {
                    let Some(c) = client.as_mut() else { continue };
                    match msg {
                        RelayInput::Input(id, input) => {
                            newest = Some((id, input, Instant::now()));
                            last_relayed = Instant::now();
                            if let Ok(seq) = c.send(input.right, input.left, input.group) {
                                pending.push_back((seq, input.seq, id));
                                if pending.len() > 4096 {
                                    pending.pop_front();
                                }
                            }
                        }
                        RelayInput::Released => {
                            newest = None;
                            let _ = c.send(Some(Hand::ABSENT), Some(Hand::ABSENT), None);
                            pending.clear();
                            ack = None;
                        }
                    }
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return,
        }
        let Some(c) = client.as_mut() else { continue };
        // Bridge browser hiccups (a garbage-collection pause, a slow render): repeat the newest
        // input every KEEPALIVE_PERIOD for up to KEEPALIVE_FOR after it came; a page that stays
        // silent longer lets the server's input timeout hold the arm.
        if let Some((_, input, at)) = newest {
            if at.elapsed() > KEEPALIVE_FOR {
                newest = None;
            } else if last_relayed.elapsed() >= KEEPALIVE_PERIOD {
                last_relayed = Instant::now();
                let _ = c.send(input.right, input.left, input.group);
            }
        }
        if c.poll().is_err() {
            client = None;
            hub.server_up.store(false, Ordering::Relaxed);
            continue;
        }
        let Some(state) = c.latest_state().copied() else {
            continue;
        };
        while let Some(&(server_seq, page_seq, id)) = pending.front() {
            if server_seq > state.input_seq {
                break;
            }
            ack = Some((id, page_seq));
            fresh_ack = true;
            pending.pop_front();
        }
        let new_cycle = state.cycle != last_cycle;
        if !(new_cycle && (fresh_ack || last_sent.elapsed() >= period)) {
            // A server that stopped answering: reconnect after a while.
            if !new_cycle && last_sent.elapsed() > Duration::from_secs(2) {
                client = None;
                hub.server_up.store(false, Ordering::Relaxed);
                last_sent = Instant::now();
            }
            continue;
        }
        last_cycle = state.cycle;
        last_sent = Instant::now();
        let haptic = c.take_haptic();
        let feedback = c.latest_feedback().copied();
        let controller = hub.controller_id();
        let plain = Arc::new(messages::state_message(
            &state,
            feedback.as_ref(),
            haptic.as_ref(),
            None,
            controller.is_some(),
        ));
        let acked = ack
            .filter(|(id, _)| Some(*id) == controller)
            .map(|(_, page_seq)| {
                Arc::new(messages::state_message(
                    &state,
                    feedback.as_ref(),
                    haptic.as_ref(),
                    Some(page_seq),
                    true,
                ))
            });
        hub.states.send_replace(Some(Outbound { plain, acked }));
    }
}
