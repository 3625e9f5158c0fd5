// The seed's keys: held keys ramp the command towards the end of its range,
// releasing returns it to zero; one-shot keys send one message.

const RAMP = { vx: 1.5, vy: 1.2, wz: 2.0, height: 0.15 }; // per second
const AXES = {
  KeyW: ["vx", +1],
  KeyS: ["vx", -1],
  KeyA: ["vy", +1],
  KeyD: ["vy", -1],
  KeyQ: ["wz", +1],
  KeyE: ["wz", -1],
  KeyR: ["height", +1],
  KeyF: ["height", -1],
};

export class Keys {
  constructor(send, toggleHelp, toggleScan) {
    this.send = send;
    this.held = new Set();
    this.command = { vx: 0, vy: 0, wz: 0, height: 0.3 };
    this.ranges = { vx: [-1, 2], vy: [-0.8, 0.8], wz: [-1.5, 1.5], height: [0.22, 0.34] };
    this.paused = false;
    this.last = null;
    this.sent = "";
    this.lastSend = 0;
    window.addEventListener("keydown", (event) => {
      if (event.repeat) return;
      if (AXES[event.code]) {
        this.held.add(event.code);
        event.preventDefault();
        return;
      }
      switch (event.code) {
        case "KeyJ":
          send({ type: "jump" });
          break;
        case "KeyP":
          send({ type: "push" });
          break;
        case "Space":
          this.paused = !this.paused;
          send({ type: "pause", paused: this.paused });
          event.preventDefault();
          break;
        case "Backspace":
          send({ type: "reset" });
          event.preventDefault();
          break;
        case "KeyH":
          toggleHelp();
          break;
        case "KeyG":
          toggleScan();
          break;
        default:
          return;
      }
    });
    window.addEventListener("keyup", (event) => this.held.delete(event.code));
    window.addEventListener("blur", () => this.held.clear());
  }

  setModel(model) {
    this.ranges = model.ranges;
    this.command.height = model.nominal_height;
  }

  /// Called every animation frame with the time in seconds.
  update(now) {
    const dt = this.last === null ? 0 : Math.min(0.1, now - this.last);
    this.last = now;
    for (const axis of ["vx", "vy", "wz", "height"]) {
      let push = 0;
      for (const [code, [a, sign]] of Object.entries(AXES)) {
        if (a === axis && this.held.has(code)) push += sign;
      }
      const [lo, hi] = this.ranges[axis];
      let x = this.command[axis];
      if (push !== 0) {
        x += push * RAMP[axis] * dt;
      } else if (axis !== "height") {
        // Back to zero, twice as fast as it ramped up.
        const step = 2 * RAMP[axis] * dt;
        x = Math.abs(x) <= step ? 0 : x - Math.sign(x) * step;
      }
      this.command[axis] = Math.min(hi, Math.max(lo, x));
    }
    const c = this.command;
    const text = [c.vx, c.vy, c.wz, c.height].map((x) => x.toFixed(3)).join(",");
    // Send changes, at most 30 times a second, and the same command again
    // every half second (a server restart or a lost message heals).
    const stale = now - this.lastSend > 0.5;
    if ((text !== this.sent && now - this.lastSend > 1 / 30) || stale) {
      this.sent = text;
      this.lastSend = now;
      this.send({ type: "command", vx: c.vx, vy: c.vy, wz: c.wz, height: c.height });
    }
  }
}
