//! One FRI cycle's protocol work: decode a 2.7 monitoring datagram (COMMANDING_ACTIVE, measured
//! and IPO joints, torques, timestamp) and encode the joint command reply. Baseline in the same
//! run: the CRC-32 of the same datagram alone.
//!
//! `cargo bench -p selfmotion-server --bench fri`; figures go to `benches/README.md`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/support/fri_messages.rs"]
mod fri_messages;
use selfmotion_server::robot::fri::proto::{
    FriConnectionQuality, FriMonitoringMessage, FriSessionState,
};
use selfmotion_server::robot::fri::{
    Framing, decode_monitoring, encode_command, encode_monitoring, joints,
};

fn cycle(c: &mut Criterion) {
    let q = vec![0.1, -0.2, 0.3, -1.2, 0.0, 0.9, 0.05];
    let message = fri_messages::monitoring(
        12,
        FriSessionState::CommandingActive,
        FriConnectionQuality::Excellent,
        1,
        1,
        &q,
        &q,
    );
    let mut datagram = [0u8; 2048];
    let n = encode_monitoring(&message, Framing::Framed, &mut datagram).unwrap();
    let mut received = FriMonitoringMessage::default();
    let mut reply = fri_messages::command(0, 0, &q);
    let mut out = [0u8; 2048];
    let mut g = c.benchmark_group("fri_cycle");
    g.bench_function("baseline_crc32_of_the_datagram", |b| {
        b.iter(|| crc32fast::hash(black_box(&datagram[4..n - 4])))
    });
    g.bench_function("decode_monitoring_and_encode_command", |b| {
        b.iter(|| {
            decode_monitoring(black_box(&datagram[..n]), Framing::Framed, &mut received).unwrap();
            let measured = joints(
                &received
                    .monitor_data
                    .as_ref()
                    .unwrap()
                    .measured_joint_position,
            )
            .unwrap();
            let target = reply
                .command_data
                .as_mut()
                .unwrap()
                .joint_position
                .as_mut()
                .unwrap();
            target.value.clear();
            target.value.extend_from_slice(measured);
            reply.header.sequence_counter = reply.header.sequence_counter.wrapping_add(1);
            reply.header.reflected_sequence_counter = received.header.sequence_counter;
            encode_command(&reply, Framing::Framed, &mut out).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, cycle);
criterion_main!(benches);
