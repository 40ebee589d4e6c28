//! The messages a recording (and the live view) carries, as Rust types, and their JSON schemas.
//!
//! Our own channels' schemas are generated from these types and the wire messages by `schemars`
//! (draft 07, subschemas inlined — Foxglove does not follow `$ref`s): every field is required,
//! described (units from the doc comments), integers carry their ranges and the mode and status
//! names their enums. Foxglove's well-known messages use Foxglove's published JSON schemas,
//! vendored unchanged in `crates/server/schemas/foxglove/` (see its README), and are written by
//! types that serialise to exactly those shapes.

use std::borrow::Cow;

use schemars::{JsonSchema, Schema, SchemaGenerator, generate::SchemaSettings, json_schema};
use serde::Serialize;

use crate::core::status::StatusCode;
use crate::core::switcher::Mode;
use crate::wire::{FeedbackMsg, OperatorInputMsg, RobotStateMsg};

/// Foxglove's `foxglove.FrameTransforms` JSON schema, as published (`@foxglove/schemas`).
pub const FOXGLOVE_FRAME_TRANSFORMS: &str =
    include_str!("../../schemas/foxglove/FrameTransforms.json");
/// Foxglove's `foxglove.SceneUpdate` JSON schema, as published.
pub const FOXGLOVE_SCENE_UPDATE: &str = include_str!("../../schemas/foxglove/SceneUpdate.json");
/// Foxglove's `foxglove.Log` JSON schema, as published.
pub const FOXGLOVE_LOG: &str = include_str!("../../schemas/foxglove/Log.json");

/// A time since the Unix epoch, split as ROS and Foxglove do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
pub struct Stamp {
    /// Whole seconds since the Unix epoch.
    pub sec: u32,
    /// Nanoseconds within the second.
    #[schemars(range(max = 999_999_999))]
    pub nsec: u32,
}

impl Stamp {
    /// The stamp of `ns` nanoseconds since the Unix epoch (exact).
    pub fn from_nanos(ns: u64) -> Self {
        Stamp {
            sec: (ns / 1_000_000_000).min(u64::from(u32::MAX)) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// A string that is one of `names` or `"unknown"`.
fn names_schema<'a>(names: impl Iterator<Item = &'a str>, description: &str) -> Schema {
    let names: Vec<&str> = names.chain(["unknown"]).collect();
    json_schema!({
        "type": "string",
        "enum": names,
        "description": description,
    })
}

/// A control mode by name (`"unknown"` for a number no mode has).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(transparent)]
pub struct ModeName(pub &'static str);

impl ModeName {
    /// The name of mode number `code`.
    pub fn of(code: u32) -> Self {
        ModeName(Mode::from_code(code).map_or("unknown", Mode::as_str))
    }
}

impl JsonSchema for ModeName {
    fn schema_name() -> Cow<'static, str> {
        "ModeName".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        names_schema(
            Mode::ALL.iter().map(|m| m.as_str()),
            "The control mode `mode` by name",
        )
    }
}

/// A status by name (`"unknown"` for a number no status has).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(transparent)]
pub struct StatusName(pub &'static str);

impl StatusName {
    /// The name of status number `code`.
    pub fn of(code: u32) -> Self {
        StatusName(StatusCode::from_code(code).map_or("unknown", StatusCode::as_str))
    }
}

impl JsonSchema for StatusName {
    fn schema_name() -> Cow<'static, str> {
        "StatusName".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        names_schema(
            StatusCode::ALL.iter().map(|c| c.as_str()),
            "The status `status` by name",
        )
    }
}

/// `/input`: an operator input as received (`selfmotion.OperatorInput`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[schemars(title = "selfmotion.OperatorInput")]
pub struct InputRecord {
    /// The input message.
    #[serde(flatten)]
    pub msg: OperatorInputMsg,
    /// Server time it was received, s.
    pub received: f64,
}

/// `/state`: a robot state with its mode and status named (`selfmotion.RobotState`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[schemars(title = "selfmotion.RobotState")]
pub struct StateRecord {
    /// The state message.
    #[serde(flatten)]
    pub state: RobotStateMsg,
    /// `mode` by name.
    pub mode_name: ModeName,
    /// `status` by name.
    pub status_name: StatusName,
}

impl StateRecord {
    /// The record of a state.
    pub fn new(state: RobotStateMsg) -> Self {
        StateRecord {
            state,
            mode_name: ModeName::of(state.mode),
            status_name: StatusName::of(state.status),
        }
    }
}

/// `/feedback` (`selfmotion.Feedback`): the wire message as it is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[schemars(title = "selfmotion.Feedback")]
pub struct FeedbackRecord {
    /// The feedback message.
    #[serde(flatten)]
    pub msg: FeedbackMsg,
}

/// A ROS `std_msgs/Header`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
pub struct Header<'a> {
    /// Time of the measurement.
    pub stamp: Stamp,
    /// Frame of the data (empty for joint states).
    pub frame_id: &'a str,
}

/// `/joint_states` and `/joint_commands`: shaped like ROS' `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[schemars(title = "sensor_msgs/msg/JointState")]
pub struct JointState<'a> {
    /// Stamp and frame.
    pub header: Header<'a>,
    /// URDF joint names, base to tip.
    pub name: &'a [String],
    /// Joint positions, rad, one per name.
    pub position: &'a [f64],
    /// Joint velocities, rad/s, one per name, or empty when not given.
    pub velocity: &'a [f64],
    /// Joint torques, N·m, one per name, or empty when not measured.
    pub effort: &'a [f64],
}

/// `/robot_description`: the URDF, shaped like ROS' `std_msgs/msg/String`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[schemars(title = "std_msgs/msg/String")]
pub struct RobotDescription<'a> {
    /// The robot's URDF (XML).
    pub data: &'a str,
}

/// A `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

impl From<[f64; 3]> for Vector3 {
    fn from(v: [f64; 3]) -> Self {
        Vector3 {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

/// A `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// No rotation.
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

impl From<&nalgebra::UnitQuaternion<f64>> for Quaternion {
    fn from(q: &nalgebra::UnitQuaternion<f64>) -> Self {
        Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }
    }
}

/// A `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform<'a> {
    /// Time of the transform.
    pub timestamp: Stamp,
    /// Parent frame (link) name.
    pub parent_frame_id: &'a str,
    /// Child frame (link) name.
    pub child_frame_id: &'a str,
    /// Child origin in the parent frame, m.
    pub translation: Vector3,
    /// Child orientation in the parent frame.
    pub rotation: Quaternion,
}

/// `/tf`: a `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransforms<'a> {
    /// One per link, base to tip.
    pub transforms: Vec<FrameTransform<'a>>,
}

/// A `foxglove.Color`, components 0..1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha (opacity).
    pub a: f64,
}

impl Color {
    /// The colour of red, green, blue and alpha (0..1).
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Self {
        Color { r, g, b, a }
    }
}

/// A `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    /// Position, m.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// A `foxglove.SpherePrimitive` or `foxglove.CubePrimitive` (the same fields).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SizedPrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Extent along x, y, z, m (a sphere's diameters).
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// A `foxglove.CylinderPrimitive`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CylinderPrimitive {
    /// Centre and orientation (axis along z).
    pub pose: Pose,
    /// Diameters along x and y, length along z, m.
    pub size: Vector3,
    /// Scale of the bottom face (1 = a cylinder).
    pub bottom_scale: f64,
    /// Scale of the top face.
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// A `foxglove.LinePrimitive` (a strip: type 0).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    /// `foxglove.LineType`: 0 strip, 1 loop, 2 list.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Origin of the points.
    pub pose: Pose,
    /// Width, m.
    pub thickness: f64,
    /// Whether `thickness` is in pixels instead.
    pub scale_invariant: bool,
    /// The points, m.
    pub points: Vec<Vector3>,
    /// Colour of the whole line.
    pub color: Color,
    /// Per-point colours (empty: `color`).
    pub colors: Vec<Color>,
    /// Point indices (empty: all in order).
    pub indices: Vec<u32>,
}

/// A `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    /// Where.
    pub pose: Pose,
    /// Always face the camera.
    pub billboard: bool,
    /// Size (pixels when `scale_invariant`).
    pub font_size: f64,
    /// Whether `font_size` is in pixels.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// The text.
    pub text: String,
}

/// A `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// A `foxglove.SceneEntity` with the primitives this server draws (the others empty).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    /// Time of the entity.
    pub timestamp: Stamp,
    /// Frame the primitives are in (the robot's base link).
    pub frame_id: String,
    /// Unique per entity: a later one with the same id replaces it.
    pub id: String,
    /// How long it shows (zero: until replaced).
    pub lifetime: Stamp,
    /// Whether it moves with its frame.
    pub frame_locked: bool,
    /// Key/value pairs (kind, shape, …).
    pub metadata: Vec<KeyValuePair>,
    /// Arrows (none).
    pub arrows: Vec<()>,
    /// Boxes.
    pub cubes: Vec<SizedPrimitive>,
    /// Spheres.
    pub spheres: Vec<SizedPrimitive>,
    /// Cylinders.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangles (none).
    pub triangles: Vec<()>,
    /// Labels.
    pub texts: Vec<TextPrimitive>,
    /// Models (none).
    pub models: Vec<()>,
}

/// `/scene`: a `foxglove.SceneUpdate` (no deletions: each entity is replaced by id).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    /// Deletions (none).
    pub deletions: Vec<()>,
    /// The entities.
    pub entities: Vec<SceneEntity>,
}

/// `/log`: a `foxglove.Log` (markers: a demo condition starting, …).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogMessage<'a> {
    /// When.
    pub timestamp: Stamp,
    /// `foxglove.LogLevel`: 2 INFO, 3 WARNING, 4 ERROR.
    pub level: u8,
    /// The text.
    pub message: &'a str,
    /// Who logged it.
    pub name: &'a str,
    /// Source file (empty).
    pub file: &'a str,
    /// Source line (0).
    pub line: u32,
}

/// The JSON schema generated for `T` (draft 07, subschemas inlined).
pub fn schema_for<T: JsonSchema>() -> String {
    let generator = SchemaSettings::draft07()
        .with(|s| s.inline_subschemas = true)
        .into_generator();
    generator.into_root_schema_for::<T>().to_value().to_string()
}
