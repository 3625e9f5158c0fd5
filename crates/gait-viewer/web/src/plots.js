// Commanded (dashed) against actual (solid) vx, vy, ωz and base height over
// the last seconds, on a 2D canvas.

const SERIES = [
  { name: "vx m/s", index: 0, range: [-1.2, 2.2] },
  { name: "vy m/s", index: 1, range: [-1, 1] },
  { name: "ωz rad/s", index: 2, range: [-1.8, 1.8] },
  { name: "height m", index: 3, range: [0, 0.6] },
];

export class Plots {
  constructor(canvas, seconds) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.seconds = seconds;
    this.samples = [];
  }

  push(t, command, actual) {
    if (this.samples.length && t < this.samples[this.samples.length - 1].t) this.samples = []; // reset or replay loop
    this.samples.push({ t, command, actual });
    while (this.samples.length && this.samples[0].t < t - this.seconds) this.samples.shift();
  }

  draw() {
    const { ctx, canvas } = this;
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    const w = canvas.width / 2;
    const h = canvas.height / 2;
    const end = this.samples.length ? this.samples[this.samples.length - 1].t : 0;
    SERIES.forEach((s, k) => {
      const x0 = (k % 2) * w + 6;
      const y0 = Math.floor(k / 2) * h + 4;
      const pw = w - 12;
      const ph = h - 8;
      ctx.strokeStyle = "#4a525c";
      ctx.lineWidth = 1;
      ctx.setLineDash([]);
      ctx.strokeRect(x0, y0, pw, ph);
      const [lo, hi] = s.range;
      const y = (v) => y0 + ph - ((Math.min(hi, Math.max(lo, v)) - lo) / (hi - lo)) * ph;
      const x = (t) => x0 + pw - ((end - t) / this.seconds) * pw;
      ctx.strokeStyle = "#59606a";
      ctx.beginPath();
      ctx.moveTo(x0, y(0));
      ctx.lineTo(x0 + pw, y(0));
      ctx.stroke();
      for (const [key, color, dash] of [["command", "#ffd479", [5, 4]], ["actual", "#7cc4ff", []]]) {
        ctx.strokeStyle = color;
        ctx.lineWidth = 1.6;
        ctx.setLineDash(dash);
        ctx.beginPath();
        this.samples.forEach((p, i) => {
          const px = x(p.t);
          const py = y(p[key][s.index]);
          if (i === 0) ctx.moveTo(px, py);
          else ctx.lineTo(px, py);
        });
        ctx.stroke();
      }
      ctx.setLineDash([]);
      ctx.fillStyle = "#cfd6de";
      ctx.font = "11px system-ui, sans-serif";
      ctx.fillText(s.name, x0 + 4, y0 + 12);
    });
  }
}
