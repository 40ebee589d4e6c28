//! Records to channel messages: what the MCAP writer and the live view both send, encoded once
//! here so a file and a live viewer show the same thing.

use nalgebra::{IsometryMatrix3, UnitQuaternion};
use serde::Serialize;

use selfmotion_kinematics::{Chain, LinkFrames};

use super::messages::{
    Color, CylinderPrimitive, FeedbackRecord, FrameTransform, FrameTransforms, Header, InputRecord,
    JointState, KeyValuePair, LinePrimitive, LogMessage, Pose, Quaternion, RobotDescription,
    SceneEntity, SceneUpdate, SizedPrimitive, Stamp, StateRecord, TextPrimitive, Vector3,
};
use crate::core::config::{ObstacleConfig, ObstacleShape};
use crate::study::scenario::Scenario;
use crate::wire::{FeedbackMsg, OperatorInputMsg, RobotStateMsg};

/// One record the loop hands to the writer.
// Fixed-size, unboxed on purpose: the real-time loop must not allocate to record.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
pub enum Record {
    /// An operator input, with the server time it was received.
    Input {
        /// Server time, s.
        t: f64,
        /// The message.
        msg: OperatorInputMsg,
    },
    /// A robot state (also drives `/tf`).
    State(RobotStateMsg),
    /// Operator feedback.
    Feedback(FeedbackMsg),
}

/// A channel of a recording; its index in [`channel_schemas`](super::channel_schemas).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Channel {
    /// `/input`.
    Input = 0,
    /// `/state`.
    State = 1,
    /// `/feedback`.
    Feedback = 2,
    /// `/tf`.
    Tf = 3,
    /// `/robot_description`.
    RobotDescription = 4,
    /// `/joint_states`.
    JointStates = 5,
    /// `/joint_commands`.
    JointCommands = 6,
    /// `/scene`.
    Scene = 7,
    /// `/log`.
    Log = 8,
}

/// Number of channels.
pub const CHANNELS: usize = 9;

/// What a recording draws besides the arm (`/scene`): the obstacles, a scenario's path with its
/// start and finish spheres, the floor.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// Static obstacles, base frame.
    pub obstacles: Vec<ObstacleConfig>,
    /// The path of a trajectory-following scenario.
    pub path: Option<ScenePath>,
    /// Height of the floor plane in the base frame, m (none: no floor).
    pub floor_height: Option<f64>,
}

/// A scenario's straight flange path.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenePath {
    /// The scenario's name.
    pub name: String,
    /// Centre of the start sphere (the flange at the start configuration), m, base frame.
    pub start: [f64; 3],
    /// Centre of the finish sphere, m, base frame.
    pub end: [f64; 3],
    /// Radius of both spheres, m.
    pub sphere_radius: f64,
}

impl Scene {
    /// The obstacles of `obstacles` and, when `floor` is set, a floor at that height.
    pub fn new(obstacles: &[ObstacleConfig], floor: Option<f64>) -> Self {
        Scene {
            obstacles: obstacles.to_vec(),
            path: None,
            floor_height: floor,
        }
    }

    /// Adds a scenario: its path and spheres, and its obstacles.
    pub fn with_scenario(mut self, scenario: &Scenario, chain: &Chain) -> Self {
        if let Ok((start, end)) = scenario.path(chain) {
            self.path = Some(ScenePath {
                name: scenario.name.clone(),
                start: start.into(),
                end: end.into(),
                sphere_radius: scenario.sphere_radius,
            });
        }
        self.obstacles.extend(scenario.obstacles.iter().cloned());
        self
    }
}

/// Turns records into JSON messages, per channel, with their log times.
#[derive(Debug)]
pub(crate) struct Encoder {
    /// Wall clock at `t = 0`, ns since the Unix epoch.
    start_unix_ns: u64,
    chain: Chain,
    frames: LinkFrames,
    /// The URDF names of the movable joints, base to tip.
    joint_names: Vec<String>,
    /// The link names, base to tip (children of the `/tf` transforms).
    link_names: Vec<String>,
    tf_every: u64,
    states: u64,
    buf: Vec<u8>,
}

fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// Serialises `value` into `buf` and hands it to `out` as `channel`'s message at `log_time`.
fn emit<T: Serialize, E>(
    buf: &mut Vec<u8>,
    channel: Channel,
    log_time: u64,
    value: &T,
    out: &mut impl FnMut(Channel, u64, &[u8]) -> Result<(), E>,
) -> Result<(), E> {
    buf.clear();
    // Serialising these plain structs into a Vec cannot fail.
    let _ = serde_json::to_writer(&mut *buf, value);
    out(channel, log_time, buf)
}

const GREEN: Color = Color::rgba(0.1, 0.75, 0.2, 0.45);
const RED: Color = Color::rgba(0.85, 0.1, 0.1, 0.45);
const PATH: Color = Color::rgba(1.0, 0.8, 0.1, 1.0);
const OBSTACLE: Color = Color::rgba(0.55, 0.45, 0.35, 0.7);
const FLOOR: Color = Color::rgba(0.5, 0.5, 0.5, 0.25);
const LABEL: Color = Color::rgba(1.0, 1.0, 1.0, 1.0);

impl Encoder {
    pub(crate) fn new(chain: &Chain, start_unix_ns: u64, tf_every: u64) -> Self {
        Encoder {
            start_unix_ns,
            frames: LinkFrames::new(chain),
            chain: chain.clone(),
            joint_names: chain.joints().iter().map(|j| j.name.clone()).collect(),
            link_names: chain.link_names().map(str::to_owned).collect(),
            tf_every: tf_every.max(1),
            states: 0,
            buf: Vec::with_capacity(4096),
        }
    }

    /// Log time of session time `t`: the start on the wall clock plus `t`, ns.
    pub(crate) fn log_time(&self, t: f64) -> u64 {
        self.start_unix_ns + nanos(t)
    }

    /// The `{sec, nsec}` stamp of session time `t`: its log time, split exactly.
    fn stamp(&self, t: f64) -> Stamp {
        Stamp::from_nanos(self.log_time(t))
    }

    /// The messages of one record: an input; or a state with its joint states and (every
    /// `tf_every`-th) its transforms; or a feedback.
    pub(crate) fn record<E>(
        &mut self,
        record: &Record,
        out: &mut impl FnMut(Channel, u64, &[u8]) -> Result<(), E>,
    ) -> Result<(), E> {
        match record {
            Record::Input { t, msg } => {
                let v = InputRecord {
                    msg: *msg,
                    received: *t,
                };
                let log_time = self.log_time(*t);
                emit(&mut self.buf, Channel::Input, log_time, &v, out)
            }
            Record::State(s) => {
                let log_time = self.log_time(s.t);
                emit(
                    &mut self.buf,
                    Channel::State,
                    log_time,
                    &StateRecord::new(*s),
                    out,
                )?;
                self.joint_states(s, out)?;
                if self.states % self.tf_every == 0 {
                    self.transforms(s, out)?;
                }
                self.states += 1;
                Ok(())
            }
            Record::Feedback(f) => {
                let log_time = self.log_time(f.t);
                emit(
                    &mut self.buf,
                    Channel::Feedback,
                    log_time,
                    &FeedbackRecord { msg: *f },
                    out,
                )
            }
        }
    }

    /// `/robot_description` at session time `t`.
    pub(crate) fn description<E>(
        &mut self,
        t: f64,
        out: &mut impl FnMut(Channel, u64, &[u8]) -> Result<(), E>,
    ) -> Result<(), E> {
        let log_time = self.log_time(t);
        let v = RobotDescription {
            data: self.chain.urdf(),
        };
        emit(&mut self.buf, Channel::RobotDescription, log_time, &v, out)
    }

    /// `/log`: a `foxglove.Log` at session time `t` (`level` 2 INFO, 3 WARNING, 4 ERROR).
    pub(crate) fn log<E>(
        &mut self,
        t: f64,
        level: u8,
        message: &str,
        out: &mut impl FnMut(Channel, u64, &[u8]) -> Result<(), E>,
    ) -> Result<(), E> {
        let v = LogMessage {
            timestamp: self.stamp(t),
            level,
            message,
            name: "selfmotion",
            file: "",
            line: 0,
        };
        let log_time = self.log_time(t);
        emit(&mut self.buf, Channel::Log, log_time, &v, out)
    }

    /// `/scene`: a `foxglove.SceneUpdate` of `scene` at session time `t`, in the base frame.
    pub(crate) fn scene<E>(
        &mut self,
        t: f64,
        scene: &Scene,
        out: &mut impl FnMut(Channel, u64, &[u8]) -> Result<(), E>,
    ) -> Result<(), E> {
        let v = scene_update(scene, self.stamp(t), self.chain.base_link());
        let log_time = self.log_time(t);
        emit(&mut self.buf, Channel::Scene, log_time, &v, out)
    }

    /// `sensor_msgs/JointState`-shaped messages of a state: the measured joints (position,
    /// velocity, and effort when the backend measures torques — an all-zero torque means it does
    /// not, and the effort is left empty as ROS does) and the commanded positions; exactly `dof`
    /// entries, named as in the URDF.
    fn joint_states<E>(
        &mut self,
        s: &RobotStateMsg,
        out: &mut impl FnMut(Channel, u64, &[u8]) -> Result<(), E>,
    ) -> Result<(), E> {
        let n = (s.dof as usize).min(self.joint_names.len()).min(s.q.len());
        let names = &self.joint_names;
        let log_time = self.log_time(s.t);
        let header = Header {
            stamp: self.stamp(s.t),
            frame_id: "",
        };
        let measured_effort = s.torque[..n].iter().any(|&t| t != 0.0);
        let measured = JointState {
            header,
            name: &names[..n],
            position: &s.q[..n],
            velocity: &s.qd[..n],
            effort: if measured_effort { &s.torque[..n] } else { &[] },
        };
        let commanded = JointState {
            header,
            name: &names[..n],
            position: &s.q_cmd[..n],
            velocity: &[],
            effort: &[],
        };
        emit(
            &mut self.buf,
            Channel::JointStates,
            log_time,
            &measured,
            out,
        )?;
        emit(
            &mut self.buf,
            Channel::JointCommands,
            log_time,
            &commanded,
            out,
        )
    }

    /// `foxglove.FrameTransforms`: parent → child for every link, from FK of the measured joints.
    fn transforms<E>(
        &mut self,
        s: &RobotStateMsg,
        out: &mut impl FnMut(Channel, u64, &[u8]) -> Result<(), E>,
    ) -> Result<(), E> {
        let n = self.chain.dof();
        let stamp = self.stamp(s.t);
        let log_time = self.log_time(s.t);
        let ok = self.chain.link_frames(&s.q[..n], &mut self.frames).is_ok();
        let mut transforms = Vec::with_capacity(self.link_names.len());
        if ok {
            let mut parent_name = self.chain.base_link();
            let mut parent = IsometryMatrix3::identity();
            for (frame, name) in self.frames.as_slice().iter().zip(&self.link_names) {
                let local = parent.inverse() * frame;
                transforms.push(FrameTransform {
                    timestamp: stamp,
                    parent_frame_id: parent_name,
                    child_frame_id: name,
                    translation: Vector3::from(<[f64; 3]>::from(local.translation.vector)),
                    rotation: Quaternion::from(&UnitQuaternion::from_rotation_matrix(
                        &local.rotation,
                    )),
                });
                parent = *frame;
                parent_name = name;
            }
        }
        let v = FrameTransforms { transforms };
        emit(&mut self.buf, Channel::Tf, log_time, &v, out)
    }
}

fn pose(position: [f64; 3], orientation: Quaternion) -> Pose {
    Pose {
        position: position.into(),
        orientation,
    }
}

fn entity(stamp: Stamp, frame: &str, id: String, metadata: Vec<(&str, String)>) -> SceneEntity {
    SceneEntity {
        timestamp: stamp,
        frame_id: frame.to_owned(),
        id,
        lifetime: Stamp { sec: 0, nsec: 0 },
        frame_locked: true,
        metadata: metadata
            .into_iter()
            .map(|(key, value)| KeyValuePair {
                key: key.to_owned(),
                value,
            })
            .collect(),
        arrows: vec![],
        cubes: vec![],
        spheres: vec![],
        cylinders: vec![],
        lines: vec![],
        triangles: vec![],
        texts: vec![],
        models: vec![],
    }
}

fn label(position: [f64; 3], text: &str) -> TextPrimitive {
    TextPrimitive {
        pose: pose(position, Quaternion::IDENTITY),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: LABEL,
        text: text.to_owned(),
    }
}

/// The entities of a scene: `path` (the line and its two spheres), one `obstacle/<name>` per
/// obstacle (boxes as cubes, spheres, cylinders; capsules as a cylinder and two spheres) and
/// `floor` (a thin 4 × 4 m slab).
pub(crate) fn scene_update(scene: &Scene, stamp: Stamp, frame: &str) -> SceneUpdate {
    let mut entities = Vec::new();
    if let Some(p) = &scene.path {
        let mut e = entity(
            stamp,
            frame,
            "path".into(),
            vec![("kind", "path".into()), ("scenario", p.name.clone())],
        );
        e.lines.push(LinePrimitive {
            kind: 0,
            pose: pose([0.0; 3], Quaternion::IDENTITY),
            thickness: 0.004,
            scale_invariant: false,
            points: vec![p.start.into(), p.end.into()],
            color: PATH,
            colors: vec![],
            indices: vec![],
        });
        let d = 2.0 * p.sphere_radius;
        for (centre, color, text) in [(p.start, GREEN, "start"), (p.end, RED, "finish")] {
            e.spheres.push(SizedPrimitive {
                pose: pose(centre, Quaternion::IDENTITY),
                size: [d; 3].into(),
                color,
            });
            e.texts.push(label(
                [centre[0], centre[1], centre[2] + p.sphere_radius + 0.03],
                text,
            ));
        }
        entities.push(e);
    }
    for o in &scene.obstacles {
        let mut e = entity(
            stamp,
            frame,
            format!("obstacle/{}", o.name),
            vec![
                ("kind", "obstacle".into()),
                ("shape", o.shape.as_str().into()),
            ],
        );
        let frame_pose = o.pose();
        let orientation =
            Quaternion::from(&UnitQuaternion::from_rotation_matrix(&frame_pose.rotation));
        let at = pose(o.position, orientation);
        let d = 2.0 * o.radius;
        match o.shape {
            ObstacleShape::Box => e.cubes.push(SizedPrimitive {
                pose: at,
                size: o.size.into(),
                color: OBSTACLE,
            }),
            ObstacleShape::Sphere => e.spheres.push(SizedPrimitive {
                pose: at,
                size: [d; 3].into(),
                color: OBSTACLE,
            }),
            ObstacleShape::Cylinder | ObstacleShape::Capsule => {
                e.cylinders.push(CylinderPrimitive {
                    pose: at,
                    size: [d, d, o.length].into(),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: OBSTACLE,
                });
                if o.shape == ObstacleShape::Capsule {
                    for sign in [-1.0, 1.0] {
                        let end =
                            frame_pose * nalgebra::Point3::new(0.0, 0.0, sign * 0.5 * o.length);
                        e.spheres.push(SizedPrimitive {
                            pose: pose(end.coords.into(), orientation),
                            size: [d; 3].into(),
                            color: OBSTACLE,
                        });
                    }
                }
            }
        }
        let top = o.position[2] + 0.5 * o.size[2].max(d).max(o.length) + 0.03;
        e.texts
            .push(label([o.position[0], o.position[1], top], &o.name));
        entities.push(e);
    }
    if let Some(h) = scene.floor_height {
        let mut e = entity(stamp, frame, "floor".into(), vec![("kind", "floor".into())]);
        e.cubes.push(SizedPrimitive {
            pose: pose([0.0, 0.0, h - 0.005], Quaternion::IDENTITY),
            size: [4.0, 4.0, 0.01].into(),
            color: FLOOR,
        });
        entities.push(e);
    }
    SceneUpdate {
        deletions: vec![],
        entities,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stamp() -> Stamp {
        Stamp { sec: 1, nsec: 2 }
    }

    #[test]
    fn a_scenario_is_drawn_as_its_line_and_two_labelled_spheres() {
        let chain = Chain::iiwa7();
        let scene = Scene::default().with_scenario(&Scenario::thesis(), &chain);
        let update = scene_update(&scene, stamp(), "link_0");
        assert_eq!(update.entities.len(), 1);
        let path = &update.entities[0];
        assert_eq!(path.id, "path");
        assert_eq!(path.frame_id, "link_0");
        let (start, end) = Scenario::thesis().path(&chain).unwrap();
        let (start, end): ([f64; 3], [f64; 3]) = (start.into(), end.into());
        assert_eq!(path.lines[0].points, vec![start.into(), end.into()]);
        assert_eq!(path.spheres.len(), 2);
        let d = 2.0 * Scenario::thesis().sphere_radius;
        assert_eq!(path.spheres[1].size, [d; 3].into());
        assert_eq!(path.spheres[1].pose.position, end.into());
        assert_eq!(path.texts[0].text, "start");
    }

    #[test]
    fn obstacles_keep_their_pose_and_a_capsule_gets_its_end_caps() {
        let mut capsule = ObstacleConfig::cuboid("post", [0.0; 3], [0.5, 0.2, 0.3]);
        capsule.shape = ObstacleShape::Capsule;
        capsule.size = [0.0; 3];
        capsule.radius = 0.05;
        capsule.length = 0.4;
        capsule.rpy_deg = [90.0, 0.0, 0.0];
        let table = ObstacleConfig::cuboid("table", [0.8, 1.2, 0.04], [0.7, 0.0, 0.2]);
        let scene = Scene::new(&[table, capsule], Some(-0.1));
        let update = scene_update(&scene, stamp(), "link_0");
        let ids: Vec<&str> = update.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["obstacle/table", "obstacle/post", "floor"]);
        let table = &update.entities[0];
        assert_eq!(table.cubes[0].size, [0.8, 1.2, 0.04].into());
        assert_eq!(table.cubes[0].pose.orientation, Quaternion::IDENTITY);
        let post = &update.entities[1];
        assert_eq!(post.cylinders[0].size, [0.1, 0.1, 0.4].into());
        // Rolled 90° about x: the axis (z) now points along −y, so the caps are 0.2 m either side.
        let caps: Vec<[f64; 3]> = post
            .spheres
            .iter()
            .map(|s| [s.pose.position.x, s.pose.position.y, s.pose.position.z])
            .collect();
        for (cap, y) in caps.iter().zip([0.4, 0.0]) {
            assert!(
                (cap[0] - 0.5).abs() < 1e-12 && (cap[1] - y).abs() < 1e-12,
                "{cap:?}"
            );
            assert!((cap[2] - 0.3).abs() < 1e-12);
        }
        assert!((update.entities[2].cubes[0].pose.position.z + 0.105).abs() < 1e-12);
    }

    #[test]
    fn stamps_split_nanoseconds_exactly() {
        let s = Stamp::from_nanos(1_797_000_000_123_456_789);
        assert_eq!((s.sec, s.nsec), (1_797_000_000, 123_456_789));
    }
}
