// The page in a real browser: starts `gait play`, opens the page headless in
// Chromium, and checks what a person would see and do.
//
//     node test/browser.mjs PATH/TO/gait [SCREENSHOT.png]
//
// Run by crates/gait/tests/browser.rs. Chromium: /usr/bin/chromium (Debian's
// package) or $GAIT_CHROMIUM.
import { spawn } from "node:child_process";
import { writeFileSync } from "node:fs";
import { chromium } from "playwright-core";

const [gaitBin, screenshotPath] = process.argv.slice(2);
if (!gaitBin) {
  console.error("usage: node test/browser.mjs PATH/TO/gait [SCREENSHOT.png]");
  process.exit(2);
}

function check(ok, what) {
  if (!ok) throw new Error(`FAILED: ${what}`);
  console.log(`ok: ${what}`);
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function startGait() {
  const child = spawn(gaitBin, ["play", "--port", "0"], { stdio: ["ignore", "pipe", "inherit"] });
  const url = await new Promise((resolve, reject) => {
    let out = "";
    child.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/open (http:\/\/[0-9.:]+\/)/);
      if (m) resolve(m[1]);
    });
    child.on("exit", (code) => reject(new Error(`gait play exited (${code}): ${out}`)));
    setTimeout(() => reject(new Error(`gait play printed no address: ${out}`)), 30000);
  });
  return { child, url };
}

// Pixel statistics of PNG screenshots, decoded by the browser itself.
async function pixels(page, pngs) {
  return page.evaluate(async (images) => {
    const decode = async (b64) => {
      const img = new Image();
      img.src = `data:image/png;base64,${b64}`;
      await img.decode();
      const c = document.createElement("canvas");
      c.width = img.width;
      c.height = img.height;
      const ctx = c.getContext("2d");
      ctx.drawImage(img, 0, 0);
      return ctx.getImageData(0, 0, c.width, c.height).data;
    };
    const [a, b] = await Promise.all(images.map(decode));
    let distinct = new Set();
    let differ = 0;
    for (let i = 0; i < a.length; i += 4) {
      distinct.add((a[i] >> 3) * 1024 + (a[i + 1] >> 3) * 32 + (a[i + 2] >> 3));
      const d = Math.abs(a[i] - b[i]) + Math.abs(a[i + 1] - b[i + 1]) + Math.abs(a[i + 2] - b[i + 2]);
      if (d > 30) differ += 1;
    }
    return { colours: distinct.size, differ: differ / (a.length / 4) };
  }, pngs.map((p) => p.toString("base64")));
}

const { child, url } = await startGait();
const browser = await chromium.launch({
  executablePath: process.env.GAIT_CHROMIUM || "/usr/bin/chromium",
  args: [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
  ],
});
let failed = false;
try {
  const page = await browser.newPage({ viewport: { width: 800, height: 600 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));

  // The empty scene first (robots hidden), then the robot.
  await page.goto(`${url}?light=1&robot=0`);
  await page.waitForFunction(() => window.gait && window.gait.frames > 5 && window.gait.rendered > 3, null, { timeout: 60000 });
  await sleep(500);
  const empty = await page.screenshot();

  await page.goto(`${url}?light=1`);
  await page.waitForFunction(() => window.gait && window.gait.frames > 5 && window.gait.rendered > 3, null, { timeout: 60000 });
  await sleep(500);
  const shot = await page.screenshot();
  if (screenshotPath) writeFileSync(screenshotPath, shot);
  const stats = await pixels(page, [shot, empty]);
  check(stats.colours > 20, `the canvas is not blank (${stats.colours} distinct colours)`);
  check(stats.differ > 0.005, `the robot shows: ${(stats.differ * 100).toFixed(1)} % of pixels differ from the empty scene`);

  const state = () => page.evaluate(() => window.gait.frame);
  const before = await state();

  // The foot read-outs follow the robot's feet: one dot and one name each.
  const feet = await page.evaluate(() => ({
    dots: document.querySelectorAll("#feet .dot").length,
    names: document.getElementById("foot-names").textContent,
    model: window.gait.model.feet.length,
  }));
  check(feet.dots === feet.model && feet.model === before.envs[0].contacts.length, `one contact dot per foot (${feet.dots})`);
  check(feet.names === "FL FR RL RR", `the feet are named from the robot file (${feet.names})`);
  check(before.envs[0].command[0] === 0, "commanded vx starts at 0");

  // W held: the commanded vx (as the server reports it) rises.
  await page.keyboard.down("KeyW");
  await sleep(1200);
  const held = await state();
  await page.keyboard.up("KeyW");
  check(held.envs[0].command[0] > 0.5, `holding W raised the commanded vx to ${held.envs[0].command[0]}`);
  check(held.t > before.t + 0.5, `the simulation runs (t ${before.t} → ${held.t})`);
  const moved = held.envs[0].bodies.some((p, b) =>
    p.some((x, k) => Math.abs(x - before.envs[0].bodies[b][k]) > 1e-4),
  );
  check(moved, "the robot's poses changed between frames");
  await page.waitForFunction(() => window.gait.frame.envs[0].command[0] === 0, null, { timeout: 5000 });
  console.log("ok: releasing W returned the command to 0");

  // J: the jump state machine leaves idle.
  await page.keyboard.press("KeyJ");
  await page.waitForFunction(() => window.gait.frame.envs[0].jump !== "idle", null, { timeout: 5000 });
  check(true, `J started a jump (${(await state()).envs[0].jump})`);

  // P: a sideways push moves the base.
  const y0 = (await state()).envs[0].actual[1];
  await page.keyboard.press("KeyP");
  await page.waitForFunction((v) => Math.abs(window.gait.frame.envs[0].actual[1] - v) > 0.3, y0, { timeout: 5000 });
  check(true, "P pushed the robot sideways");

  // Malformed messages are rejected; the page keeps working.
  const dropped0 = (await state()).dropped;
  await page.evaluate(() => {
    const s = window.gait.socket;
    s.send("not json");
    s.send(JSON.stringify({ type: "teleport" }));
    s.send(JSON.stringify({ type: "command", vx: "fast", vy: 0, wz: 0 }));
    s.send("x".repeat(10000));
  });
  await page.waitForFunction((d) => window.gait.frame.dropped >= d + 4, dropped0, { timeout: 5000 });
  check((await page.evaluate(() => window.gait.rejected)) >= 4, "the server rejected 4 malformed messages");
  await page.keyboard.down("KeyS");
  await sleep(800);
  const back = await state();
  await page.keyboard.up("KeyS");
  check(back.envs[0].command[0] < -0.3, `S still drives the command after them (vx ${back.envs[0].command[0]})`);
  check(errors.length === 0, `no errors on the page ${errors.join("; ")}`);
  const frames = await page.evaluate(() => window.gait.frames);
  console.log(`the page received ${frames} frames`);
} catch (e) {
  failed = true;
  console.error(e.stack || String(e));
} finally {
  await browser.close();
  child.kill("SIGINT");
}
process.exit(failed ? 1 : 0);
