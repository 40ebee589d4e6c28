// The joint interface of thesis Fig. 3: one bar per joint between its limits (green ok, red at a
// limit, magenta at a singularity), the joint-group buttons with their hint arrows, and the
// status line (mode, why the arm stopped, latency). Drawn twice from the same data: as DOM for
// the desktop, and on a canvas texture that floats above the left controller in VR.
import * as THREE from 'three';

const COLORS = { green: '#2fbf4f', red: '#e03131', magenta: '#d633d6' };
// Status texts come from the server (`welcome.statuses`, built from Rust's StatusCode::describe):
// the page keeps no copy of them.
let statusText = {};

export function setStatusTexts(table) {
  statusText = table ?? {};
}

export function describeStatus(status, joint, names) {
  const base = statusText[status] ?? status.replaceAll('_', ' ');
  return joint != null && names[joint] ? `${base} (${names[joint]})` : base;
}

export class Panel {
  constructor(root, onGroup) {
    this.root = root;
    this.onGroup = onGroup;
    this.names = [];
    this.groups = [];
    this.selected = null;
    this.hover = null;
    this.data = null;
    this.banner = null;
    this.note = null;
    this.canvas = document.createElement('canvas');
    this.canvas.width = 512;
    this.canvas.height = 420;
    this.texture = new THREE.CanvasTexture(this.canvas);
    this.texture.colorSpace = THREE.SRGBColorSpace;
    this.mesh = new THREE.Mesh(
      new THREE.PlaneGeometry(0.24, (0.24 * 420) / 512),
      new THREE.MeshBasicMaterial({ map: this.texture, transparent: true, side: THREE.DoubleSide }),
    );
    this.mesh.name = 'joint-panel';
  }

  /** Builds the DOM for a robot: joint names, limits (rad), groups (0-based joint lists). */
  setup(names, lower, upper, groups) {
    this.names = names;
    this.groups = groups;
    this.lower = lower;
    this.upper = upper;
    this.root.innerHTML = '';
    const bars = document.createElement('div');
    bars.className = 'bars';
    names.forEach((name, i) => {
      const row = document.createElement('div');
      row.className = 'bar-row';
      row.innerHTML = `<span class="joint">${name}</span><span class="limit">${Math.round((lower[i] * 180) / Math.PI)}°</span>`
        + `<div class="bar" data-joint="${i}"><div class="fill"></div></div>`
        + `<span class="limit">${Math.round((upper[i] * 180) / Math.PI)}°</span><span class="angle">—</span>`;
      bars.appendChild(row);
    });
    const buttons = document.createElement('div');
    buttons.className = 'groups';
    groups.forEach((joints, g) => {
      const b = document.createElement('button');
      b.className = 'group';
      b.dataset.group = String(g);
      b.innerHTML = `<span class="hint hint-minus">⟲</span> group ${g + 1} <small>(${joints.map((j) => names[j]).join(' ')})</small> <span class="hint hint-plus">⟳</span>`;
      b.addEventListener('click', () => this.select(this.selected === g ? null : g));
      buttons.appendChild(b);
    });
    const status = document.createElement('div');
    status.className = 'status';
    status.innerHTML = '<div><b>mode</b> <span id="mode">—</span></div><div><b>status</b> <span id="status">—</span></div>'
      + '<div><b>input → state</b> <span id="latency">—</span></div><div><b>control</b> <span id="role">—</span></div>';
    this.root.append(status, bars, buttons);
    this.draw();
  }

  select(group) {
    this.selected = group;
    this.root.querySelectorAll('button.group').forEach((b) => {
      b.classList.toggle('selected', Number(b.dataset.group) === group);
    });
    this.onGroup(group);
    this.draw();
  }

  /** Updates from a state frame (with its feedback) and the measured latency. */
  update(state, latencyMs, role) {
    this.data = { state, latencyMs, role };
    const f = state.feedback;
    const rows = this.root.querySelectorAll('.bar');
    rows.forEach((bar, i) => {
      const fill = bar.querySelector('.fill');
      const n = f ? f.normalized[i] : 0.5;
      const color = f ? f.colors[i] : 'green';
      fill.style.width = `${Math.max(0, Math.min(1, n)) * 100}%`;
      fill.style.background = COLORS[color] ?? COLORS.green;
      bar.dataset.color = color;
      bar.dataset.status = f ? f.joint_status[i] : 'ok';
      const angle = bar.parentElement.querySelector('.angle');
      angle.textContent = `${((state.q[i] * 180) / Math.PI).toFixed(1)}°`;
    });
    this.root.querySelectorAll('button.group').forEach((b) => {
      const g = Number(b.dataset.group);
      const hint = f ? f.hints[g] ?? 0 : 0;
      b.querySelector('.hint-minus').classList.toggle('on', hint < 0);
      b.querySelector('.hint-plus').classList.toggle('on', hint > 0);
    });
    const q = (sel) => this.root.querySelector(sel);
    q('#mode').textContent = state.mode.replace('_', '-');
    const auto = state.posture ? ' · automatic posture' : '';
    const cl = state.clearance;
    const clearance =
      cl?.closest && cl.state !== 'clear' ? ` · ${(cl.closest.distance * 1000).toFixed(0)} mm clearance` : '';
    const r = state.robot;
    const robot = r
      ? ` · robot ${r.session.replaceAll('_', ' ')}, quality ${r.quality}${r.safety_stop ? ', SAFETY STOP' : ''}${r.drives_active ? '' : ', drives off'}`
      : '';
    q('#status').textContent = describeStatus(state.status, state.status_joint, this.names) + auto + clearance + robot;
    q('#status').dataset.status = state.status;
    q('#latency').textContent = latencyMs == null ? '—' : `${latencyMs.toFixed(1)} ms`;
    q('#role').textContent = role;
    this.draw();
  }

  /** An instruction line on the VR panel (null: none), e.g. the AR registration's next step. */
  setNote(text) {
    if (text === this.note) return;
    this.note = text;
    this.draw();
  }

  /** A warning across the VR panel (null: none), e.g. the connection is lost. */
  setBanner(text) {
    if (text === this.banner) return;
    this.banner = text;
    this.root.classList.toggle('lost', text != null);
    this.draw();
  }

  /** Which group button (or null) is at texture coordinates (u, v) of the VR panel. */
  buttonAt(uv) {
    const x = uv.x * this.canvas.width;
    const y = (1 - uv.y) * this.canvas.height;
    for (let g = 0; g < this.groups.length; g += 1) {
      const r = this.buttonRect(g);
      if (x >= r.x && x <= r.x + r.w && y >= r.y && y <= r.y + r.h) return g;
    }
    return null;
  }

  buttonRect(g) {
    const w = (this.canvas.width - 20) / Math.max(1, this.groups.length);
    return { x: 10 + g * w, y: 336, w: w - 8, h: 70 };
  }

  /** The VR panel's drawing. */
  draw() {
    const c = this.canvas.getContext('2d');
    c.fillStyle = 'rgba(20,22,28,0.88)';
    c.fillRect(0, 0, this.canvas.width, this.canvas.height);
    c.font = '20px sans-serif';
    c.fillStyle = '#fff';
    const s = this.data?.state;
    c.fillText(s ? `${s.mode.replace('_', '-')} · ${describeStatus(s.status, s.status_joint, this.names)}` : 'connecting…', 10, 26);
    const f = s?.feedback;
    this.names.forEach((name, i) => {
      const y = 44 + i * 35;
      c.fillStyle = '#ccc';
      c.fillText(name, 10, y + 20);
      c.fillStyle = '#444';
      c.fillRect(60, y, 440, 26);
      const n = f ? Math.max(0, Math.min(1, f.normalized[i])) : 0.5;
      c.fillStyle = COLORS[f ? f.colors[i] : 'green'];
      c.fillRect(60, y, 440 * n, 26);
      // The angle, and the limits at the bar's ends, in degrees.
      const deg = (v) => `${Math.round((v * 180) / Math.PI)}°`;
      c.font = '15px sans-serif';
      c.fillStyle = '#fff';
      if (this.lower?.[i] != null) {
        c.fillText(deg(this.lower[i]), 64, y + 19);
        const hi = deg(this.upper[i]);
        c.fillText(hi, 496 - c.measureText(hi).width, y + 19);
      }
      if (s?.q?.[i] != null) {
        const angle = `${((s.q[i] * 180) / Math.PI).toFixed(1)}°`;
        c.font = 'bold 17px sans-serif';
        c.fillText(angle, 280 - c.measureText(angle).width / 2, y + 20);
      }
      c.font = '20px sans-serif';
    });
    // The robot's FRI session and the clearance, when there are such things.
    const extra = [];
    const r0 = s?.robot;
    if (r0) extra.push(`robot ${r0.session.replaceAll('_', ' ')} · ${r0.quality}${r0.safety_stop ? ' · SAFETY STOP' : ''}${r0.drives_active ? '' : ' · drives off'}`);
    const cl = s?.clearance;
    if (cl?.closest) extra.push(`clearance ${(cl.closest.distance * 1000).toFixed(0)} mm${cl.state !== 'clear' ? ` (${cl.state})` : ''}`);
    if (this.note) {
      c.font = 'bold 17px sans-serif';
      c.fillStyle = '#7fc4ff';
      c.fillText(this.note, 10, 318, this.canvas.width - 20);
      c.font = '20px sans-serif';
    } else if (extra.length) {
      c.font = '17px sans-serif';
      c.fillStyle = cl && cl.state !== 'clear' ? '#ffb000' : '#ccc';
      c.fillText(extra.join(' · '), 10, 318);
      c.font = '20px sans-serif';
    }
    this.groups.forEach((joints, g) => {
      const r = this.buttonRect(g);
      c.fillStyle = this.selected === g ? '#3b7bdb' : this.hover === g ? '#555' : '#333';
      c.fillRect(r.x, r.y, r.w, r.h);
      c.fillStyle = '#fff';
      c.fillText(`G${g + 1}`, r.x + 10, r.y + 30);
      const hint = f ? f.hints[g] ?? 0 : 0;
      if (hint !== 0) c.fillText(hint > 0 ? '⟳' : '⟲', r.x + r.w - 30, r.y + 30);
      c.font = 'bold 18px sans-serif';
      c.fillText(joints.map((j) => this.names[j]).join(' '), r.x + 10, r.y + 60);
      c.font = '20px sans-serif';
    });
    if (this.data?.latencyMs != null) {
      c.fillStyle = '#aaa';
      c.fillText(`${this.data.latencyMs.toFixed(0)} ms`, 420, 26);
    }
    if (this.banner) {
      // Over everything else: the last state shown beneath it is not the arm's.
      c.fillStyle = 'rgba(200,20,20,0.92)';
      c.fillRect(0, 0, this.canvas.width, 150);
      c.fillStyle = '#fff';
      c.font = 'bold 26px sans-serif';
      const words = this.banner.split(' ');
      let line = '';
      let y = 40;
      for (const w of words) {
        if (c.measureText(`${line} ${w}`).width > this.canvas.width - 24 && line) {
          c.fillText(line, 12, y);
          y += 32;
          line = w;
        } else {
          line = line ? `${line} ${w}` : w;
        }
      }
      c.fillText(line, 12, y);
      c.font = '20px sans-serif';
    }
    this.texture.needsUpdate = true;
  }
}
