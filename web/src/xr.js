// VR mode (WebXR immersive-vr): controller grip poses become operator input in the robot's world
// frame (coordinates.js); right trigger = end-effector clutch; left trigger + selected group =
// null-space clutch, the left controller's twist about its pointing axis giving the direction;
// group buttons on the panel above the left controller are picked with a laser pointer from the
// right controller (point, then squeeze the right grip: squeezing the selected group again keeps
// it, B clears the selection); A on the right controller (or a thumbstick click) recenters — a
// button that never clutches (the thesis' trigger double press engaged the arm on every press);
// haptic pulses go to the hand the monitor names. The desktop's hand markers are hidden in VR.
import * as THREE from 'three';

import { Recenter } from './coordinates.js';

/** xr-standard gamepad buttons of the right controller. */
const THUMBSTICK = 3;
const A_BUTTON = 4;
const B_BUTTON = 5;
/** Where recentering puts the operator: 1.3 m in front of the robot base, robot frame. */
export const STAND_AT = new THREE.Vector3(1.3, 0, 0);

export class XRMode {
  constructor(scene, panel, connection) {
    this.scene = scene;
    this.panel = panel;
    this.connection = connection;
    this.recenter = new Recenter(STAND_AT);
    this.session = null;
    this.hands = { left: null, right: null };
    this.recenterWas = false;
    this.clearWas = false;
    this.squeezeWas = false;
    this.recenters = 0;
    this.pulses = [];
    this.raycaster = new THREE.Raycaster();

    const laserGeometry = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3(0, 0, -1)]);
    this.laser = new THREE.Line(laserGeometry, new THREE.LineBasicMaterial({ color: 0x3399ff }));
    this.laser.visible = false;
    this.laser.matrixAutoUpdate = false;
    scene.scene.add(this.laser);
    panel.mesh.visible = false;
    panel.mesh.matrixAutoUpdate = false;
    scene.scene.add(panel.mesh);
  }

  static async supported() {
    return !!navigator.xr && (await navigator.xr.isSessionSupported('immersive-vr').catch(() => false));
  }

  async enter() {
    if (this.session) return this.session;
    const session = await navigator.xr.requestSession('immersive-vr', { optionalFeatures: ['local-floor'] });
    this.session = session;
    this.scene.showHands(false);
    session.addEventListener('end', () => {
      this.session = null;
      this.panel.mesh.visible = false;
      this.laser.visible = false;
      this.scene.showHands(true);
    });
    await this.scene.renderer.xr.setSession(session);
    return session;
  }

  /** Called every XR frame: reads the controllers, sends one input. */
  frame(time, frame) {
    const ref = this.scene.renderer.xr.getReferenceSpace();
    if (!frame || !ref) return;
    const now = time / 1000;
    const hands = { left: null, right: null };
    const poses = {};
    for (const source of frame.session.inputSources) {
      if (!source.gripSpace || (source.handedness !== 'left' && source.handedness !== 'right')) continue;
      const grip = frame.getPose(source.gripSpace, ref);
      const ray = source.targetRaySpace ? frame.getPose(source.targetRaySpace, ref) : null;
      if (!grip) continue;
      poses[source.handedness] = { grip, ray, source };
      const t = grip.transform;
      const p = this.recenter.position(t.position);
      const q = this.recenter.orientation(t.orientation);
      const pad = source.gamepad;
      hands[source.handedness] = {
        position: [p.x, p.y, p.z],
        orientation: [q.x, q.y, q.z, q.w],
        trigger: pad ? pad.buttons[0]?.value ?? 0 : 0,
        grip: pad ? pad.buttons[1]?.value ?? 0 : 0,
      };
    }
    this.hands = hands;
    this.placePanel(poses.left);
    this.pointLaser(poses.right);
    this.detectRecenter(poses.right, frame, ref);
    this.connection.send(hands.right, hands.left, this.panel.selected);
  }

  placePanel(left) {
    if (!left) {
      this.panel.mesh.visible = false;
      return;
    }
    // Hover 12 cm above the left grip, facing the operator.
    const m = new THREE.Matrix4().fromArray(left.grip.transform.matrix);
    const offset = new THREE.Matrix4().makeTranslation(0, 0.12, -0.05);
    const tilt = new THREE.Matrix4().makeRotationX(-0.5);
    this.panel.mesh.matrix.copy(m.multiply(offset).multiply(tilt));
    this.panel.mesh.matrixWorldNeedsUpdate = true;
    this.panel.mesh.visible = true;
  }

  pointLaser(right) {
    if (!right || !right.ray) {
      this.laser.visible = false;
      return;
    }
    const m = new THREE.Matrix4().fromArray(right.ray.transform.matrix);
    const origin = new THREE.Vector3().setFromMatrixPosition(m);
    const dir = new THREE.Vector3(0, 0, -1).transformDirection(m);
    this.raycaster.set(origin, dir);
    this.panel.mesh.updateMatrixWorld(true);
    const hit = this.panel.mesh.visible ? this.raycaster.intersectObject(this.panel.mesh, false)[0] : null;
    const hover = hit && hit.uv ? this.panel.buttonAt(hit.uv) : null;
    if (hover !== this.panel.hover) {
      this.panel.hover = hover;
      this.panel.draw();
    }
    const length = hit ? hit.distance : 2.0;
    this.laser.matrix.copy(m).multiply(new THREE.Matrix4().makeScale(1, 1, length));
    this.laser.matrixWorldNeedsUpdate = true;
    this.laser.visible = true;
    const squeeze = (right.source.gamepad?.buttons[1]?.value ?? 0) > 0.5;
    // Squeezing selects the group pointed at; the selected one stays selected (no toggle).
    if (squeeze && !this.squeezeWas && hover != null && this.panel.selected !== hover) {
      this.panel.select(hover);
    }
    this.squeezeWas = squeeze;
    const clear = (right.source.gamepad?.buttons[B_BUTTON]?.value ?? 0) > 0.5;
    if (clear && !this.clearWas && this.panel.selected != null) this.panel.select(null);
    this.clearWas = clear;
  }

  /** A (or a thumbstick click) on the right controller: recenter on its press. */
  detectRecenter(right, frame, ref) {
    const buttons = right?.source.gamepad?.buttons ?? [];
    const pressed = (buttons[A_BUTTON]?.value ?? 0) > 0.5 || (buttons[THUMBSTICK]?.value ?? 0) > 0.5;
    if (pressed && !this.recenterWas) this.doRecenter(frame, ref);
    this.recenterWas = pressed;
  }

  doRecenter(frame, ref) {
    const viewer = frame.getViewerPose(ref);
    if (!viewer) return;
    const t = viewer.transform;
    this.recenter.recenter(t.position, t.orientation, STAND_AT);
    this.scene.setRobotRoot(this.recenter.robotRootMatrix());
    this.recenters += 1;
  }

  /** The link was lost: three strong pulses on both controllers (unlike any monitor pulse). */
  lossPattern() {
    if (!this.session) return;
    for (let k = 0; k < 3; k += 1) {
      setTimeout(() => {
        this.pulse('left', 1.0, 0.12);
        this.pulse('right', 1.0, 0.12);
      }, k * 250);
    }
  }

  /** A haptic pulse on the named hand, if its controller has an actuator. */
  pulse(hand, amplitude, seconds) {
    if (!this.session) return false;
    for (const source of this.session.inputSources) {
      if (source.handedness !== hand) continue;
      const actuator = source.gamepad?.hapticActuators?.[0];
      if (actuator && actuator.pulse) {
        actuator.pulse(Math.max(0, Math.min(1, amplitude)), seconds * 1000);
        this.pulses.push({ hand, amplitude, seconds });
        return true;
      }
    }
    return false;
  }
}
