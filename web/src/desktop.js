// Desktop mode: keyboard, mouse and a standard gamepad move two virtual hands (robot frame)
// with the same clutch semantics as the VR controllers.
//
//   right hand   hold Space = trigger (end-effector clutch); W/S ±x, A/D ±y, R/F ±z by one step
//                per key press (auto-repeat moves on; Alt = 1 mm steps); Q/E turn it ±5° about z
//   left hand    hold L = trigger (null-space clutch with the selected group);
//                Z/X twist it −/+30° about its x axis (the twist sets the direction)
//   groups       keys 1–4 or the buttons; 0 or Escape deselects
//   C            puts both virtual hands back at their start
//   gamepad      left stick x/y and right stick y move the right hand, RT/LT the two triggers,
//                LB/RB twist the left hand, A cycles the groups
import * as THREE from 'three';

const STEP = 0.01; // m per key press
const FINE_STEP = 0.001;
const TWIST_STEP = (30 * Math.PI) / 180; // beyond the core's 15° dead band
const TURN_STEP = (5 * Math.PI) / 180;
const RIGHT_HOME = [0.5, -0.3, 1.0];
const LEFT_HOME = [0.5, 0.3, 1.0];

function quatAbout(axis, angle) {
  return new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(...axis), angle);
}

export class Desktop {
  constructor(panel) {
    this.panel = panel;
    this.reset();
    this.rightTrigger = 0;
    this.leftTrigger = 0;
    this.gamepadIndex = null;
    this.lastButtons = [];
    window.addEventListener('keydown', (e) => this.key(e, true));
    window.addEventListener('keyup', (e) => this.key(e, false));
    window.addEventListener('blur', () => {
      this.rightTrigger = 0;
      this.leftTrigger = 0;
    });
    window.addEventListener('gamepadconnected', (e) => {
      this.gamepadIndex = e.gamepad.index;
    });
  }

  reset() {
    this.right = new THREE.Vector3(...RIGHT_HOME);
    this.rightQ = new THREE.Quaternion();
    this.left = new THREE.Vector3(...LEFT_HOME);
    this.twist = 0;
  }

  key(e, down) {
    if (e.target && (e.target.tagName === 'INPUT' || e.target.tagName === 'TEXTAREA')) return;
    const step = e.altKey ? FINE_STEP : STEP;
    const k = e.code;
    if (k === 'Space') {
      this.rightTrigger = down ? 1 : 0;
      e.preventDefault();
      return;
    }
    if (k === 'KeyL') {
      this.leftTrigger = down ? 1 : 0;
      return;
    }
    if (!down) return;
    const moves = { KeyW: [step, 0, 0], KeyS: [-step, 0, 0], KeyA: [0, step, 0], KeyD: [0, -step, 0], KeyR: [0, 0, step], KeyF: [0, 0, -step] };
    if (moves[k]) {
      this.right.add(new THREE.Vector3(...moves[k]));
      e.preventDefault();
    } else if (k === 'KeyQ' || k === 'KeyE') {
      this.rightQ.premultiply(quatAbout([0, 0, 1], k === 'KeyQ' ? TURN_STEP : -TURN_STEP));
    } else if (k === 'KeyZ') {
      this.twist -= TWIST_STEP;
    } else if (k === 'KeyX') {
      this.twist += TWIST_STEP;
    } else if (/^Digit[1-9]$/.test(k)) {
      const g = Number(k.slice(5)) - 1;
      if (g < this.panel.groups.length) this.panel.select(g);
    } else if (k === 'Digit0' || k === 'Escape') {
      this.panel.select(null);
    } else if (k === 'KeyC') {
      this.reset();
    }
  }

  /** Reads a standard gamepad (if any) for one period of `dt` seconds. */
  pollGamepad(dt) {
    const pads = navigator.getGamepads ? navigator.getGamepads() : [];
    const pad = this.gamepadIndex != null ? pads[this.gamepadIndex] : [...pads].find((p) => p);
    if (!pad || pad.mapping !== 'standard') return;
    const dead = (v) => (Math.abs(v) < 0.15 ? 0 : v);
    const speed = 0.15; // m/s at full stick
    this.right.x += -dead(pad.axes[1]) * speed * dt;
    this.right.y += -dead(pad.axes[0]) * speed * dt;
    this.right.z += -dead(pad.axes[3]) * speed * dt;
    this.rightTrigger = pad.buttons[7]?.value ?? 0;
    this.leftTrigger = pad.buttons[6]?.value ?? 0;
    const pressed = pad.buttons.map((b) => b.pressed);
    const edge = (i) => pressed[i] && !this.lastButtons[i];
    if (edge(4)) this.twist -= TWIST_STEP;
    if (edge(5)) this.twist += TWIST_STEP;
    if (edge(0)) {
      const n = this.panel.groups.length;
      const next = this.panel.selected == null ? 0 : this.panel.selected + 1;
      this.panel.select(next >= n ? null : next);
    }
    this.lastButtons = pressed;
  }

  /** The operator input of this period. */
  input() {
    const lq = quatAbout([1, 0, 0], this.twist);
    return {
      right: {
        position: this.right.toArray(),
        orientation: [this.rightQ.x, this.rightQ.y, this.rightQ.z, this.rightQ.w],
        trigger: this.rightTrigger,
        grip: 0,
      },
      left: {
        position: this.left.toArray(),
        orientation: [lq.x, lq.y, lq.z, lq.w],
        trigger: this.leftTrigger,
        grip: 0,
      },
      group: this.panel.selected,
    };
  }
}
