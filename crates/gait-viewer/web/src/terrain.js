// The ground of a terrain session: the height field the server simulates,
// drawn as a shaded mesh (one vertex per sample, the same two triangles per
// cell as the simulator's), and the height scan's points under each robot.
import * as THREE from "three";

// f32 little-endian heights from base64.
function decodeHeights(b64, count) {
  const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
  const heights = new Float32Array(bytes.buffer, 0, count);
  return heights;
}

// Colour by height: low ground blue-grey, high ground sand, so that steps
// and slopes read at a glance; the grid texture (which this multiplies)
// gives scale.
function rampColour(t, out) {
  const lo = [0.75, 0.9, 1.2];
  const mid = [1.1, 1.25, 1.15];
  const hi = [2.0, 1.7, 1.2];
  const [a, b, u] = t < 0.5 ? [lo, mid, t * 2] : [mid, hi, (t - 0.5) * 2];
  out[0] = a[0] + (b[0] - a[0]) * u;
  out[1] = a[1] + (b[1] - a[1]) * u;
  out[2] = a[2] + (b[2] - a[2]) * u;
}

// The mesh of `terrain` (the model message's `terrain`), textured with
// `texture` (a 0.5 m grid tile).
export function terrainMesh(terrain, texture) {
  const { rows, cols, spacing, origin } = terrain;
  const heights = decodeHeights(terrain.heights_f32_base64, rows * cols);
  let lo = Infinity;
  let hi = -Infinity;
  for (const h of heights) {
    lo = Math.min(lo, h);
    hi = Math.max(hi, h);
  }
  const span = Math.max(hi - lo, 1e-6);
  const n = rows * cols;
  const position = new Float32Array(3 * n);
  const uv = new Float32Array(2 * n);
  const colour = new Float32Array(3 * n);
  const c = [0, 0, 0];
  for (let r = 0; r < rows; r++) {
    for (let k = 0; k < cols; k++) {
      const i = r * cols + k;
      const x = origin[0] + k * spacing;
      const y = origin[1] + r * spacing;
      position.set([x, y, heights[i]], 3 * i);
      uv.set([x / 0.5, y / 0.5], 2 * i);
      rampColour((heights[i] - lo) / span, c);
      colour.set(c, 3 * i);
    }
  }
  // The simulator's split of cell (r, k): (k, r) (k+1, r) (k+1, r+1) and
  // (k, r) (k+1, r+1) (k, r+1), counter-clockwise seen from above.
  const Index = n > 65535 ? Uint32Array : Uint16Array;
  const index = new Index(6 * (rows - 1) * (cols - 1));
  let j = 0;
  for (let r = 0; r + 1 < rows; r++) {
    for (let k = 0; k + 1 < cols; k++) {
      const a = r * cols + k;
      const b = a + 1;
      const d = a + cols;
      const e = d + 1;
      index.set([a, b, e, a, e, d], j);
      j += 6;
    }
  }
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(position, 3));
  geometry.setAttribute("uv", new THREE.BufferAttribute(uv, 2));
  geometry.setAttribute("color", new THREE.BufferAttribute(colour, 3));
  geometry.setIndex(new THREE.BufferAttribute(index, 1));
  geometry.computeVertexNormals();
  // The plane's texture repeats 200 times over its 100 m; here the UVs
  // are in tiles already (0.5 m each).
  const map = texture.clone();
  map.repeat.set(1, 1);
  map.needsUpdate = true;
  const material = new THREE.MeshStandardMaterial({ map, vertexColors: true, roughness: 0.95 });
  const mesh = new THREE.Mesh(geometry, material);
  mesh.receiveShadow = true;
  mesh.castShadow = false;
  mesh.userData = { terrain: true, vertices: n, triangles: index.length / 3, range: [lo, hi] };
  return mesh;
}

// The height-scan points of every robot: one Points object per robot,
// updated from each frame's `scan` (x, y, z flat).
export class ScanPoints {
  constructor(scene, envs, count) {
    this.objects = [];
    for (let e = 0; e < envs; e++) {
      const geometry = new THREE.BufferGeometry();
      geometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array(3 * count), 3));
      const material = new THREE.PointsMaterial({ color: 0xffd24a, size: 4, sizeAttenuation: false });
      const points = new THREE.Points(geometry, material);
      points.frustumCulled = false;
      scene.add(points);
      this.objects.push(points);
    }
    this.visible = true;
  }

  update(envs) {
    envs.forEach((env, e) => {
      const p = this.objects[e];
      if (!p || !env.scan) return;
      const attr = p.geometry.getAttribute("position");
      // Lifted 1 cm so that the points sit on the ground, not in it.
      for (let i = 0; i < attr.count && 3 * i + 2 < env.scan.length; i++) {
        attr.setXYZ(i, env.scan[3 * i], env.scan[3 * i + 1], env.scan[3 * i + 2] + 0.01);
      }
      attr.needsUpdate = true;
    });
  }

  setVisible(visible) {
    this.visible = visible;
    this.objects.forEach((o) => (o.visible = visible));
  }

  dispose(scene) {
    this.objects.forEach((o) => {
      scene.remove(o);
      o.geometry.dispose();
      o.material.dispose();
    });
    this.objects = [];
  }
}
