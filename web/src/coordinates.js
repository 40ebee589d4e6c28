// Frames: the robot's world frame is z-up (x forward from the robot base towards the default
// operator position's opposite, y left), three.js and WebXR are y-up. One fixed rotation R maps
// XR/three coordinates to robot coordinates:
//
//   robot x = −xr z     (the operator, looking along −z in XR, looks along the robot's +x)
//   robot y = −xr x
//   robot z =  xr y     (up is up)
//
// Recentering adds a yaw ψ about the vertical and an offset o, so the operator can stand where
// they like relative to the arm:  p_robot = Rz(ψ) · R · p_xr + o.
//
// Hand orientations: the hand frame of the protocol has x forward (pointing) and z up; a WebXR
// grip space points along −z with y up. With the same R, the hand frame is the grip frame
// conjugated by R:  q_hand_robot = q_R · q_grip · q_R⁻¹, so a controller held level and pointing
// forward (−z in XR) is the identity in the robot frame.
import * as THREE from 'three';

/** Rotation taking XR (y-up) vectors to robot (z-up) vectors. */
export const XR_TO_ROBOT = new THREE.Quaternion().setFromRotationMatrix(
  new THREE.Matrix4().set(
    0, 0, -1, 0,
    -1, 0, 0, 0,
    0, 1, 0, 0,
    0, 0, 0, 1,
  ),
);
/** Its inverse: robot (z-up) to three.js scene (y-up). */
export const ROBOT_TO_XR = XR_TO_ROBOT.clone().invert();

/**
 * The mapping from the XR reference space to the robot world: a yaw about the vertical and an
 * offset, changed by recentering.
 */
export class Recenter {
  /** Starts with the operator's floor origin at `standAt` (robot frame), facing the base. */
  constructor(standAt = new THREE.Vector3(1.3, 0, 0)) {
    this.yaw = Math.PI; // rad, about the robot's z: XR forward (−z) becomes the robot's −x
    this.offset = new THREE.Vector3(standAt.x, standAt.y, 0); // robot frame, m
  }

  /** Robot-frame position of an XR-frame point. */
  position(xr) {
    const p = new THREE.Vector3(xr.x, xr.y, xr.z).applyQuaternion(XR_TO_ROBOT);
    p.applyAxisAngle(new THREE.Vector3(0, 0, 1), this.yaw);
    return p.add(this.offset);
  }

  /** Robot-frame orientation (hand frame) of an XR-frame grip orientation. */
  orientation(q) {
    const yaw = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0, 1), this.yaw);
    return yaw.multiply(XR_TO_ROBOT.clone().multiply(new THREE.Quaternion(q.x, q.y, q.z, q.w))
      .multiply(ROBOT_TO_XR));
  }

  /**
   * Chooses ψ and o so that the operator's head (XR-frame position and orientation) is at
   * `standAt` (robot frame, only x and y are used) and looks towards the robot's base.
   */
  recenter(headPosition, headQuaternion, standAt) {
    // Heading of the head in the robot frame before the yaw: where −z (XR forward) points.
    const fwd = new THREE.Vector3(0, 0, -1).applyQuaternion(headQuaternion).applyQuaternion(XR_TO_ROBOT);
    const heading = Math.atan2(fwd.y, fwd.x);
    const wanted = Math.atan2(-standAt.y, -standAt.x); // face the base
    this.yaw = wanted - heading;
    this.offset.set(0, 0, 0);
    const head = this.position(headPosition);
    this.offset.set(standAt.x - head.x, standAt.y - head.y, 0);
  }

  /**
   * Chooses ψ and o from two XR-frame points on the real robot — its base centre on the mounting
   * surface and any point in front of it along its +x axis — so the robot frame is the real
   * robot's (the mounting surface is the floor of the reference space: o has no height). False
   * (nothing changed) if the points are less than 5 cm apart horizontally.
   */
  register(base, ahead) {
    const d = new THREE.Vector3(ahead.x - base.x, ahead.y - base.y, ahead.z - base.z).applyQuaternion(XR_TO_ROBOT);
    if (Math.hypot(d.x, d.y) < 0.05) return false;
    this.yaw = -Math.atan2(d.y, d.x);
    this.offset.set(0, 0, 0);
    const b = this.position(base);
    this.offset.set(-b.x, -b.y, 0);
    return true;
  }

  /** The mapping as plain data (kept in localStorage by the AR registration). */
  toJSON() {
    return { yaw: this.yaw, offset: [this.offset.x, this.offset.y] };
  }

  /** Restores `toJSON()`'s data; false (unchanged) for anything else. */
  fromJSON(data) {
    const ok = data && Number.isFinite(data.yaw) && Array.isArray(data.offset) && data.offset.length === 2
      && data.offset.every(Number.isFinite);
    if (!ok) return false;
    this.yaw = data.yaw;
    this.offset.set(data.offset[0], data.offset[1], 0);
    return true;
  }

  /** The scene (y-up, XR frame) pose of the robot base, so the drawn arm matches the mapping. */
  robotRootMatrix() {
    // x_robot = Yaw · R · x_xr + o  ⇒  x_xr = Rᵀ · Yawᵀ · (x_robot − o)
    const yawInv = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0, 1), -this.yaw);
    const rot = ROBOT_TO_XR.clone().multiply(yawInv);
    const t = this.offset.clone().negate().applyQuaternion(rot);
    return new THREE.Matrix4().compose(t, rot, new THREE.Vector3(1, 1, 1));
  }
}

/** Twist of a robot-frame hand quaternion about the hand's x axis (swing–twist), rad. */
export function twistAboutX(q) {
  return 2 * Math.atan2(q.x, q.w);
}
