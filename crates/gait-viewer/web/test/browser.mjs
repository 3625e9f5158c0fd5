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
// A wait for something the simulation does (a key's effect, a push): generous,
// because on a loaded machine (CI beside a training run) the viewer steps its
// robots slower than real time; a 5 s wait once timed out there on a push.
const SIM_WAIT = { timeout: 30000 };

async function startGait(extra = []) {
  const child = spawn(gaitBin, ["play", "--port", "0", ...extra], { stdio: ["ignore", "pipe", "inherit"] });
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
const children = [child];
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
  await page.waitForFunction(() => window.gait.frame.envs[0].command[0] === 0, null, SIM_WAIT);
  console.log("ok: releasing W returned the command to 0");

  // J: the jump state machine leaves idle.
  await page.keyboard.press("KeyJ");
  await page.waitForFunction(() => window.gait.frame.envs[0].jump !== "idle", null, SIM_WAIT);
  check(true, `J started a jump (${(await state()).envs[0].jump})`);

  // P: a sideways push (1 m/s) changes the base's sideways velocity. After
  // the jump has landed, so that the push meets a robot on its feet; a
  // frame can miss a kick that the feet damp within a few steps, so up to
  // three presses, each given 10 s (a CI run once saw none of one press).
  await page.waitForFunction(() => window.gait.frame.envs[0].jump === "idle", null, SIM_WAIT);
  let pushed = 0;
  for (let press = 1; press <= 3 && !pushed; press++) {
    const vy0 = (await state()).envs[0].actual[1];
    await page.keyboard.press("KeyP");
    pushed = await page
      .waitForFunction((v) => Math.abs(window.gait.frame.envs[0].actual[1] - v) > 0.3, vy0, { timeout: 10000 })
      .then(() => press, () => 0);
  }
  check(pushed > 0, `P pushed the robot sideways (press ${pushed} of up to 3)`);

  // Malformed messages are rejected; the page keeps working.
  const dropped0 = (await state()).dropped;
  await page.evaluate(() => {
    const s = window.gait.socket;
    s.send("not json");
    s.send(JSON.stringify({ type: "teleport" }));
    s.send(JSON.stringify({ type: "command", vx: "fast", vy: 0, wz: 0 }));
    s.send("x".repeat(10000));
  });
  await page.waitForFunction((d) => window.gait.frame.dropped >= d + 4, dropped0, SIM_WAIT);
  check((await page.evaluate(() => window.gait.rejected)) >= 4, "the server rejected 4 malformed messages");
  await page.keyboard.down("KeyS");
  await sleep(800);
  const back = await state();
  await page.keyboard.up("KeyS");
  check(back.envs[0].command[0] < -0.3, `S still drives the command after them (vx ${back.envs[0].command[0]})`);
  check(errors.length === 0, `no errors on the page ${errors.join("; ")}`);
  check(
    (await page.evaluate(() => window.gait.terrain)) === null && back.envs[0].scan === null,
    "on the plane: no terrain mesh and no scan",
  );
  const frames = await page.evaluate(() => window.gait.frames);
  console.log(`the page received ${frames} frames`);

  // On terrain: `gait play --terrain stairs_up:0.6`, the pretrained policy.
  const ground = await startGait(["--terrain", "stairs_up:0.6"]);
  children.push(ground.child);
  const ready = () =>
    page.waitForFunction(() => window.gait && window.gait.terrain && window.gait.frames > 5 && window.gait.rendered > 3, null, {
      timeout: 60000,
    });
  await page.goto(`${ground.url}?light=1&robot=0&scan=0`);
  await ready();
  await sleep(500);
  const bare = await page.screenshot();
  const t = await page.evaluate(() => ({ mesh: window.gait.terrain, model: window.gait.model.terrain }));
  const { rows, cols } = t.model;
  check(
    t.mesh.vertices === rows * cols && t.mesh.triangles === 2 * (rows - 1) * (cols - 1),
    `the terrain mesh has a vertex per sample and two triangles per cell (${rows} × ${cols})`,
  );
  // 3 × 3 tiles of stairs up at difficulty 0.6: 5 + 0.6 · 18 = 15.8 cm steps,
  // eight down to each tile's platform (1.264 m, to the 5 mm quantum).
  check(
    Math.abs(t.mesh.range[0] + 8 * 0.158) <= 0.0025 && Math.abs(t.mesh.range[1]) < 1e-6,
    `its heights span the stairs (${t.mesh.range.map((x) => x.toFixed(3)).join(" to ")} m)`,
  );
  const terrainStats = await pixels(page, [bare, empty]);
  check(terrainStats.differ > 0.05, `the terrain shows: ${(terrainStats.differ * 100).toFixed(1)} % of pixels differ from the plane`);

  await page.goto(`${ground.url}?light=1&scan=1`);
  await ready();
  // Back to the start (the session has run since the server started, and a
  // policy standing still may drift), then read the scan.
  await page.keyboard.press("Backspace");
  const low = t.mesh.range[0];
  await page
    .waitForFunction(
      (low) => {
        const s = window.gait.frame.envs[0].scan;
        return s && s.filter((_, i) => i % 3 === 2).every((z) => Math.abs(z - low) < 1e-3);
      },
      low,
      SIM_WAIT,
    )
    .catch(() => {});
  const on = await state();
  const points = on.envs[0].scan;
  check(points.length === 3 * 187, `the frame carries the 17 × 11 scan points (${points.length / 3})`);
  // Standing on the centre platform (3 m across, as deep as the lowest
  // ground), the scan (1.6 × 1.0 m) reads the platform everywhere.
  const zs = points.filter((_, i) => i % 3 === 2);
  check(
    zs.every((z) => Math.abs(z - low) < 1e-3),
    `every scan point is on the platform (z ${Math.min(...zs)} to ${Math.max(...zs)})`,
  );
  check(await page.evaluate(() => window.gait.scanVisible), "the scan is shown (?scan=1)");
  await page.keyboard.press("Space");
  await page.waitForFunction(() => window.gait.frame.paused, null, SIM_WAIT);
  await sleep(400);
  const withScan = await page.screenshot();
  await page.keyboard.press("KeyG");
  check(!(await page.evaluate(() => window.gait.scanVisible)), "G hides the scan");
  await sleep(400);
  const withoutScan = await page.screenshot();
  const scanStats = await pixels(page, [withScan, withoutScan]);
  check(scanStats.differ > 0.001, `the scan points show: ${(scanStats.differ * 100).toFixed(2)} % of pixels differ`);
  await page.keyboard.press("Space");
  await page.waitForFunction(() => !window.gait.frame.paused, null, SIM_WAIT);

  // Teleoperation on terrain: W walks the robot off its platform.
  const x0 = (await state()).envs[0].bodies[0][0];
  await page.keyboard.down("KeyW");
  await page.waitForFunction((x) => window.gait.frame.envs[0].bodies[0][0] > x + 0.5, x0, SIM_WAIT);
  const walked = await state();
  await page.keyboard.up("KeyW");
  const dx = walked.envs[0].bodies[0][0] - x0;
  check(walked.envs[0].command[0] > 0.3, `W drives the robot on the stairs (${dx.toFixed(2)} m ahead)`);
  check(errors.length === 0, `no errors on the page ${errors.join("; ")}`);
} catch (e) {
  failed = true;
  console.error(e.stack || String(e));
} finally {
  await browser.close();
  children.forEach((c) => c.kill("SIGINT"));
}
process.exit(failed ? 1 : 0);
