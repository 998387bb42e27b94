// The limbs replay viewer: a three.js scene of one recorded episode.
//
// Input: the JSON object in <script id="limbs-replay" type="application/json">, written by
// `limbs replay` (see crates/limbs-viewer/src/replay.rs for its fields). World frame as in
// the recording: metres, Z up, +X forward; quaternions [x, y, z, w] rotate the limb frame
// (axis = local +Z, child end -> parent end) into the world.
//
// Scripting/testing API on `window.limbsViewer`: ready, frameCount, frame, seek(k),
// play(), pause(), setSpeed(s), setFollow(bool), setCamera(eye, target, fovDeg), render(),
// assemblyColor(limb) -> [r, g, b] in 0..255 of the limb's current assembly.

import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

/** Distinct, saturated assembly colours (sRGB hex); an assembly takes its root's entry. */
export const PALETTE = [
  0xe6194b, 0x3cb44b, 0x4363d8, 0xf58231, 0x911eb4, 0x46f0f0, 0xf032e6, 0xbcf60c,
  0xfabebe, 0x008080, 0xe6beff, 0x9a6324, 0xfffac8, 0x800000, 0xaaffc3, 0x808000,
];

const data = JSON.parse(document.getElementById("limbs-replay").textContent);
const N = data.limbs;
const F = data.frames;

// ---------------------------------------------------------------- renderer and scene
const canvas = document.getElementById("view");
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
const scene = new THREE.Scene();
scene.background = new THREE.Color(data.water ? 0x1d4f73 : 0xdfe8ef);
if (data.water) scene.fog = new THREE.Fog(0x1d4f73, 8, 60);

const camera = new THREE.PerspectiveCamera(45, 1, 0.05, 500);
camera.up.set(0, 0, 1);
const controls = new OrbitControls(camera, canvas);

scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(-6, -10, 20);
scene.add(sun);

// ---------------------------------------------------------------- terrain
const t = data.terrain;
{
  const solid = [];
  for (let iy = 0; iy < t.tiles_y; iy++)
    for (let ix = 0; ix < t.tiles_x; ix++) {
      const h = t.heights[iy * t.tiles_x + ix];
      if (h !== null) solid.push([ix, iy, h]);
    }
  const box = new THREE.BoxGeometry(1, 1, 1);
  const mat = new THREE.MeshLambertMaterial({ color: 0xffffff });
  const tiles = new THREE.InstancedMesh(box, mat, Math.max(1, solid.length));
  const m = new THREE.Matrix4();
  const c = new THREE.Color();
  const hs = solid.map((s) => s[2]);
  const hmin = Math.min(...hs, 0);
  const hmax = Math.max(...hs, 0);
  solid.forEach(([ix, iy, h], i) => {
    const depth = h - t.pit_floor;
    m.makeScale(t.tile_size * 0.985, t.tile_size * 0.985, depth);
    m.setPosition(
      t.x_min + (ix + 0.5) * t.tile_size,
      t.y_min + (iy + 0.5) * t.tile_size,
      t.pit_floor + depth / 2,
    );
    tiles.setMatrixAt(i, m);
    const s = hmax > hmin ? (h - hmin) / (hmax - hmin) : 0.5;
    const checker = (ix + iy) % 2 === 0 ? 0.0 : 0.04;
    c.setRGB(0.55 + 0.25 * s - checker, 0.57 + 0.2 * s - checker, 0.52 + 0.1 * s - checker);
    tiles.setColorAt(i, c);
  });
  tiles.count = solid.length;
  scene.add(tiles);
  const pit = new THREE.Mesh(
    new THREE.PlaneGeometry(t.tiles_x * t.tile_size + 40, t.tiles_y * t.tile_size + 40),
    new THREE.MeshLambertMaterial({ color: 0x3a3a40 }),
  );
  pit.position.set(
    t.x_min + (t.tiles_x * t.tile_size) / 2,
    t.y_min + (t.tiles_y * t.tile_size) / 2,
    t.pit_floor,
  );
  scene.add(pit);
  // Frictionless edge walls (stand-up arenas): translucent, so they never hide the limbs.
  if (t.edge_wall_height > 0) {
    const top = hmax + t.edge_wall_height;
    const wallMat = new THREE.MeshLambertMaterial({ color: 0x9fb4c8, transparent: true, opacity: 0.12, depthWrite: false });
    const [x0, y0] = [t.x_min, t.y_min];
    const [x1, y1] = [x0 + t.tiles_x * t.tile_size, y0 + t.tiles_y * t.tile_size];
    for (const [cx, cy, sx, sy] of [
      [(x0 + x1) / 2, y0, x1 - x0, 0.05],
      [(x0 + x1) / 2, y1, x1 - x0, 0.05],
      [x0, (y0 + y1) / 2, 0.05, y1 - y0],
      [x1, (y0 + y1) / 2, 0.05, y1 - y0],
    ]) {
      const wall = new THREE.Mesh(new THREE.BoxGeometry(sx, sy, top - t.pit_floor), wallMat);
      wall.position.set(cx, cy, (top + t.pit_floor) / 2);
      scene.add(wall);
    }
  }
}

// ---------------------------------------------------------------- limbs, ends, joints
const L = data.limb.length;
const R = data.limb.radius;
const capsuleGeom = new THREE.CapsuleGeometry(R, Math.max(L - 2 * R, 0.001), 6, 16);
capsuleGeom.rotateX(Math.PI / 2); // three's capsule runs along Y; ours along local Z
const endGeom = new THREE.SphereGeometry(R * 0.6, 12, 8);
const motorMat = new THREE.MeshLambertMaterial({ color: 0x202020 });
const freeMat = new THREE.MeshLambertMaterial({ color: 0xffffff });
const limbs = [];
for (let i = 0; i < N; i++) {
  const body = new THREE.Mesh(capsuleGeom, new THREE.MeshLambertMaterial({ color: PALETTE[0] }));
  const motor = new THREE.Mesh(endGeom, motorMat); // parent (motor) end: dark
  motor.position.set(0, 0, L / 2 - R * 0.35);
  const free = new THREE.Mesh(endGeom, freeMat); // child (free) end: white
  free.position.set(0, 0, -(L / 2 - R * 0.35));
  body.add(motor, free);
  scene.add(body);
  limbs.push(body);
}
const jointGeom = new THREE.BufferGeometry();
jointGeom.setAttribute("position", new THREE.BufferAttribute(new Float32Array(N * 6), 3));
const joints = new THREE.LineSegments(
  jointGeom,
  new THREE.LineBasicMaterial({ color: 0xffd400, depthTest: false }),
);
joints.renderOrder = 10;
scene.add(joints);
const jointDots = new THREE.InstancedMesh(
  new THREE.SphereGeometry(R * 0.8, 10, 6),
  new THREE.MeshBasicMaterial({ color: 0xffd400 }),
  Math.max(1, N),
);
scene.add(jointDots);
const gustArrows = [];
for (let i = 0; i < N; i++) {
  const a = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 1, 0x00a0ff);
  a.visible = false;
  scene.add(a);
  gustArrows.push(a);
}

// ---------------------------------------------------------------- frame state
const cumulative = new Float64Array(F); // episode score up to each frame
for (let k = 1; k < F; k++) cumulative[k] = cumulative[k - 1] + data.reward_mean[k];

function rootOf(k, i) {
  let r = i;
  for (let guard = 0; guard <= N; guard++) {
    const p = data.parent[k * N + r];
    if (p < 0) return r;
    r = p;
  }
  return r;
}

function assemblies(k) {
  const size = new Map();
  for (let i = 0; i < N; i++) {
    const r = rootOf(k, i);
    size.set(r, (size.get(r) || 0) + 1);
  }
  return size;
}

let frame = 0;
const v = new THREE.Vector3();
const q = new THREE.Quaternion();
const m4 = new THREE.Matrix4();
const centre = new THREE.Vector3();

function applyFrame(k) {
  frame = Math.max(0, Math.min(F - 1, Math.round(k)));
  const jp = jointGeom.attributes.position.array;
  let nj = 0;
  centre.set(0, 0, 0);
  for (let i = 0; i < N; i++) {
    const o = (frame * N + i) * 3;
    const body = limbs[i];
    body.position.set(data.pos[o], data.pos[o + 1], data.pos[o + 2]);
    const oq = (frame * N + i) * 4;
    body.quaternion.set(data.quat[oq], data.quat[oq + 1], data.quat[oq + 2], data.quat[oq + 3]);
    body.material.color.setHex(PALETTE[rootOf(frame, i) % PALETTE.length]);
    centre.add(body.position);
    const p = data.parent[frame * N + i];
    if (p >= 0) {
      // From this limb's child end to its parent's parent end (the dock).
      const a = [data.child_end[o], data.child_end[o + 1], data.child_end[o + 2]];
      const op = (frame * N + p) * 3;
      const b = [data.parent_end[op], data.parent_end[op + 1], data.parent_end[op + 2]];
      jp.set(a, nj * 6);
      jp.set(b, nj * 6 + 3);
      m4.makeTranslation(b[0], b[1], b[2]);
      jointDots.setMatrixAt(nj, m4);
      nj++;
    }
    const g = [data.gust[o], data.gust[o + 1], data.gust[o + 2]];
    const gn = Math.hypot(g[0], g[1], g[2]);
    const arrow = gustArrows[i];
    arrow.visible = gn > 0;
    if (gn > 0) {
      arrow.position.copy(body.position);
      arrow.setDirection(v.set(g[0] / gn, g[1] / gn, g[2] / gn));
      arrow.setLength(Math.min(0.3 + gn * 0.05, 3.0), 0.25, 0.12);
    }
  }
  jointGeom.setDrawRange(0, nj * 2);
  jointGeom.attributes.position.needsUpdate = true;
  jointDots.count = nj;
  jointDots.instanceMatrix.needsUpdate = true;
  centre.multiplyScalar(1 / Math.max(N, 1));
  if (follow) {
    const delta = v.copy(centre).sub(controls.target);
    controls.target.add(delta);
    camera.position.add(delta);
  }
  updateOverlay();
  slider.value = String(frame);
}

// ---------------------------------------------------------------- controls and overlay
const slider = document.getElementById("scrub");
slider.max = String(F - 1);
const playButton = document.getElementById("play");
const speedSelect = document.getElementById("speed");
const followBox = document.getElementById("follow");
const overlay = document.getElementById("overlay");
let playing = false;
let speed = 1;
let follow = false;
let clock = 0;

function updateOverlay() {
  const sizes = [...assemblies(frame).values()].sort((a, b) => b - a);
  const norm = cumulative[frame] / (L * Math.max(frame, 1));
  overlay.textContent =
    `${data.scenario} · ${data.policy} · seed ${data.seed}\n` +
    `step ${frame} / ${F - 1}   t = ${(frame * data.dt).toFixed(2)} s\n` +
    `score ${cumulative[frame].toFixed(1)}  (${norm.toFixed(2)} limb lengths per step)\n` +
    `assemblies [${sizes.join(", ")}]` +
    (data.water ? "\nunder water" : "") +
    (data.wind ? "\nwind (blue arrows: gusts)" : "");
}

playButton.onclick = () => (playing ? api.pause() : api.play());
slider.oninput = () => api.seek(Number(slider.value));
speedSelect.onchange = () => api.setSpeed(Number(speedSelect.value));
followBox.onchange = () => api.setFollow(followBox.checked);

function resize() {
  const w = canvas.clientWidth;
  const h = canvas.clientHeight;
  if (canvas.width !== w || canvas.height !== h) renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}

function render() {
  resize();
  controls.update();
  renderer.render(scene, camera);
}

let last = performance.now();
function loop(now) {
  const dt = (now - last) / 1000;
  last = now;
  if (playing) {
    clock += (dt * speed) / data.dt;
    if (clock >= F - 1) {
      clock = F - 1;
      api.pause();
    }
    applyFrame(clock);
  }
  render();
  requestAnimationFrame(loop);
}

const api = {
  ready: false,
  frameCount: F,
  limbCount: N,
  get frame() {
    return frame;
  },
  seek(k) {
    clock = k;
    applyFrame(k);
    render();
  },
  play() {
    if (frame >= F - 1) clock = 0;
    playing = true;
    playButton.textContent = "pause";
  },
  pause() {
    playing = false;
    playButton.textContent = "play";
  },
  setSpeed(s) {
    speed = s;
    speedSelect.value = String(s);
  },
  setFollow(on) {
    follow = on;
    followBox.checked = on;
    applyFrame(frame);
  },
  /** Places the camera at `eye` looking at `target` (metres, world), vertical fov in degrees. */
  setCamera(eye, target, fovDeg) {
    camera.position.set(...eye);
    controls.target.set(...target);
    camera.fov = fovDeg;
    camera.updateProjectionMatrix();
    camera.lookAt(controls.target);
    render();
  },
  render,
  assemblyColor(i) {
    const c = PALETTE[rootOf(frame, i) % PALETTE.length];
    return [(c >> 16) & 255, (c >> 8) & 255, c & 255];
  },
};
window.limbsViewer = api;

// Initial view: behind and above the limbs' centre, looking along +X.
applyFrame(0);
api.setCamera([centre.x - 7, centre.y - 7, centre.z + 6], [centre.x, centre.y, centre.z], 45);
api.ready = true;
requestAnimationFrame(loop);
