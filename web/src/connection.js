// The WebSocket link to the selfmotion gateway: sends operator inputs with increasing sequence
// numbers, receives state frames, and measures the input → state round trip from the gateway's
// acknowledgements.
//
// The link is trusted only while it is live: open, in control, and a state arrived within
// STALE_MS. Otherwise its `status` is 'connecting', 'lost' (the socket closed; it reconnects with
// backoff) or 'stale' (open, but no state: the server behind the gateway is gone) and nothing is
// sent. After the link was not live, a hand's clutch counts only once its trigger has been seen
// released: a trigger held through a drop never engages the arm on reconnecting.

/** A state older than this, ms, means the server is gone. */
export const STALE_MS = 1000;
/** Reconnect delays, ms: doubling from the first, capped at the last. */
export const BACKOFF_MS = [250, 5000];
/** A trigger below this counts as released. */
const RELEASED = 0.1;

export class Connection extends EventTarget {
  constructor(url) {
    super();
    this.url = url;
    this.seq = 0;
    this.sent = new Map(); // seq → performance.now() at sending
    this.latency = null; // ms, smoothed
    this.latencyLast = null;
    // performance.now() when the input a state acknowledges was sent (for "→ drawn" latency).
    this.ackSentAt = null;
    this.role = 'none';
    this.welcome = null;
    this.state = null;
    this.stateAt = -Infinity; // performance.now() of the last state
    this.errors = [];
    this.open = false;
    this.status = 'connecting';
    this.reconnects = 0;
    this.closing = false; // inside the socket's close handler
    this.lostBy = null; // 'close' | 'watchdog': what last declared the link lost
    this.retryIn = null; // ms until the next attempt, while lost
    this.delay = BACKOFF_MS[0];
    // Per hand: whether its trigger was seen released since the link was last not live.
    this.armed = { left: false, right: false };
    this.connect();
    this.watchdog = setInterval(() => this.updateStatus(), 50);
  }

  connect() {
    this.ws = new WebSocket(this.url);
    this.ws.addEventListener('open', () => {
      this.open = true;
      this.delay = BACKOFF_MS[0];
      this.ws.send(JSON.stringify({ type: 'hello', role: 'control' }));
      this.dispatchEvent(new Event('open'));
      this.updateStatus();
    });
    this.ws.addEventListener('close', (e) => {
      const wasOpen = this.open;
      this.open = false;
      this.role = 'none';
      this.closing = true;
      this.updateStatus();
      this.closing = false;
      this.retryIn = this.delay;
      setTimeout(() => {
        this.retryIn = null;
        this.reconnects += 1;
        this.connect();
      }, this.delay);
      this.delay = Math.min(BACKOFF_MS[1], this.delay * 2);
      if (wasOpen) this.dispatchEvent(new CustomEvent('close', { detail: { code: e.code, reason: e.reason } }));
    });
    this.ws.addEventListener('message', (e) => this.receive(e.data));
  }

  /** Whether inputs may be sent: open, in control, and the server's states are fresh. */
  live() {
    return this.open && this.role === 'control' && performance.now() - this.stateAt < STALE_MS;
  }

  updateStatus() {
    let status;
    if (this.live()) status = 'connected';
    else if (!this.open) status = this.reconnects > 0 || this.state ? 'lost' : 'connecting';
    else if (this.state && performance.now() - this.stateAt >= STALE_MS) status = 'stale';
    else status = this.role === 'control' || this.role === 'none' ? 'connecting' : 'watching';
    if (status !== 'connected') this.armed = { left: false, right: false };
    if (status !== this.status) {
      const previous = this.status;
      this.status = status;
      // How long the last state had been on screen when the link was declared lost (the drawn
      // arm was stale for that long; the banner follows on the next frame).
      if (previous === 'connected' && (status === 'lost' || status === 'stale')) {
        this.lostAfterMs = performance.now() - this.stateAt;
      }
      // What declared the link lost: the socket's close event itself ('close'), or the 50 ms
      // watchdog noticing later ('watchdog').
      if (status === 'lost') this.lostBy = this.closing ? 'close' : 'watchdog';
      this.dispatchEvent(new CustomEvent('status', { detail: { status, previous } }));
    }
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
          this.ackSentAt = this.sent.get(msg.ack);
          const rtt = performance.now() - this.ackSentAt;
          this.latencyLast = rtt;
          this.latency = this.latency == null ? rtt : 0.9 * this.latency + 0.1 * rtt;
          for (const k of this.sent.keys()) if (k <= msg.ack) this.sent.delete(k);
        }
        this.state = msg;
        this.stateAt = performance.now();
        this.updateStatus();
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

  /** A hand as sent: its trigger forced to 0 until it has been seen released while live. */
  guard(name, hand) {
    if (!hand) return hand;
    if ((hand.trigger ?? 0) < RELEASED) this.armed[name] = true;
    return this.armed[name] ? hand : { ...hand, trigger: 0 };
  }

  /** Sends one operator input; hands are {position:[3], orientation:[4], trigger, grip} or null.
   * Returns the sequence number, or null when the link is not live (nothing is sent). */
  send(right, left, group) {
    this.updateStatus();
    if (!this.live()) return null;
    this.seq += 1;
    this.sent.set(this.seq, performance.now());
    if (this.sent.size > 512) this.sent.delete(this.sent.keys().next().value);
    const r = this.guard('right', right);
    const l = this.guard('left', left);
    this.ws.send(JSON.stringify({ type: 'input', seq: this.seq, right: r, left: l, group }));
    return this.seq;
  }
}
