// The page of `gait play`: draws the robots the server simulates, sends the
// keys and mouse as commands, plots commanded against actual motion.
// Query options: ?light=1 (no shadows or antialiasing, 10 fps: for software
// rendering in tests), ?robot=0 (hide the robots: an empty scene),
// ?scan=0 or 1 (hide or show the height scan; default: shown when the
// policy reads it).
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { ColladaLoader } from "three/addons/loaders/ColladaLoader.js";
import { STLLoader } from "three/addons/loaders/STLLoader.js";
import { OBJLoader } from "three/addons/loaders/OBJLoader.js";
import { Plots } from "./plots.js";
import { Keys } from "./keys.js";
import { terrainMesh, ScanPoints } from "./terrain.js";

const params = new URLSearchParams(location.search);
const light = params.get("light") === "1";
const showRobot = params.get("robot") !== "0";
const scanParam = params.get("scan");

THREE.Object3D.DEFAULT_UP.set(0, 0, 1); // the simulator's world is z-up

const view = document.getElementById("view");
const renderer = new THREE.WebGLRenderer({ antialias: !light, preserveDrawingBuffer: light });
renderer.setPixelRatio(light ? 1 : window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.shadowMap.enabled = !light;
renderer.shadowMap.type = THREE.PCFSoftShadowMap;
view.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(0x2a3038);
scene.add(new THREE.HemisphereLight(0xdde8ff, 0x3a3530, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 2.2);
sun.position.set(3, -4, 6);
sun.castShadow = !light;
sun.shadow.mapSize.set(2048, 2048);
Object.assign(sun.shadow.camera, { left: -3, right: 3, top: 3, bottom: -3, near: 0.5, far: 20 });
scene.add(sun, sun.target);

// The ground: a 0.5 m grid painted into a repeating texture (lines that stay
// visible at any distance, unlike line primitives under software rendering).
const tile = document.createElement("canvas");
tile.width = tile.height = 128;
{
  const g = tile.getContext("2d");
  g.fillStyle = "#3b424b";
  g.fillRect(0, 0, 128, 128);
  g.strokeStyle = "#6f7b88";
  g.lineWidth = 3;
  g.strokeRect(0, 0, 128, 128);
}
const groundTexture = new THREE.CanvasTexture(tile);
groundTexture.wrapS = groundTexture.wrapT = THREE.RepeatWrapping;
groundTexture.repeat.set(200, 200);
groundTexture.anisotropy = 8;
groundTexture.colorSpace = THREE.SRGBColorSpace;
const ground = new THREE.Mesh(
  new THREE.PlaneGeometry(100, 100),
  new THREE.MeshStandardMaterial({ map: groundTexture, roughness: 0.95 }),
);
ground.receiveShadow = true;
scene.add(ground);

// On terrain: the height field's mesh instead of the plane (which would
// hide the tiles that sink below z = 0), and the scan points.
let terrain = null;
let scan = null;
function buildTerrain(model) {
  if (terrain) {
    scene.remove(terrain);
    terrain.geometry.dispose();
    terrain.material.map.dispose();
    terrain.material.dispose();
    terrain = null;
  }
  if (scan) scan.dispose(scene);
  scan = null;
  gait.terrain = null;
  ground.visible = true;
  if (!model.terrain) return;
  terrain = terrainMesh(model.terrain, groundTexture);
  scene.add(terrain);
  ground.visible = false;
  const s = model.terrain.scan;
  scan = new ScanPoints(scene, model.envs, s.points[0] * s.points[1]);
  scan.setVisible(scanParam === null ? s.actor : scanParam === "1");
  gait.terrain = { ...terrain.userData, scanPoints: s.points[0] * s.points[1] };
  gait.scanVisible = scan.visible;
  $("scan-state").textContent = scan.visible ? "shown" : "hidden";
  $("ground").style.display = "";
}
function toggleScan() {
  if (!scan) return;
  scan.setVisible(!scan.visible);
  gait.scanVisible = scan.visible;
  $("scan-state").textContent = scan.visible ? "shown" : "hidden";
}

const camera = new THREE.PerspectiveCamera(45, window.innerWidth / window.innerHeight, 0.02, 200);
camera.position.set(0.9, -1.3, 0.55);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0, 0.15);
controls.update();

window.addEventListener("resize", () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});

// State shared with tests (read through page.evaluate).
const gait = (window.gait = {
  connected: false,
  model: null,
  frame: null,
  frames: 0,
  rejected: 0,
  lastRejection: null,
  rendered: 0,
  meshesLoaded: 0,
  terrain: null,
  scanVisible: false,
  send: null,
  socket: null,
});

const robots = []; // per env: { group, bodies: [Group] }
const palette = [0xd9dde3, 0xf2b66d, 0x8fd3a8, 0x9fb8f2];

function shapeMesh(shape, material) {
  let geometry;
  const upright = (g) => g.rotateX(Math.PI / 2); // three's cylinders run along y, URDF's along z
  switch (shape.kind) {
    case "box":
      geometry = new THREE.BoxGeometry(...shape.size);
      break;
    case "sphere":
      geometry = new THREE.SphereGeometry(shape.radius, 20, 14);
      break;
    case "cylinder":
      geometry = upright(new THREE.CylinderGeometry(shape.radius, shape.radius, shape.length, 24));
      break;
    case "capsule":
      geometry = upright(new THREE.CapsuleGeometry(shape.radius, shape.length, 6, 16));
      break;
    default:
      return null;
  }
  return new THREE.Mesh(geometry, material);
}

function place(object, origin) {
  object.position.set(origin[0], origin[1], origin[2]);
  object.quaternion.set(origin[3], origin[4], origin[5], origin[6]);
}

const loaders = { dae: new ColladaLoader(), stl: new STLLoader(), obj: new OBJLoader() };

function loadMesh(url, material, done) {
  const ext = url.split(".").pop().toLowerCase();
  const loader = loaders[ext];
  if (!loader) return;
  loader.load(
    url,
    (result) => {
      let object;
      if (ext === "dae") {
        object = result.scene;
        object.rotation.set(0, 0, 0); // URDF meshes are in the link's frame as written
      } else if (ext === "stl") {
        object = new THREE.Mesh(result, material);
      } else {
        object = result;
      }
      object.traverse((o) => {
        if (o.isMesh) {
          o.castShadow = !light;
          if (ext !== "dae") o.material = material;
        }
      });
      gait.meshesLoaded += 1;
      done(object);
    },
    undefined,
    (err) => console.warn("gait: cannot load", url, err),
  );
}

function buildRobots(model) {
  robots.forEach((r) => scene.remove(r.group));
  robots.length = 0;
  const hasMeshes = model.bodies.some((b) => b.visuals.some((v) => v.geometry.mesh));
  for (let e = 0; e < model.envs; e++) {
    const group = new THREE.Group();
    group.visible = showRobot;
    const color = palette[e % palette.length];
    const bodies = model.bodies.map((body, index) => {
      const g = new THREE.Group();
      g.userData = { env: e, body: index };
      const material = new THREE.MeshStandardMaterial({ color, roughness: 0.6, metalness: 0.1 });
      const add = (object, origin) => {
        place(object, origin);
        object.traverse((o) => {
          if (o.isMesh) {
            o.castShadow = !light;
            o.userData = { env: e, body: index };
          }
        });
        g.add(object);
      };
      if (hasMeshes) {
        for (const v of body.visuals) {
          const mat = v.rgba
            ? new THREE.MeshStandardMaterial({ color: new THREE.Color(v.rgba[0], v.rgba[1], v.rgba[2]), roughness: 0.6 })
            : material;
          if (v.geometry.mesh) {
            loadMesh(v.geometry.mesh, mat, (object) => {
              object.scale.set(...v.geometry.scale);
              add(object, v.origin);
            });
          } else {
            const m = shapeMesh(v.geometry.shape, mat);
            if (m) add(m, v.origin);
          }
        }
      } else {
        for (const c of body.collisions) {
          const m = shapeMesh(c.shape, material);
          if (m) add(m, c.origin);
        }
      }
      group.add(g);
      return g;
    });
    scene.add(group);
    robots.push({ group, bodies });
  }
}

// Readouts.
const $ = (id) => document.getElementById(id);
const fmt = (x) => (x >= 0 ? "+" : "") + x.toFixed(2);
const plots = new Plots($("plots"), 10);
let lastBase = null;

function onFrame(frame) {
  gait.frame = frame;
  gait.frames += 1;
  frame.envs.forEach((env, e) => {
    const robot = robots[e];
    if (!robot) return;
    env.bodies.forEach((p, b) => {
      const g = robot.bodies[b];
      if (g) place(g, p);
    });
  });
  if (scan) scan.update(frame.envs);
  const env0 = frame.envs[0];
  if (!env0) return;
  const base = env0.bodies[0];
  // The camera follows the first robot (orbit and zoom stay the user's).
  if (lastBase) {
    const d = new THREE.Vector3(base[0] - lastBase[0], base[1] - lastBase[1], base[2] - lastBase[2]);
    camera.position.add(d);
    controls.target.add(d);
  } else {
    // The first frame: the robot may start anywhere (on a terrain tile).
    const offset = camera.position.clone().sub(controls.target);
    controls.target.set(base[0], base[1], base[2] - 0.15);
    camera.position.copy(controls.target).add(offset);
  }
  lastBase = base;
  sun.position.set(base[0] + 3, base[1] - 4, 6);
  sun.target.position.set(base[0], base[1], base[2] - 0.3);
  sun.position.z = base[2] + 6;
  const c = env0.command;
  const a = env0.actual;
  $("cmd").textContent = `vx ${fmt(c[0])} vy ${fmt(c[1])} ωz ${fmt(c[2])} h ${c[3].toFixed(2)}`;
  $("act").textContent = `vx ${fmt(a[0])} vy ${fmt(a[1])} ωz ${fmt(a[2])} h ${a[3].toFixed(2)}`;
  $("jump").textContent = env0.jump;
  $("falls").textContent = env0.falls;
  document.querySelectorAll("#feet .dot").forEach((dot, i) => dot.classList.toggle("on", !!env0.contacts[i]));
  $("rtf").textContent = (frame.rtf ?? 0).toFixed(2);
  $("time").textContent = frame.t.toFixed(1);
  $("dropped").textContent = frame.dropped;
  $("accepted").textContent = frame.accepted;
  $("conn").textContent = frame.replay ? "replay" : frame.paused ? "paused" : "live";
  plots.push(frame.t, c, a);
}

// The connection (reconnects on its own; the simulation never waits for it).
// One contact dot per foot of this robot, labelled with the feet's names.
function buildFeet(feet) {
  const dots = $("feet");
  dots.replaceChildren(...feet.map(() => Object.assign(document.createElement("i"), { className: "dot" })));
  $("foot-names").textContent = feet.map((f) => f.replace(/_?foot$/i, "")).join(" ");
}

function connect() {
  const socket = new WebSocket(`ws://${location.host}/ws`);
  gait.socket = socket;
  socket.onopen = () => {
    gait.connected = true;
    $("conn").textContent = "connected";
  };
  socket.onclose = () => {
    gait.connected = false;
    $("conn").textContent = "disconnected, retrying…";
    setTimeout(connect, 1000);
  };
  socket.onmessage = (event) => {
    const msg = JSON.parse(event.data);
    if (msg.type === "model") {
      gait.model = msg;
      buildRobots(msg);
      buildTerrain(msg);
      lastBase = null;
      buildFeet(msg.feet || []);
      keys.setModel(msg);
    } else if (msg.type === "frame") {
      onFrame(msg);
    } else if (msg.type === "rejected") {
      gait.rejected += 1;
      gait.lastRejection = msg.why;
    }
  };
}
gait.send = (obj) => {
  if (gait.socket && gait.socket.readyState === WebSocket.OPEN) gait.socket.send(JSON.stringify(obj));
};
const keys = new Keys(
  gait.send,
  () => $("help").classList.toggle("shown"),
  toggleScan,
);
connect();

// Dragging a body pulls it with a spring (as in MuJoCo's viewer).
const raycaster = new THREE.Raycaster();
const pointer = new THREE.Vector2();
let drag = null;
function ray(event) {
  const rect = renderer.domElement.getBoundingClientRect();
  pointer.set(((event.clientX - rect.left) / rect.width) * 2 - 1, -((event.clientY - rect.top) / rect.height) * 2 + 1);
  raycaster.setFromCamera(pointer, camera);
}
renderer.domElement.addEventListener("pointerdown", (event) => {
  if (event.button !== 0) return;
  ray(event);
  const targets = robots.flatMap((r) => r.bodies);
  const hit = raycaster.intersectObjects(targets, true).find((h) => h.object.userData.body !== undefined);
  if (!hit) return;
  const { env, body } = hit.object.userData;
  const bodyGroup = robots[env].bodies[body];
  const local = bodyGroup.worldToLocal(hit.point.clone());
  const normal = camera.getWorldDirection(new THREE.Vector3()).negate();
  drag = { env, body, local, plane: new THREE.Plane().setFromNormalAndCoplanarPoint(normal, hit.point) };
  controls.enabled = false;
  renderer.domElement.setPointerCapture(event.pointerId);
});
renderer.domElement.addEventListener("pointermove", (event) => {
  if (!drag) return;
  ray(event);
  const target = raycaster.ray.intersectPlane(drag.plane, new THREE.Vector3());
  if (target) {
    gait.send({ type: "drag", env: drag.env, body: drag.body, point: drag.local.toArray(), target: target.toArray() });
  }
});
renderer.domElement.addEventListener("pointerup", () => {
  if (!drag) return;
  gait.send({ type: "release", env: drag.env });
  drag = null;
  controls.enabled = true;
});

// Render loop (10 fps in light mode).
let fpsCount = 0;
let fpsStart = performance.now();
let lastRender = 0;
function animate(now) {
  requestAnimationFrame(animate);
  keys.update(now / 1000);
  if (light && now - lastRender < 100) return;
  lastRender = now;
  controls.update();
  renderer.render(scene, camera);
  plots.draw();
  gait.rendered += 1;
  fpsCount += 1;
  if (now - fpsStart > 1000) {
    $("fps").textContent = ((fpsCount * 1000) / (now - fpsStart)).toFixed(0);
    fpsCount = 0;
    fpsStart = now;
  }
}
requestAnimationFrame(animate);
