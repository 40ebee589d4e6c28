// VR and AR modes (WebXR immersive-vr / immersive-ar): controller grip poses — or tracked hands'
// wrists — become operator input in the robot's world frame (coordinates.js); right trigger (or
// right pinch) = end-effector clutch; left trigger (left pinch) + selected group = null-space
// clutch, the left controller's (hand's) twist about its pointing axis giving the direction;
// group buttons on the panel above the left hand are picked with a laser pointer from the right
// (point, then squeeze the right grip or pinch: selecting the selected group again keeps it, B
// clears the selection); A on the right controller (or a thumbstick click) recenters — a button
// that never clutches (the thesis' trigger double press engaged the arm on every press) — and in
// AR places the drawn robot on the real one (two touched points, kept across sessions); haptic
// pulses go to the hand the monitor names. Controllers and hands are drawn from the WebXR input
// profiles bundled with the page (dist/profiles). The desktop's hand markers are hidden in XR.
import * as THREE from 'three';
import { XRControllerModelFactory } from 'three/examples/jsm/webxr/XRControllerModelFactory.js';
import { XRHandModelFactory } from 'three/examples/jsm/webxr/XRHandModelFactory.js';

import { Recenter } from './coordinates.js';

/** Where the bundled input profiles are, relative to the page (web/scripts/profiles.mjs). */
export const PROFILES_PATH = 'profiles';
/** Thumb and index tips closer than this pinch (clutch), m. */
export const PINCH_ENGAGE = 0.015;
/** A pinch lets go when the tips are farther apart than this, m (hysteresis). */
export const PINCH_RELEASE = 0.03;
/** localStorage key of the AR registration (the robot base's place in the room). */
export const REGISTRATION_KEY = 'selfmotion.registration';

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
    this.mode = null;
    // Per hand: pinching now; allowed to start a pinch (not after tracking came back pinched).
    this.pinch = { left: false, right: false };
    this.pinchArmed = { left: false, right: false };
    this.pinchWas = false;
    this.pinchSelects = false;
    this.poses = {};
    this.registration = { step: 0, first: null };
    this.registered = this.loadRegistration();

    // Controller and hand models, drawn where the XR system says they are.
    const controllers = new XRControllerModelFactory();
    controllers.setPath(PROFILES_PATH);
    const handModels = new XRHandModelFactory();
    handModels.setPath(`${PROFILES_PATH}/generic-hand/`);
    this.models = [];
    for (let i = 0; i < 2; i += 1) {
      const grip = scene.renderer.xr.getControllerGrip(i);
      grip.add(controllers.createControllerModel(grip));
      scene.scene.add(grip);
      const hand = scene.renderer.xr.getHand(i);
      hand.add(handModels.createHandModel(hand, 'mesh'));
      scene.scene.add(hand);
      this.models.push({ grip, hand });
    }

    const laserGeometry = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3(0, 0, -1)]);
    this.laser = new THREE.Line(laserGeometry, new THREE.LineBasicMaterial({ color: 0x3399ff }));
    this.laser.visible = false;
    this.laser.matrixAutoUpdate = false;
    scene.scene.add(this.laser);
    panel.mesh.visible = false;
    panel.mesh.matrixAutoUpdate = false;
    scene.scene.add(panel.mesh);
  }

  /** Per hand, what tracks it in the last frame: 'controller', 'hand' or null. */
  get tracking() {
    const kind = (p) => (p ? (p.source.hand ? 'hand' : 'controller') : null);
    return { left: kind(this.poses.left), right: kind(this.poses.right) };
  }

  static async supported(mode = 'immersive-vr') {
    return !!navigator.xr && (await navigator.xr.isSessionSupported(mode).catch(() => false));
  }

  /** Starts an immersive session: `immersive-vr`, or `immersive-ar` (passthrough, ghost arm). */
  async enter(mode = 'immersive-vr') {
    if (this.session) return this.session;
    const session = await navigator.xr.requestSession(mode, { optionalFeatures: ['local-floor', 'hand-tracking'] });
    this.session = session;
    this.mode = mode;
    const ar = mode === 'immersive-ar';
    this.scene.showHands(false);
    this.scene.setPassthrough(ar);
    if (ar) {
      if (this.registered) this.scene.setRobotRoot(this.recenter.robotRootMatrix());
      this.panel.setNote(this.registered
        ? 'placed from the last registration · A: place again'
        : 'place the robot: touch the base centre with the right controller, press A');
    }
    session.addEventListener('end', () => {
      this.session = null;
      this.mode = null;
      this.registration = { step: 0, first: null };
      this.panel.mesh.visible = false;
      this.panel.setNote(null);
      this.laser.visible = false;
      this.scene.setPassthrough(false);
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
      if (source.handedness !== 'left' && source.handedness !== 'right') continue;
      if (source.hand) {
        const tracked = this.handInput(source, frame, ref);
        if (tracked) {
          hands[source.handedness] = tracked.input;
          poses[source.handedness] = tracked.pose;
        }
        continue;
      }
      if (!source.gripSpace) continue;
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
    for (const side of ['left', 'right']) {
      // Tracking lost: the clutch is released (the hand goes untracked) and a hand that comes
      // back already pinching must open before it can clutch again.
      if (!poses[side]) {
        this.pinch[side] = false;
        this.pinchArmed[side] = false;
      }
    }
    this.hands = hands;
    this.poses = poses;
    this.placePanel(poses.left);
    this.pointLaser(poses.right);
    // A pinch that selected a group on the panel is not a clutch.
    if (this.pinchSelects && hands.right) hands.right.trigger = 0;
    this.detectRecenter(poses.right, frame, ref);
    this.connection.send(hands.right, hands.left, this.panel.selected);
  }

  /**
   * A tracked hand as operator input: the wrist's pose (−z along the hand, like a grip), the
   * pinch (thumb and index tips) as the trigger. `null` while any of the three joints is not
   * tracked: the hand then counts as untracked, so its clutch is released.
   */
  handInput(source, frame, ref) {
    const joint = (name) => {
      const space = source.hand.get(name);
      return space ? frame.getJointPose(space, ref) : null;
    };
    const wrist = joint('wrist');
    const thumb = joint('thumb-tip');
    const index = joint('index-finger-tip');
    if (!wrist || !thumb || !index) return null;
    const side = source.handedness;
    const a = thumb.transform.position;
    const b = index.transform.position;
    const gap = Math.hypot(a.x - b.x, a.y - b.y, a.z - b.z);
    if (gap > PINCH_RELEASE) {
      this.pinch[side] = false;
      this.pinchArmed[side] = true;
    } else if (gap < PINCH_ENGAGE && this.pinchArmed[side]) {
      this.pinch[side] = true;
    }
    const t = wrist.transform;
    const p = this.recenter.position(t.position);
    const q = this.recenter.orientation(t.orientation);
    const ray = source.targetRaySpace ? frame.getPose(source.targetRaySpace, ref) : null;
    return {
      input: {
        position: [p.x, p.y, p.z],
        orientation: [q.x, q.y, q.z, q.w],
        trigger: this.pinch[side] ? 1 : 0,
        grip: 0,
      },
      pose: { grip: wrist, ray, source, pinch: this.pinch[side] },
    };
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
    // A tracked hand selects by pinching on a button; that pinch does not clutch until it opens.
    const pinch = Boolean(right.pinch);
    if (pinch && !this.pinchWas && hover != null) {
      this.pinchSelects = true;
      if (this.panel.selected !== hover) this.panel.select(hover);
    }
    if (!pinch) this.pinchSelects = false;
    this.pinchWas = pinch;
    const clear = (right.source.gamepad?.buttons[B_BUTTON]?.value ?? 0) > 0.5;
    if (clear && !this.clearWas && this.panel.selected != null) this.panel.select(null);
    this.clearWas = clear;
  }

  /** A (or a thumbstick click) on the right controller: recenter on its press (in AR: place). */
  detectRecenter(right, frame, ref) {
    const buttons = right?.source.gamepad?.buttons ?? [];
    const pressed = (buttons[A_BUTTON]?.value ?? 0) > 0.5 || (buttons[THUMBSTICK]?.value ?? 0) > 0.5;
    if (pressed && !this.recenterWas) {
      if (this.mode === 'immersive-ar') this.registerPoint(right.grip.transform.position);
      else this.doRecenter(frame, ref);
    }
    this.recenterWas = pressed;
  }

  /**
   * One touched point of the AR registration: first the base's centre on its mounting surface,
   * then any point in front of it along the robot's +x axis.
   */
  registerPoint(p) {
    const point = { x: p.x, y: p.y, z: p.z };
    if (this.registration.step === 0) {
      this.registration = { step: 1, first: point };
      this.panel.setNote('now touch a point in front of the base, along its +x axis, press A');
      return;
    }
    const placed = this.register(this.registration.first, point);
    this.registration = { step: 0, first: null };
    this.panel.setNote(placed ? 'robot placed · A: place again' : 'points too close: touch the base centre again, press A');
  }

  /**
   * Places the robot: base centre and a point along its +x, XR frame. The mapping of the hands
   * follows (the drawn arm and the input agree), and it is kept for the next session.
   */
  register(base, ahead) {
    if (!this.recenter.register(base, ahead)) return false;
    this.scene.setRobotRoot(this.recenter.robotRootMatrix());
    this.registered = true;
    try {
      window.localStorage.setItem(REGISTRATION_KEY, JSON.stringify(this.recenter.toJSON()));
    } catch {
      // Storage refused (private mode): the placement lasts this page only.
    }
    return true;
  }

  /** The kept registration, if any, applied to the mapping. */
  loadRegistration() {
    try {
      const stored = JSON.parse(window.localStorage.getItem(REGISTRATION_KEY) ?? 'null');
      return stored != null && this.recenter.fromJSON(stored);
    } catch {
      return false;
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
