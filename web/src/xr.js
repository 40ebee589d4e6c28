// VR mode (WebXR immersive-vr): controller grip poses become operator input in the robot's world
// frame (coordinates.js); right trigger = end-effector clutch; left trigger + selected group =
// null-space clutch, the left controller's twist about its pointing axis giving the direction;
// group buttons on the panel above the left controller are picked with a laser pointer from the
// right controller (point, then squeeze the right grip); pressing the right trigger twice quickly
// recenters (the thesis' "press the trigger twice to reset"); haptic pulses go to the hand the
// monitor names.
import * as THREE from 'three';

import { Recenter } from './coordinates.js';

const DOUBLE_PRESS_S = 0.4;
const SHORT_PRESS_S = 0.25;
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
    this.pressStart = null;
    this.lastShortPress = -1;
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
    session.addEventListener('end', () => {
      this.session = null;
      this.panel.mesh.visible = false;
      this.laser.visible = false;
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
    this.detectRecenter(now, hands.right, frame, ref);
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
    if (squeeze && !this.squeezeWas && hover != null) {
      this.panel.select(this.panel.selected === hover ? null : hover);
    }
    this.squeezeWas = squeeze;
  }

  detectRecenter(now, right, frame, ref) {
    const pressed = right && right.trigger > 0.5;
    if (pressed && this.pressStart == null) this.pressStart = now;
    if (!pressed && this.pressStart != null) {
      const length = now - this.pressStart;
      this.pressStart = null;
      if (length < SHORT_PRESS_S) {
        if (now - this.lastShortPress < DOUBLE_PRESS_S) {
          this.doRecenter(frame, ref);
          this.lastShortPress = -1;
        } else {
          this.lastShortPress = now;
        }
      }
    }
  }

  doRecenter(frame, ref) {
    const viewer = frame.getViewerPose(ref);
    if (!viewer) return;
    const t = viewer.transform;
    this.recenter.recenter(t.position, t.orientation, STAND_AT);
    this.scene.setRobotRoot(this.recenter.robotRootMatrix());
    this.recenters += 1;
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
