//! The arm simulated as a rapier3d multibody built from the URDF.

use rapier3d::glamx::{DMat3, DPose3, DQuat, DVec3};
use rapier3d::prelude::{
    ColliderBuilder, ColliderHandle, GenericJointBuilder, JointAxesMask, JointAxis, MassProperties,
    MotorModel, MultibodyJointHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};
use selfmotion_kinematics::{
    Chain, CollisionGeometry, JointKind, JointVector, LinkFrames, MAX_DOF, joint_vector,
};

use super::{Backend, BackendError, check_command};
use crate::config::SimulationConfig;
use crate::core::MeasuredState;
use crate::core::clearance::obstacle_geometry;
use crate::core::config::ObstacleConfig;

/// Motor targets stay this far inside the position limits (radians), so the motors never press a
/// joint into its (slightly soft) limit constraint and no joint is ever driven past a limit
/// (tracking errors are a fraction of a milliradian).
pub const LIMIT_MARGIN: f64 = 2e-3;

/// Which body a collider belongs to (stored in `user_data`): a link index, the ground, or
/// `OBSTACLE + k` for obstacle k.
const GROUND: u128 = u128::MAX;
const OBSTACLE: u128 = 1 << 32;

/// A contact impulse above this (N·s, per step) counts as touching.
pub const CONTACT_IMPULSE: f64 = 1e-9;

/// The simulated arm. The URDF is the single source of truth: the same file gives the
/// kinematics, the link masses and inertias, the joint limits and the collision geometry.
pub struct RapierBackend {
    world: PhysicsWorld,
    joints: Vec<MultibodyJointHandle>,
    stiffness: Vec<f64>,
    damping: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    dof: usize,
    dt: f64,
    substeps: usize,
    velocity_limits: Vec<f64>,
    braking: f64,
    command: JointVector,
    target: JointVector,
    previous_target: JointVector,
    state: MeasuredState,
    contact: Option<(u128, u128)>,
    link_names: Vec<String>,
    obstacle_names: Vec<String>,
    /// Per link (0 = base): the body it is part of and its pose in that body's frame (massless,
    /// geometry-less links on fixed joints, such as a flange frame, are not simulated bodies).
    link_bodies: Vec<(RigidBodyHandle, nalgebra::IsometryMatrix3<f64>)>,
}

impl std::fmt::Debug for RapierBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierBackend")
            .field("dof", &self.dof)
            .field("dt", &self.dt)
            .field("state", &self.state)
            .finish()
    }
}

fn vec3(v: [f64; 3]) -> DVec3 {
    DVec3::new(v[0], v[1], v[2])
}

fn quat_rpy(rpy: [f64; 3]) -> DQuat {
    let r = nalgebra::UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    DQuat::from_xyzw(r.i, r.j, r.k, r.w)
}

fn pose_of(iso: &nalgebra::IsometryMatrix3<f64>) -> DPose3 {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&iso.rotation);
    DPose3::from_parts(
        vec3(iso.translation.vector.into()),
        DQuat::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

impl RapierBackend {
    /// Builds the simulation of `chain` (its URDF) at joint positions `q0`, advancing `dt`
    /// seconds per period, with the floor of `config` and no other obstacle.
    pub fn new(
        chain: &Chain,
        q0: &[f64],
        dt: f64,
        config: &SimulationConfig,
    ) -> Result<Self, BackendError> {
        Self::with_obstacles(chain, q0, dt, config, &[])
    }

    /// Builds the simulation with the static `obstacles` (the `[[obstacles]]` of the server
    /// configuration) as fixed colliders the arm collides with.
    pub fn with_obstacles(
        chain: &Chain,
        q0: &[f64],
        dt: f64,
        config: &SimulationConfig,
        obstacles: &[ObstacleConfig],
    ) -> Result<Self, BackendError> {
        let dof = chain.dof();
        if q0.len() != dof || q0.iter().any(|v| !v.is_finite()) {
            return Err(BackendError::Model(format!("q0 needs {dof} finite values")));
        }
        if !(dt.is_finite() && dt > 0.0 && config.substeps >= 1 && config.gravity.is_finite()) {
            return Err(BackendError::Model(
                "dt must be positive, substeps ≥ 1, gravity finite".into(),
            ));
        }
        if !(config.braking.is_finite() && config.braking > 0.0) {
            return Err(BackendError::Model(
                "braking must be finite and positive".into(),
            ));
        }
        let per_joint = |v: &[f64],
                         default: &dyn Fn(usize) -> f64,
                         what: &str|
         -> Result<Vec<f64>, BackendError> {
            if v.is_empty() {
                return Ok((0..dof).map(default).collect());
            }
            if v.len() != dof || v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(BackendError::Model(format!(
                    "{what} needs {dof} finite non-negative values"
                )));
            }
            Ok(v.to_vec())
        };
        let stiffness = per_joint(
            &config.stiffness,
            &|i| 600.0 * chain.effort_limits()[i].max(10.0),
            "stiffness",
        )?;
        let damping = per_joint(&config.damping, &|i| 0.01 * stiffness[i], "damping")?;

        let robot = urdf_rs::read_from_string(chain.urdf())
            .map_err(|e| BackendError::Model(e.to_string()))?;
        let link = |name: &str| robot.links.iter().find(|l| l.name == name);

        let mut world = PhysicsWorld::new();
        world.gravity = DVec3::new(0.0, 0.0, -config.gravity);
        world.integration_parameters.dt = dt / config.substeps as f64;
        world.integration_parameters.num_solver_iterations = config.solver_iterations;

        let mut frames = LinkFrames::new(chain);
        chain
            .link_frames(&vec![0.0; dof], &mut frames)
            .map_err(|e| BackendError::Model(e.to_string()))?;

        let base = world
            .bodies
            .insert(RigidBodyBuilder::fixed().can_sleep(false).build());
        if config.colliders {
            add_colliders(&mut world, chain, chain.base_link(), 0, base)?;
        }
        let mut parent = base;
        let mut parent_offset = nalgebra::IsometryMatrix3::identity();
        let mut joints = Vec::with_capacity(dof);
        let mut link_names = vec![chain.base_link().to_owned()];
        let mut link_bodies = vec![(base, parent_offset)];
        for (i, name) in chain.link_names().enumerate() {
            let origin = chain.segment_origin(i).expect("segment exists");
            let is_virtual = chain.segment_axis(i).is_none()
                && link(name)
                    .is_none_or(|l| l.inertial.mass.value <= 0.0 && l.collision.is_empty());
            if is_virtual {
                parent_offset *= origin;
                link_names.push(name.to_owned());
                link_bodies.push((parent, parent_offset));
                continue;
            }
            let mut builder = RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .pose(pose_of(&frames.as_slice()[i]));
            if let Some(l) = link(name) {
                let inertial = &l.inertial;
                if inertial.mass.value > 0.0 {
                    let r = quat_rpy(inertial.origin.rpy.0);
                    let m = &inertial.inertia;
                    let local = DMat3::from_cols_array(&[
                        m.ixx, m.ixy, m.ixz, m.ixy, m.iyy, m.iyz, m.ixz, m.iyz, m.izz,
                    ]);
                    let rm = DMat3::from_quat(r);
                    let inertia = rm * local * rm.transpose();
                    builder =
                        builder.additional_mass_properties(MassProperties::with_inertia_matrix(
                            vec3(inertial.origin.xyz.0),
                            inertial.mass.value,
                            inertia,
                        ));
                } else {
                    // A massless link (a flange frame) still needs a tiny mass to be simulated.
                    builder = builder.additional_mass_properties(MassProperties::new(
                        DVec3::ZERO,
                        1e-3,
                        DVec3::splat(1e-6),
                    ));
                }
            }
            let body = world.bodies.insert(builder.build());
            if config.colliders {
                add_colliders(&mut world, chain, name, link_names.len(), body)?;
            }
            link_names.push(name.to_owned());
            link_bodies.push((body, nalgebra::IsometryMatrix3::identity()));
            let origin = parent_offset * origin;
            let joint = match (chain.segment_axis(i), chain.segment_joint_index(i)) {
                (Some(axis), Some(j)) => {
                    // Joint frames whose x axis is the rotation axis: frame2 in the child, frame1 = origin · frame2.
                    let ra = DQuat::from_rotation_arc(DVec3::X, vec3(axis.into()));
                    let frame2 = DPose3::from_parts(DVec3::ZERO, ra);
                    let frame1 = pose_of(&origin) * frame2;
                    let mut b = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                        .local_frame1(frame1)
                        .local_frame2(frame2)
                        .contacts_enabled(false)
                        .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                        .set_motor(JointAxis::AngX, q0[j], 0.0, stiffness[j], damping[j]);
                    let limits = chain.joints()[j].limits;
                    if chain.joints()[j].kind == JointKind::Revolute {
                        b = b.limits(JointAxis::AngX, [limits.lower, limits.upper]);
                    }
                    if limits.effort > 0.0 {
                        b = b.motor_max_force(JointAxis::AngX, limits.effort);
                    }
                    b.build()
                }
                _ => GenericJointBuilder::new(JointAxesMask::LOCKED_FIXED_AXES)
                    .local_frame1(pose_of(&origin))
                    .local_frame2(DPose3::IDENTITY)
                    .contacts_enabled(false)
                    .build(),
            };
            let handle = world
                .multibody_joints
                .insert(parent, body, joint, true)
                .ok_or_else(|| {
                    BackendError::Model(format!("rapier refused the joint of `{name}`"))
                })?;
            if chain.segment_joint_index(i).is_some() {
                joints.push(handle);
            }
            parent = body;
            parent_offset = nalgebra::IsometryMatrix3::identity();
        }
        if config.ground {
            world.colliders.insert(
                ColliderBuilder::cuboid(5.0, 5.0, 0.05)
                    .translation(DVec3::new(0.0, 0.0, -0.05))
                    .user_data(GROUND)
                    .build(),
            );
        }
        for (k, o) in obstacles.iter().enumerate() {
            let (builder, pose) = collider(&obstacle_geometry(o), &o.pose())
                .ok_or_else(|| BackendError::Model(format!("obstacle `{}`", o.name)))?;
            world.colliders.insert(
                builder
                    .position(pose)
                    .user_data(OBSTACLE + k as u128)
                    .build(),
            );
        }
        // Start at q0: displace the generalized coordinates and place the bodies.
        let (multibody, _) = world.multibody_joints.get_mut(joints[0]).expect("inserted");
        let mut displacement = vec![0.0; multibody.ndofs()];
        let mut k = 0;
        for link in multibody.links() {
            let n = link.joint().ndofs();
            if n == 1 {
                displacement[link.assembly_id()] = q0[k];
                k += 1;
            }
        }
        multibody.apply_displacements(&displacement);
        multibody.forward_kinematics(&world.bodies, false);
        multibody.update_rigid_bodies(&mut world.bodies, true);

        let target = joint_vector(q0);
        let mut backend = RapierBackend {
            world,
            joints,
            stiffness,
            damping,
            lower: chain.lower().to_vec(),
            upper: chain.upper().to_vec(),
            dof,
            dt,
            substeps: config.substeps,
            velocity_limits: chain.velocity_limits().to_vec(),
            braking: config.braking,
            command: target,
            target,
            previous_target: target,
            state: MeasuredState::at_rest(q0),
            contact: None,
            link_names,
            obstacle_names: obstacles.iter().map(|o| o.name.clone()).collect(),
            link_bodies,
        };
        backend.read_state();
        Ok(backend)
    }

    /// The two bodies in contact (link names, obstacle names or `"ground"`), when the last step
    /// found one.
    pub fn contact(&self) -> Option<(&str, &str)> {
        let name = |id: u128| {
            if id == GROUND {
                "ground"
            } else if id >= OBSTACLE {
                self.obstacle_names[(id - OBSTACLE) as usize].as_str()
            } else {
                self.link_names[id as usize].as_str()
            }
        };
        self.contact.map(|(a, b)| (name(a), name(b)))
    }

    /// The simulated pose of link `i` of [`Chain::link_names`] (0 = the base), base frame.
    pub fn link_pose(&self, i: usize) -> Option<nalgebra::IsometryMatrix3<f64>> {
        let (handle, offset) = self.link_bodies.get(i)?;
        let p = self.world.bodies.get(*handle)?.position();
        let t = p.translation;
        let r = p.rotation;
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            r.w, r.x, r.y, r.z,
        ));
        let body = nalgebra::IsometryMatrix3::from_parts(
            nalgebra::Translation3::new(t.x, t.y, t.z),
            q.to_rotation_matrix(),
        );
        Some(body * offset)
    }

    fn read_state(&mut self) {
        for (k, handle) in self.joints.iter().enumerate() {
            if let Some((mb, id)) = self.world.multibody_joints.get(*handle) {
                if let Some(link) = mb.link(id) {
                    self.state.q[k] = link.joint().coords()[3];
                    self.state.qd[k] = mb.joint_velocity(link)[0];
                }
            }
        }
        self.contact = None;
        for pair in self.world.narrow_phase.contact_pairs() {
            // Rapier keeps speculative contacts within its prediction distance (2 cm), and may
            // recycle a pressed pair's contact data: only shapes that push on each other (the
            // solver applied an impulse) count as touching.
            let touching =
                pair.has_any_active_contact() && pair.total_impulse_magnitude() > CONTACT_IMPULSE;
            if !touching {
                continue;
            }
            let owner =
                |h: ColliderHandle| self.world.colliders.get(h).map_or(GROUND, |c| c.user_data);
            let (a, b) = (owner(pair.collider1), owner(pair.collider2));
            let fixed = |id: u128| id == GROUND || id >= OBSTACLE;
            let base_on_fixed = (a == 0 && fixed(b)) || (fixed(a) && b == 0);
            let adjacent = !fixed(a) && !fixed(b) && a.abs_diff(b) <= 1;
            if !base_on_fixed && !adjacent {
                self.contact = Some((a.min(b), a.max(b)));
                break;
            }
        }
        self.state.collision = self.contact.is_some();
    }
}

/// A collider builder for a collision primitive, and its pose in the frame `origin` names
/// (URDF cylinders run along z, rapier's along y).
fn collider(
    geometry: &CollisionGeometry,
    origin: &nalgebra::IsometryMatrix3<f64>,
) -> Option<(ColliderBuilder, DPose3)> {
    let origin = pose_of(origin);
    let z_up = DPose3::from_parts(
        DVec3::ZERO,
        DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
    );
    Some(match *geometry {
        CollisionGeometry::Box { half_extents: h } => {
            (ColliderBuilder::cuboid(h[0], h[1], h[2]), origin)
        }
        CollisionGeometry::Cylinder { radius, length } => (
            ColliderBuilder::cylinder(length / 2.0, radius),
            origin * z_up,
        ),
        CollisionGeometry::Capsule { radius, length } => {
            (ColliderBuilder::capsule_z(length / 2.0, radius), origin)
        }
        CollisionGeometry::Sphere { radius } => (ColliderBuilder::ball(radius), origin),
        _ => return None,
    })
}

/// Colliders of link `index` (numbered as [`CollisionShape::link`]) from the chain's collision
/// elements (density 0: the mass comes from `<inertial>`).
///
/// [`CollisionShape::link`]: selfmotion_kinematics::CollisionShape::link
fn add_colliders(
    world: &mut PhysicsWorld,
    chain: &Chain,
    name: &str,
    index: usize,
    body: RigidBodyHandle,
) -> Result<(), BackendError> {
    for c in chain.collision_shapes().iter().filter(|c| c.link == index) {
        let Some((builder, pose)) = collider(&c.geometry, &c.origin) else {
            return Err(BackendError::Model(format!(
                "link `{name}`: collision geometry {:?} is not supported (use primitives)",
                c.geometry
            )));
        };
        world.colliders.insert_with_parent(
            builder
                .density(0.0)
                .position(pose)
                .user_data(index as u128)
                .build(),
            body,
            &mut world.bodies,
        );
    }
    Ok(())
}

impl Backend for RapierBackend {
    fn dof(&self) -> usize {
        self.dof
    }

    fn state(&self) -> MeasuredState {
        self.state
    }

    fn command(&mut self, q: &JointVector) -> Result<(), BackendError> {
        check_command(q, self.dof)?;
        for i in 0..self.dof {
            self.command[i] =
                q[i].clamp(self.lower[i] + LIMIT_MARGIN, self.upper[i] - LIMIT_MARGIN);
        }
        Ok(())
    }

    /// Steps the physics by one simulation period (the period it was built with), whatever
    /// `dt`: the cycle's `dt` never exceeds the nominal period.
    fn advance(&mut self, _dt: f64) -> Result<MeasuredState, BackendError> {
        // Like a real robot's position interface, the motor target moves towards the command at
        // no more than the joint's velocity limit, braking at `braking` so it arrives without
        // overshoot (a jump in the command is not a jump of the arm); its rate is the motors'
        // velocity feed-forward.
        let mut velocity = [0.0; MAX_DOF];
        for (i, v) in velocity.iter_mut().enumerate().take(self.dof) {
            let error = self.command[i] - self.target[i];
            let speed = self.velocity_limits[i].min((2.0 * self.braking * error.abs()).sqrt());
            let max = speed * self.dt;
            self.target[i] += error.clamp(-max, max);
            *v = (self.target[i] - self.previous_target[i]) / self.dt;
        }
        self.previous_target = self.target;
        for (k, handle) in self.joints.iter().enumerate() {
            if let Some((mb, id)) = self.world.multibody_joints.get_mut(*handle) {
                if let Some(link) = mb.link_mut(id) {
                    link.joint.data.set_motor(
                        JointAxis::AngX,
                        self.target[k],
                        velocity[k],
                        self.stiffness[k],
                        self.damping[k],
                    );
                }
            }
        }
        for _ in 0..self.substeps {
            self.world.step();
        }
        self.state.t += self.dt;
        self.read_state();
        Ok(self.state)
    }
}
