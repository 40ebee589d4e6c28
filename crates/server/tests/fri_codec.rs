//! The FRI codec against byte vectors from the protocol facts (`shared/robot/fri.md` §2–3):
//! CRC-32 check value, the worked 2.7 datagram, message identifiers, unpacked joint values,
//! strict framing checks, and no allocation once a session is warmed up.
#![cfg(feature = "fri")]

#[path = "../../../tests/support/counting_allocator.rs"]
mod counting_allocator;
#[path = "../../../tests/support/fri_messages.rs"]
mod fri_messages;

use counting_allocator::{CountingAllocator, allocations};
use selfmotion_server::robot::fri::proto::{
    FriCommandMessage, FriConnectionQuality, FriMonitoringMessage, FriSessionState, JointValues,
    MessageHeader,
};
use selfmotion_server::robot::fri::{
    COMMAND_ID, CodecError, Framing, MONITORING_ID, decode_command, decode_monitoring,
    detect_framing, encode_command, encode_monitoring, joints,
};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn hex(s: &str) -> Vec<u8> {
    let s: String = s.chars().filter(|c| c.is_ascii_hexdigit()).collect();
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn header_only_command(seq: u32, reflected: u32) -> FriCommandMessage {
    FriCommandMessage {
        header: MessageHeader {
            message_identifier: COMMAND_ID,
            sequence_counter: seq,
            reflected_sequence_counter: reflected,
        },
        command_data: None,
    }
}

fn monitoring(seq: u32, q: [f64; 7]) -> FriMonitoringMessage {
    fri_messages::monitoring(
        seq,
        FriSessionState::CommandingActive,
        FriConnectionQuality::Excellent,
        1,
        1,
        &q,
        &q,
    )
}

#[test]
fn the_crc_is_crc32_iso_hdlc() {
    assert_eq!(crc32fast::hash(b"123456789"), 0xCBF4_3926);
}

#[test]
fn a_header_only_command_is_the_worked_datagram_of_the_facts() {
    let mut out = [0u8; 64];
    let n = encode_command(&header_only_command(0, 1), Framing::Framed, &mut out).unwrap();
    assert_eq!(
        &out[..n],
        hex("0a000000 0a08088180 0d100018 01 6d8fd1f1").as_slice()
    );
    // 1.x / 2.5: the bare payload, 10 bytes.
    let n = encode_command(&header_only_command(0, 1), Framing::Bare, &mut out).unwrap();
    assert_eq!(&out[..n], hex("0a 08 08 81 80 0d 10 00 18 01").as_slice());
    let mut back = FriCommandMessage::default();
    decode_command(
        &hex("0a000000 0a08088180 0d100018 01 6d8fd1f1"),
        Framing::Framed,
        &mut back,
    )
    .unwrap();
    assert_eq!(back, header_only_command(0, 1));
}

#[test]
fn message_identifiers_encode_as_in_the_facts() {
    let mut out = [0u8; 2048];
    let n = encode_monitoring(&monitoring(7, [0.0; 7]), Framing::Bare, &mut out).unwrap();
    // Top-level field 1 (header), length, then header field 1 = 0x245142.
    assert_eq!(out[0], 0x0a);
    assert_eq!(&out[2..6], &[0x08, 0xc2, 0xa2, 0x91]);
    assert_eq!(out[6], 0x01);
    assert!(n < 1492);
}

#[test]
fn joint_values_are_written_unpacked_one_tag_per_double() {
    let v = JointValues {
        value: vec![1.0; 7],
    };
    let bytes = prost::Message::encode_to_vec(&v);
    assert_eq!(bytes.len(), 7 * 9);
    assert!(bytes.chunks(9).all(|c| c[0] == 0x09));
}

#[test]
fn a_monitoring_message_round_trips_in_both_framings_and_the_framing_is_detected() {
    let q = [0.1, -0.2, 0.3, -1.2, 0.0, 0.9, 0.05];
    let sent = monitoring(42, q);
    for framing in [Framing::Bare, Framing::Framed] {
        let mut out = [0u8; 2048];
        let n = encode_monitoring(&sent, framing, &mut out).unwrap();
        assert_eq!(detect_framing(&out[..n]), Some(framing));
        let mut got = FriMonitoringMessage::default();
        decode_monitoring(&out[..n], framing, &mut got).unwrap();
        assert_eq!(got.header.sequence_counter, 42);
        let m = got.monitor_data.as_ref().unwrap();
        assert_eq!(joints(&m.measured_joint_position), Some(q.as_slice()));
        assert_eq!(joints(&m.commanded_joint_position), None);
    }
}

#[test]
fn bad_datagrams_are_refused_with_the_reason() {
    let mut out = [0u8; 2048];
    let n = encode_monitoring(&monitoring(1, [0.0; 7]), Framing::Framed, &mut out).unwrap();
    let good = out[..n].to_vec();
    let mut into = FriMonitoringMessage::default();
    // A flipped payload bit: the CRC catches it.
    let mut flipped = good.clone();
    flipped[10] ^= 0x40;
    assert!(matches!(
        decode_monitoring(&flipped, Framing::Framed, &mut into),
        Err(CodecError::CrcMismatch { .. })
    ));
    // Trailing bytes, or a truncated datagram: the length must match exactly.
    let mut long = good.clone();
    long.push(0);
    assert!(matches!(
        decode_monitoring(&long, Framing::Framed, &mut into),
        Err(CodecError::LengthMismatch { .. })
    ));
    assert!(matches!(
        decode_monitoring(&good[..n - 1], Framing::Framed, &mut into),
        Err(CodecError::LengthMismatch { .. })
    ));
    assert_eq!(
        decode_monitoring(&good[..5], Framing::Framed, &mut into),
        Err(CodecError::TooShort(5))
    );
    // A length beyond the limit.
    let mut huge = good.clone();
    huge[..4].copy_from_slice(&5000u32.to_le_bytes());
    assert!(matches!(
        decode_monitoring(&huge, Framing::Framed, &mut into),
        Err(CodecError::TooLong(5000))
    ));
    assert!(matches!(
        decode_monitoring(&[0x0a; 1600], Framing::Bare, &mut into),
        Err(CodecError::TooLong(1600))
    ));
    // A command where a monitoring message was due.
    let n = encode_command(&header_only_command(3, 4), Framing::Bare, &mut out).unwrap();
    assert_eq!(
        decode_monitoring(&out[..n], Framing::Bare, &mut into),
        Err(CodecError::WrongIdentifier {
            expected: MONITORING_ID,
            got: COMMAND_ID
        })
    );
    // Garbage.
    assert!(matches!(
        decode_monitoring(&[0xff, 0xff, 0xff], Framing::Bare, &mut into),
        Err(CodecError::Decode(_))
    ));
    // A buffer too small to write into.
    let mut tiny = [0u8; 4];
    assert!(matches!(
        encode_command(&header_only_command(0, 1), Framing::Framed, &mut tiny),
        Err(CodecError::BufferTooSmall { needed: 18, .. })
    ));
}

#[test]
fn decoding_and_encoding_a_session_does_not_allocate_after_the_first_cycle() {
    let mut datagram = [0u8; 2048];
    let mut reply = [0u8; 2048];
    let mut received = FriMonitoringMessage::default();
    let mut command = fri_messages::command(0, 0, &[0.0; 7]);
    // The controller's messages are prepared up front (their allocation is not the client's).
    let sent: Vec<(usize, [u8; 2048])> = (0..100u32)
        .map(|k| {
            let mut buf = [0u8; 2048];
            let n = encode_monitoring(
                &monitoring(k, [0.01 * k as f64; 7]),
                Framing::Framed,
                &mut buf,
            )
            .unwrap();
            (n, buf)
        })
        .collect();
    // Warm-up: the first message sizes the vectors.
    datagram[..sent[0].0].copy_from_slice(&sent[0].1[..sent[0].0]);
    decode_monitoring(&datagram[..sent[0].0], Framing::Framed, &mut received).unwrap();
    let before = allocations();
    for (n, bytes) in &sent[1..] {
        decode_monitoring(&bytes[..*n], Framing::Framed, &mut received).unwrap();
        let q = joints(
            &received
                .monitor_data
                .as_ref()
                .unwrap()
                .measured_joint_position,
        )
        .unwrap();
        let c = command.command_data.as_mut().unwrap();
        let target = c.joint_position.as_mut().unwrap();
        target.value.clear();
        target.value.extend_from_slice(q);
        command.header.sequence_counter = command.header.sequence_counter.wrapping_add(1);
        command.header.reflected_sequence_counter = received.header.sequence_counter;
        encode_command(&command, Framing::Framed, &mut reply).unwrap();
    }
    assert_eq!(allocations() - before, 0);
}

/// D×7 of the facts: `09` + the little-endian double, for q = [0, .5, −.5, 1, −1, 2, .25].
const D7: &str = "09 0000000000000000 09 000000000000e03f 09 000000000000e0bf 09 000000000000f03f \
                  09 000000000000f0bf 09 0000000000000040 09 000000000000d03f";
const Q: [f64; 7] = [0.0, 0.5, -0.5, 1.0, -1.0, 2.0, 0.25];

#[test]
fn a_joint_command_is_byte_identical_to_the_sdk_vector() {
    let command = fri_messages::command(5, 7, &Q);
    let expected = hex(&format!(
        "4d0000000a080881800d1005180712410a3f {D7} 757ee44b"
    ));
    assert_eq!(expected.len(), 85);
    let mut out = [0u8; 256];
    let n = encode_command(&command, Framing::Framed, &mut out).unwrap();
    assert_eq!(&out[..n], expected.as_slice());
    // 1.x: the same payload without the length and the CRC.
    let n = encode_command(&command, Framing::Bare, &mut out).unwrap();
    assert_eq!(&out[..n], &expected[4..81]);
}

#[test]
fn the_sdk_monitoring_vector_decodes() {
    use selfmotion_server::robot::fri::proto::{DriveState, OperationMode};
    let bytes = hex(&format!(
        "7e0000000a0908c2a29101106418051216080710002802280228022802280228022802300238001a4f0a3f \
         {D7} 7a0c0880e2cfaa061080cab5ee0122080802100318052001c35a7ab0"
    ));
    assert_eq!(bytes.len(), 134);
    assert_eq!(detect_framing(&bytes), Some(Framing::Framed));
    let mut m = FriMonitoringMessage::default();
    decode_monitoring(&bytes, Framing::Framed, &mut m).unwrap();
    assert_eq!(m.header.sequence_counter, 100);
    assert_eq!(m.header.reflected_sequence_counter, 5);
    let c = m.connection_info.unwrap();
    assert_eq!(c.session_state, FriSessionState::MonitoringReady as i32);
    assert_eq!(c.quality, FriConnectionQuality::Excellent as i32);
    assert_eq!((c.send_period, c.receive_multiplier), (Some(5), Some(1)));
    let r = m.robot_info.as_ref().unwrap();
    assert_eq!(r.operation_mode, Some(OperationMode::AutomaticMode as i32));
    assert_eq!(r.drive_state, vec![DriveState::Active as i32; 7]);
    let d = m.monitor_data.as_ref().unwrap();
    assert_eq!(joints(&d.measured_joint_position), Some(Q.as_slice()));
    let ts = d.timestamp.unwrap();
    assert_eq!((ts.sec, ts.nanosec), (1_700_000_000, 500_000_000));
}

#[test]
fn the_fri_backend_answers_and_reads_a_session_without_allocating() {
    use selfmotion_server::MeasuredState;
    use selfmotion_server::robot::Backend;
    use selfmotion_server::robot::fri::{FriBackend, FriLink};
    let controller = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut backend = FriBackend::bind(
        FriLink {
            bind: "127.0.0.1:0".parse().unwrap(),
            robot: Some("127.0.0.1".parse().unwrap()),
            framing: Some(Framing::Framed),
            receive_timeout: 0.5,
            silent_period: 0.001,
        },
        MeasuredState::at_rest(&[0.0; 7]),
    )
    .unwrap();
    let client = backend.local_addr().unwrap();
    let q = [0.1, -0.2, 0.3, -1.2, 0.0, 0.9, 0.05];
    // The controller's datagrams, prepared up front.
    let datagrams: Vec<Vec<u8>> = (1..=200u32)
        .map(|k| {
            let mut buf = [0u8; 2048];
            let n = encode_monitoring(&monitoring(k, q), Framing::Framed, &mut buf).unwrap();
            buf[..n].to_vec()
        })
        .collect();
    let command = selfmotion_kinematics::joint_vector(&q);
    let mut rx = [0u8; 2048];
    controller.send_to(&datagrams[0], client).unwrap();
    backend.command(&command).unwrap();
    backend.advance(0.001).unwrap();
    controller.send_to(&datagrams[1], client).unwrap();
    backend.advance(0.001).unwrap(); // answers #1 (the command vectors are sized here)
    let before = allocations();
    for d in &datagrams[2..] {
        controller.send_to(d, client).unwrap();
        backend.command(&command).unwrap();
        backend.advance(0.001).unwrap();
    }
    assert_eq!(allocations() - before, 0, "per cycle");
    // And the replies reached the controller: the last answers the second to last message.
    controller
        .set_read_timeout(Some(std::time::Duration::from_millis(100)))
        .unwrap();
    let mut last = None;
    while let Ok((n, _)) = controller.recv_from(&mut rx) {
        let mut c = FriCommandMessage::default();
        decode_command(&rx[..n], Framing::Framed, &mut c).unwrap();
        last = Some(c.header.reflected_sequence_counter);
    }
    assert_eq!(last, Some(199));
}
