// The 3D scene: the arm from the server's URDF, the predefined trajectory with its start (green)
// and finish (red) spheres, the virtual hands of desktop mode. Everything robot-related hangs
// under `robotRoot` (z-up robot frame), whose matrix follows the XR → robot mapping. In AR
// (passthrough) the background is the room and the arm a translucent ghost over the real one.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import URDFLoader from 'urdf-loader';

import { ROBOT_TO_XR } from './coordinates.js';

export class Scene {
  constructor(canvasParent) {
    // No MSAA and at most 2× pixel ratio: software GL (headless tests, weak laptops) must keep
    // up, since operator input is sent from the same thread.
    this.renderer = new THREE.WebGLRenderer({ antialias: false, alpha: true });
    this.renderer.setPixelRatio(Math.min(2, window.devicePixelRatio));
    this.renderer.setSize(canvasParent.clientWidth, canvasParent.clientHeight);
    this.renderer.xr.enabled = true;
    this.renderer.xr.setReferenceSpaceType('local-floor');
    canvasParent.appendChild(this.renderer.domElement);

    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x20242b);
    this.camera = new THREE.PerspectiveCamera(55, canvasParent.clientWidth / canvasParent.clientHeight, 0.02, 50);
    this.camera.position.set(0.2, 1.7, 2.4);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(0, 0.8, 0);
    this.controls.update();

    // A key light from above and in front, a cooler fill from the other side and a sky/ground
    // hemisphere: the arm's round links read as round, also seen from above.
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x30303a, 1.4));
    const key = new THREE.DirectionalLight(0xffffff, 2.2);
    key.position.set(1.5, 5, 2.5);
    this.scene.add(key);
    const fill = new THREE.DirectionalLight(0xaac4ff, 0.8);
    fill.position.set(-3, 1.5, -2);
    this.scene.add(fill);
    this.grid = new THREE.GridHelper(6, 30, 0x555555, 0x333333);
    this.scene.add(this.grid);
    this.background = this.scene.background;
    this.ghost = false;

    this.robotRoot = new THREE.Group();
    this.robotRoot.matrixAutoUpdate = false;
    this.robotRoot.matrix.compose(new THREE.Vector3(), ROBOT_TO_XR, new THREE.Vector3(1, 1, 1));
    this.scene.add(this.robotRoot);
    this.robot = null;
    this.hands = {};

    window.addEventListener('resize', () => this.resize(canvasParent));
  }

  resize(parent) {
    if (this.renderer.xr.isPresenting) return;
    this.camera.aspect = parent.clientWidth / parent.clientHeight;
    this.camera.updateProjectionMatrix();
    this.renderer.setSize(parent.clientWidth, parent.clientHeight);
  }

  /**
   * Builds the arm from URDF text (primitive geometry; meshes are not used), smooth-shaded, every
   * other link a shade darker so the links and their joints read apart.
   */
  loadRobot(urdfText) {
    const loader = new URDFLoader();
    loader.loadMeshCb = (path, manager, done) => done(new THREE.Object3D());
    this.robot = loader.parse(urdfText);
    const links = Object.values(this.robot.links ?? {});
    this.robot.traverse((o) => {
      if (!o.isMesh || !o.material || o.material.userData.selfmotion) return;
      let link = o.parent;
      while (link && !link.isURDFLink) link = link.parent;
      const color = (o.material.color ?? new THREE.Color(0xdddddd)).clone();
      if (links.indexOf(link) % 2 === 1) color.multiplyScalar(0.78);
      o.material = new THREE.MeshStandardMaterial({ color, metalness: 0.15, roughness: 0.45 });
      o.material.userData.selfmotion = true;
      o.material.userData.color = color.getHex();
    });
    this.robotRoot.add(this.robot);
    this.look();
  }

  /** Greys the arm out while the link is not live (what is drawn is not the arm's state). */
  setLive(live) {
    this.live = live;
    this.look();
  }

  /**
   * AR passthrough on or off: the room instead of the background and the grid, the arm a
   * translucent ghost (it is drawn over the real one).
   */
  setPassthrough(on) {
    this.ghost = on;
    this.scene.background = on ? null : this.background;
    this.grid.visible = !on;
    this.look();
  }

  /** The arm's materials for the link state and the mode: live, greyed, ghost. */
  look() {
    if (!this.robot) return;
    const live = this.live !== false;
    this.robot.traverse((o) => {
      if (!o.isMesh || !o.material?.userData.selfmotion) return;
      const m = o.material;
      m.color.setHex(live ? m.userData.color : 0x555555);
      m.transparent = !live || this.ghost;
      m.opacity = !live ? 0.35 : this.ghost ? 0.45 : 1;
      m.depthWrite = !this.ghost;
      m.needsUpdate = true;
    });
  }

  /** Sets the drawn joint angles (rad) by joint name. */
  setJoints(names, q) {
    if (!this.robot) return;
    for (let i = 0; i < names.length && i < q.length; i += 1) this.robot.setJointValue(names[i], q[i]);
  }

  /** The trajectory (magenta), start sphere (green) and finish sphere (red), robot frame. */
  setScenario(scenario) {
    if (!scenario) return;
    const [s, e, r] = [scenario.start, scenario.end, scenario.radius];
    const line = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(...s), new THREE.Vector3(...e)]);
    this.robotRoot.add(new THREE.Line(line, new THREE.LineBasicMaterial({ color: 0xff00ff })));
    const sphere = (p, color) => {
      const m = new THREE.Mesh(
        new THREE.SphereGeometry(r, 24, 16),
        new THREE.MeshStandardMaterial({ color, transparent: true, opacity: 0.55 }),
      );
      m.position.set(...p);
      this.robotRoot.add(m);
    };
    sphere(s, 0x22cc44);
    sphere(e, 0xdd2222);
  }

  /** The configured obstacles (welcome.obstacles), translucent grey, robot frame. */
  setObstacles(obstacles) {
    for (const o of obstacles ?? []) {
      let geometry;
      if (o.shape === 'box') geometry = new THREE.BoxGeometry(...o.size);
      else if (o.shape === 'sphere') geometry = new THREE.SphereGeometry(o.radius, 24, 16);
      else if (o.shape === 'cylinder') geometry = new THREE.CylinderGeometry(o.radius, o.radius, o.length, 24);
      else geometry = new THREE.CapsuleGeometry(o.radius, o.length, 8, 16);
      const mesh = new THREE.Mesh(
        geometry,
        new THREE.MeshStandardMaterial({ color: 0x8a8f99, transparent: true, opacity: 0.5 }),
      );
      mesh.position.set(...o.position);
      mesh.quaternion.set(...o.orientation);
      // three.js cylinders and capsules run along y, the configuration's along z.
      if (o.shape === 'cylinder' || o.shape === 'capsule') {
        mesh.quaternion.multiply(new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), Math.PI / 2));
      }
      mesh.name = `obstacle:${o.name}`;
      this.robotRoot.add(mesh);
    }
  }

  /** The closest-distance line (state.clearance), shown while the arm is near something. */
  setClearance(clearance) {
    if (!this.clearanceLine) {
      const geometry = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3()]);
      this.clearanceLine = new THREE.Line(geometry, new THREE.LineBasicMaterial({ color: 0xffa000 }));
      this.clearanceLine.name = 'clearance';
      this.robotRoot.add(this.clearanceLine);
    }
    const near = clearance && clearance.state !== 'clear' && clearance.closest;
    this.clearanceLine.visible = Boolean(near);
    if (!near) return;
    const p = this.clearanceLine.geometry.attributes.position;
    p.setXYZ(0, ...clearance.closest.a);
    p.setXYZ(1, ...clearance.closest.b);
    p.needsUpdate = true;
    this.clearanceLine.material.color.set(clearance.state === 'near' ? 0xffa000 : 0xff2020);
  }

  /** Shows or hides the desktop's hand markers (hidden in VR: the controllers are the hands). */
  showHands(show) {
    this.handsShown = show;
    for (const h of Object.values(this.hands)) h.visible = show && h.userData.placed;
  }

  /** A small axes marker for a virtual hand (robot frame pose). */
  setHand(name, position, quaternion, active) {
    let h = this.hands[name];
    if (!h) {
      h = new THREE.Group();
      h.add(new THREE.AxesHelper(0.08));
      const ball = new THREE.Mesh(new THREE.SphereGeometry(0.015, 12, 8), new THREE.MeshStandardMaterial({ color: 0xffffff }));
      h.add(ball);
      h.userData.ball = ball;
      this.robotRoot.add(h);
      this.hands[name] = h;
    }
    h.userData.placed = position != null;
    h.visible = position != null && this.handsShown !== false;
    if (!position) return;
    h.position.set(...position);
    h.quaternion.set(...quaternion);
    h.userData.ball.material.color.set(active ? 0xffd000 : 0xffffff);
  }

  /** Follows the XR → robot mapping (after recentering). */
  setRobotRoot(matrix) {
    this.robotRoot.matrix.copy(matrix);
    this.robotRoot.matrixWorldNeedsUpdate = true;
  }

  render() {
    this.renderer.render(this.scene, this.camera);
  }
}
