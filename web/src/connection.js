// The WebSocket link to the selfmotion gateway: sends operator inputs with increasing sequence
// numbers, receives state frames, and measures the input → state round trip from the gateway's
// acknowledgements.

export class Connection extends EventTarget {
  constructor(url) {
    super();
    this.url = url;
    this.seq = 0;
    this.sent = new Map(); // seq → performance.now() at sending
    this.latency = null; // ms, smoothed
    this.latencyLast = null;
    this.role = 'none';
    this.welcome = null;
    this.state = null;
    this.errors = [];
    this.open = false;
    this.connect();
  }

  connect() {
    this.ws = new WebSocket(this.url);
    this.ws.addEventListener('open', () => {
      this.open = true;
      this.ws.send(JSON.stringify({ type: 'hello', role: 'control' }));
      this.dispatchEvent(new Event('open'));
    });
    this.ws.addEventListener('close', (e) => {
      this.open = false;
      this.role = 'none';
      this.dispatchEvent(new CustomEvent('close', { detail: { code: e.code, reason: e.reason } }));
    });
    this.ws.addEventListener('message', (e) => this.receive(e.data));
  }

  receive(text) {
    let msg;
    try {
      msg = JSON.parse(text);
    } catch {
      return;
    }
    switch (msg.type) {
      case 'welcome':
        this.welcome = msg;
        this.role = msg.role;
        this.dispatchEvent(new CustomEvent('welcome', { detail: msg }));
        break;
      case 'control':
        this.role = msg.role;
        this.dispatchEvent(new CustomEvent('role', { detail: msg }));
        break;
      case 'state': {
        if (msg.ack != null && this.sent.has(msg.ack)) {
          const rtt = performance.now() - this.sent.get(msg.ack);
          this.latencyLast = rtt;
          this.latency = this.latency == null ? rtt : 0.9 * this.latency + 0.1 * rtt;
          for (const k of this.sent.keys()) if (k <= msg.ack) this.sent.delete(k);
        }
        this.state = msg;
        this.dispatchEvent(new CustomEvent('state', { detail: msg }));
        break;
      }
      case 'error':
        this.errors.push(msg);
        if (this.errors.length > 50) this.errors.shift();
        this.dispatchEvent(new CustomEvent('error', { detail: msg }));
        break;
      default:
        break;
    }
  }

  /** Asks for control (the gateway grants it if nobody else holds it). */
  requestControl() {
    if (this.open) this.ws.send(JSON.stringify({ type: 'hello', role: 'control' }));
  }

  /** Gives control back. */
  release() {
    if (this.open) this.ws.send(JSON.stringify({ type: 'release' }));
  }

  /** Sends one operator input; hands are {position:[3], orientation:[4], trigger, grip} or null. */
  send(right, left, group) {
    if (!this.open || this.role !== 'control') return null;
    this.seq += 1;
    this.sent.set(this.seq, performance.now());
    if (this.sent.size > 512) this.sent.delete(this.sent.keys().next().value);
    this.ws.send(JSON.stringify({ type: 'input', seq: this.seq, right, left, group }));
    return this.seq;
  }
}
