//! The message layouts documented in docs/protocol.md match the Rust structs (sizes, type names),
//! and conversions round-trip.

use selfmotion_server::wire::{
    FeedbackMsg, HandMsg, JointCommandMsg, MeasuredStateMsg, OperatorInputMsg, RobotStateMsg,
};
use selfmotion_server::{Hand, OperatorInput};

fn documented_size(doc: &str, type_name: &str) -> usize {
    let heading = format!("### `{type_name}` (");
    let start = doc
        .find(&heading)
        .unwrap_or_else(|| panic!("docs/protocol.md has no heading for {type_name}"))
        + heading.len();
    let end = doc[start..].find(" bytes").unwrap() + start;
    doc[start..end].parse().unwrap()
}

#[test]
fn documented_sizes_match_the_structs() {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/protocol.md"
    ))
    .unwrap();
    assert_eq!(
        documented_size(&doc, "selfmotion::Hand"),
        size_of::<HandMsg>()
    );
    assert_eq!(
        documented_size(&doc, "selfmotion::OperatorInput"),
        size_of::<OperatorInputMsg>()
    );
    assert_eq!(
        documented_size(&doc, "selfmotion::RobotState"),
        size_of::<RobotStateMsg>()
    );
    assert_eq!(
        documented_size(&doc, "selfmotion::Feedback"),
        size_of::<FeedbackMsg>()
    );
    assert_eq!(
        documented_size(&doc, "selfmotion::JointCommand"),
        size_of::<JointCommandMsg>()
    );
    assert_eq!(
        documented_size(&doc, "selfmotion::MeasuredState"),
        size_of::<MeasuredStateMsg>()
    );
}

#[test]
fn type_names_are_explicit() {
    use iceoryx2::prelude::ZeroCopySend;
    unsafe {
        assert_eq!(OperatorInputMsg::type_name(), "selfmotion::OperatorInput");
        assert_eq!(RobotStateMsg::type_name(), "selfmotion::RobotState");
        assert_eq!(FeedbackMsg::type_name(), "selfmotion::Feedback");
        assert_eq!(JointCommandMsg::type_name(), "selfmotion::JointCommand");
        assert_eq!(MeasuredStateMsg::type_name(), "selfmotion::MeasuredState");
    }
}

#[test]
fn input_round_trips_and_negative_group_means_none() {
    let input = OperatorInput {
        seq: 42,
        timestamp: 1.5,
        right: Hand::at([0.1, 0.2, 0.3], [0.0, 0.0, 0.0, 1.0], 0.7),
        left: Hand::ABSENT,
        group: Some(2),
    };
    let msg = OperatorInputMsg::from_input(&input, 3);
    assert_eq!(msg.to_input(), input);
    let mut none = msg;
    none.group = -1;
    assert_eq!(none.to_input().group, None);
}
