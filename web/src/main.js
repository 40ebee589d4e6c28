// selfmotion operator console: connects to the gateway's WebSocket, draws the arm from the
// server's URDF and animates it from the state stream, shows the joint interface, and turns
// desktop or VR controller input into operator input.
//
// URL parameters: token=… (required when the gateway is bound off localhost), watch=1 (do not
// ask for control), emulate=1 (install the IWER WebXR emulator — for tests and for trying VR
// mode without a headset).
import * as THREE from 'three';
import * as IWER from 'iwer';

import { Connection } from './connection.js';
import { Desktop } from './desktop.js';
import { Panel, setStatusTexts } from './panel.js';
import { Scene } from './scene.js';
import { STAND_AT, XRMode } from './xr.js';

const params = new URLSearchParams(window.location.search);

function installEmulator() {
  // Identity grip offsets, so the pose a script sets is the grip pose the page reads.
  const identity = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];
  const { XRDevice, metaQuest3 } = IWER;
  const layout = metaQuest3.controllerConfig.layout;
  const config = {
    ...metaQuest3,
    controllerConfig: {
      ...metaQuest3.controllerConfig,
      layout: {
        left: { ...layout.left, gripOffsetMatrix: identity },
        right: { ...layout.right, gripOffsetMatrix: identity },
      },
    },
  };
  const device = new XRDevice(config);
  device.installRuntime({ forceInstall: true });
  window.xrDevice = device;
  return device;
}

async function main() {
  if (params.get('emulate') === '1') {
    window.IWER = IWER;
    installEmulator();
  }
  const token = params.get('token');
  const wsUrl = `${window.location.protocol === 'https:' ? 'wss' : 'ws'}://${window.location.host}/ws${token ? `?token=${encodeURIComponent(token)}` : ''}`;
  const connection = new Connection(wsUrl);
  const scene = new Scene(document.getElementById('view'));
  const panel = new Panel(document.getElementById('panel'), () => {});
  const desktop = new Desktop(panel);
  const xr = new XRMode(scene, panel, connection);
  scene.setRobotRoot(xr.recenter.robotRootMatrix());
  const base = new THREE.Vector3(0, 0, 0.6).applyMatrix4(xr.recenter.robotRootMatrix());
  scene.controls.target.copy(base);
  scene.camera.position.set(base.x + 1.6, 1.6, base.z + 1.8);
  scene.controls.update();

  const status = document.getElementById('connection');
  const app = { connection, scene, panel, desktop, xr, standAt: STAND_AT, ready: false, frames: 0, drawnLatency: null, drawnLatencyLast: null };
  window.selfmotionConsole = app;

  let robotJoints = null;
  connection.addEventListener('welcome', (e) => {
    const w = e.detail;
    if (params.get('watch') === '1') connection.release();
    const joints = JSON.stringify(w.robot.joints);
    if (robotJoints != null) {
      // A reconnection: the same robot keeps its drawing; another one needs a fresh page.
      if (joints !== robotJoints) window.location.reload();
      return;
    }
    robotJoints = joints;
    setStatusTexts(w.statuses);
    panel.setup(w.robot.joints, w.robot.lower, w.robot.upper, w.robot.groups);
    scene.setScenario(w.scenario);
    scene.setObstacles(w.obstacles);
    fetch('robot.urdf')
      .then((r) => r.text())
      .then((text) => {
        scene.loadRobot(text);
        app.ready = true;
      });
  });
  // The link's state, everywhere the operator looks: the header, the VR panel's banner, the arm
  // (greyed while not live) and, on losing it, a haptic pattern on both controllers.
  const lossText = {
    lost: 'connection lost — the arm holds; reconnecting…',
    stale: 'no data from the server — the arm holds',
    connecting: 'connecting…',
    watching: 'watching (not in control)',
  };
  connection.addEventListener('status', (e) => {
    const { status: now, previous } = e.detail;
    const text = now === 'connected' ? null : lossText[now] ?? now;
    status.textContent = text ?? 'connected';
    panel.setBanner(now === 'connected' || now === 'watching' ? null : `${text} Release the triggers to clutch again.`);
    scene.setLive(now === 'connected' || now === 'watching');
    if (previous === 'connected' && (now === 'lost' || now === 'stale')) xr.lossPattern();
  });
  connection.addEventListener('close', (e) => {
    if (e.detail.reason) status.textContent = `disconnected: ${e.detail.reason} — reconnecting…`;
  });
  connection.addEventListener('error', (e) => {
    status.textContent = `gateway: ${e.detail.code} — ${e.detail.message}`;
  });
  connection.addEventListener('state', (e) => {
    const s = e.detail;
    scene.setJoints(connection.welcome?.robot.joints ?? [], s.q);
    scene.setClearance(s.clearance);
    panel.update(s, connection.latency, connection.role);
    const h = s.feedback?.haptic;
    if (h) xr.pulse(h.hand, h.amplitude, h.duration);
  });

  // Desktop input at 60 Hz (VR input is sent from the XR frame loop instead).
  let last = performance.now();
  setInterval(() => {
    if (xr.session) return;
    const now = performance.now();
    desktop.pollGamepad((now - last) / 1000);
    last = now;
    const input = desktop.input();
    scene.setHand('right', input.right.position, input.right.orientation, input.right.trigger > 0.5);
    scene.setHand('left', input.left.position, input.left.orientation, input.left.trigger > 0.5);
    connection.send(input.right, input.left, input.group);
  }, 1000 / 60);

  // In VR every XR frame renders; on the desktop at most 30 frames per second, and only when
  // something moved, so input keeps its 60 Hz even with software rendering.
  let dirty = true;
  let lastRender = 0;
  connection.addEventListener('state', () => {
    dirty = true;
  });
  scene.controls.addEventListener('change', () => {
    dirty = true;
  });
  scene.renderer.setAnimationLoop((time, frame) => {
    if (frame) {
      xr.frame(time, frame);
    } else if (!dirty || time - lastRender < 33) {
      return;
    }
    dirty = false;
    lastRender = time;
    app.frames += 1;
    scene.render();
    // Input sent → a state acknowledging it received → drawn: the whole loop the operator sees.
    if (connection.ackSentAt != null) {
      const drawn = performance.now() - connection.ackSentAt;
      connection.ackSentAt = null;
      app.drawnLatencyLast = drawn;
      app.drawnLatency = app.drawnLatency == null ? drawn : 0.9 * app.drawnLatency + 0.1 * drawn;
    }
  });

  const vrButton = document.getElementById('enter-vr');
  const arButton = document.getElementById('enter-ar');
  app.enterVR = () => xr.enter('immersive-vr');
  app.enterAR = () => xr.enter('immersive-ar');
  // Where group button `g` of the VR panel is, XR frame (for scripted tests and tools).
  app.groupButtonWorld = (g) => {
    const r = panel.buttonRect(g);
    const u = (r.x + r.w / 2) / panel.canvas.width;
    const v = 1 - (r.y + r.h / 2) / panel.canvas.height;
    const size = panel.mesh.geometry.parameters;
    panel.mesh.updateMatrixWorld(true);
    const p = new THREE.Vector3((u - 0.5) * size.width, (v - 0.5) * size.height, 0).applyMatrix4(panel.mesh.matrixWorld);
    return [p.x, p.y, p.z];
  };
  if (await XRMode.supported()) {
    vrButton.disabled = false;
    vrButton.textContent = 'Enter VR';
    vrButton.addEventListener('click', () => xr.enter().catch((err) => {
      status.textContent = `VR: ${err.message}`;
    }));
  } else {
    vrButton.textContent = 'VR not available';
  }
  // Passthrough where the browser offers it (Quest 3, Vision Pro, …): the room and the real arm,
  // the drawn one a ghost over it, placed by the registration (A, two touched points).
  if (await XRMode.supported('immersive-ar')) {
    arButton.hidden = false;
    arButton.addEventListener('click', () => xr.enter('immersive-ar').catch((err) => {
      status.textContent = `AR: ${err.message}`;
    }));
  }
  document.getElementById('control').addEventListener('click', () => {
    if (connection.role === 'control') connection.release();
    else connection.requestControl();
  });
}

main().catch((err) => {
  document.getElementById('connection').textContent = `error: ${err.message}`;
  throw err;
});
