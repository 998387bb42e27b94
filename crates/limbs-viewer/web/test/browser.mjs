// Opens a replay page in headless Chromium, seeks to a frame, screenshots the canvas and
// checks that every limb is drawn where the recording puts it.
//
//   node test/browser.mjs PAGE.html [SCREENSHOT.png]
//
// The projection is computed here, independently of the viewer, from the episode embedded
// in the page and the camera this script sets; the pixels come from a real screenshot.
// Needs Debian's chromium (CHROMIUM=/path overrides /usr/bin/chromium) and playwright-core.
import { readFileSync, writeFileSync } from "node:fs";
import { inflateSync } from "node:zlib";
import { pathToFileURL } from "node:url";
import { chromium } from "playwright-core";

const [page_path, shot_path] = process.argv.slice(2);
if (!page_path) {
  console.error("usage: node test/browser.mjs PAGE.html [SCREENSHOT.png]");
  process.exit(2);
}

// ---- the episode, read straight from the page
const html = readFileSync(page_path, "utf8");
const m = html.match(/<script id="limbs-replay" type="application\/json">([\s\S]*?)<\/script>/);
if (!m) throw new Error("no embedded episode in the page");
const data = JSON.parse(m[1].replaceAll("<\\/", "</"));
const N = data.limbs;
const k = Math.floor((data.frames - 1) / 2);
const at = (arr, i, n = 3) => arr.slice((k * N + i) * n, (k * N + i) * n + n);
const rootOf = (i) => {
  let r = i;
  for (let g = 0; g <= N && data.parent[k * N + r] >= 0; g++) r = data.parent[k * N + r];
  return r;
};

// ---- camera: high above the limbs' centroid, looking down at it
const centre = [0, 1, 2].map((d) => {
  let s = 0;
  for (let i = 0; i < N; i++) s += at(data.pos, i)[d];
  return s / N;
});
const eye = [centre[0] - 0.5, centre[1] - 2.0, centre[2] + 9.0];
const fov = 50;
const W = 800;
const H = 600;

const sub = (a, b) => a.map((x, i) => x - b[i]);
const dot = (a, b) => a.reduce((s, x, i) => s + x * b[i], 0);
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => a.map((x) => x / Math.hypot(...a));
const fwd = norm(sub(centre, eye));
const right = norm(cross(fwd, [0, 0, 1]));
const up = cross(right, fwd);
const focal = H / 2 / Math.tan(((fov / 2) * Math.PI) / 180);
function project(p) {
  const d = sub(p, eye);
  const z = dot(d, fwd);
  return [W / 2 + (dot(d, right) / z) * focal, H / 2 - (dot(d, up) / z) * focal];
}

// ---- a minimal PNG decoder (8-bit RGB/RGBA, non-interlaced: what Chromium writes)
function decodePng(buf) {
  let off = 8;
  let w = 0, h = 0, ctype = 0;
  const idat = [];
  while (off < buf.length) {
    const len = buf.readUInt32BE(off);
    const type = buf.toString("ascii", off + 4, off + 8);
    const body = buf.subarray(off + 8, off + 8 + len);
    if (type === "IHDR") {
      w = body.readUInt32BE(0);
      h = body.readUInt32BE(4);
      if (body[8] !== 8 || body[12] !== 0) throw new Error("unsupported PNG");
      ctype = body[9];
    } else if (type === "IDAT") idat.push(body);
    off += 12 + len;
  }
  const bpp = ctype === 6 ? 4 : 3;
  const raw = inflateSync(Buffer.concat(idat));
  const out = Buffer.alloc(w * h * bpp);
  const stride = w * bpp;
  for (let y = 0; y < h; y++) {
    const f = raw[y * (stride + 1)];
    for (let x = 0; x < stride; x++) {
      const v = raw[y * (stride + 1) + 1 + x];
      const a = x >= bpp ? out[y * stride + x - bpp] : 0;
      const b = y > 0 ? out[(y - 1) * stride + x] : 0;
      const c = x >= bpp && y > 0 ? out[(y - 1) * stride + x - bpp] : 0;
      let p = 0;
      if (f === 1) p = a;
      else if (f === 2) p = b;
      else if (f === 3) p = (a + b) >> 1;
      else if (f === 4) {
        const pa = Math.abs(b - c), pb = Math.abs(a - c), pc = Math.abs(a + b - 2 * c);
        p = pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
      }
      out[y * stride + x] = (v + p) & 255;
    }
  }
  return { w, h, px: (x, y) => [0, 1, 2].map((c) => out[(y * w + x) * bpp + c]) };
}

function hue([r, g, b]) {
  const mx = Math.max(r, g, b), mn = Math.min(r, g, b);
  if (mx === mn) return { h: 0, s: 0 };
  const d = mx - mn;
  let h = mx === r ? ((g - b) / d) % 6 : mx === g ? (b - r) / d + 2 : (r - g) / d + 4;
  return { h: (h * 60 + 360) % 360, s: d / mx };
}
const hueGap = (a, b) => Math.min(Math.abs(a - b), 360 - Math.abs(a - b));
const matches = (got, want) => {
  const g = hue(got), w = hue(want);
  return g.s > 0.3 && hueGap(g.h, w.h) < 30;
};

// ---- drive the page
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  args: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox", "--disable-gpu-sandbox"],
});
let failures = 0;
try {
  const page = await browser.newPage({ viewport: { width: W, height: H + 44 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto(pathToFileURL(page_path).href);
  await page.waitForFunction(() => window.limbsViewer && window.limbsViewer.ready, null, { timeout: 30000 });
  if (errors.length) throw new Error(`page errors: ${errors.join("; ")}`);
  const frames = await page.evaluate(() => window.limbsViewer.frameCount);
  if (frames !== data.frames) throw new Error(`viewer reports ${frames} frames, the page holds ${data.frames}`);
  await page.evaluate(
    ([eye, centre, fov, k]) => {
      window.limbsViewer.pause();
      window.limbsViewer.setCamera(eye, centre, fov);
      window.limbsViewer.seek(k);
    },
    [eye, centre, fov, k],
  );
  const shown = await page.evaluate(() => window.limbsViewer.frame);
  if (shown !== k) throw new Error(`seek(${k}) shows frame ${shown}`);
  const shot = await page.locator("#view").screenshot();
  if (shot_path) writeFileSync(shot_path, shot);
  const img = decodePng(shot);
  if (img.w !== W || img.h !== H) throw new Error(`canvas is ${img.w}x${img.h}, expected ${W}x${H}`);

  const want = (i) => {
    const c = [0xe6194b, 0x3cb44b, 0x4363d8, 0xf58231, 0x911eb4, 0x46f0f0, 0xf032e6, 0xbcf60c][rootOf(i) % 8];
    return [(c >> 16) & 255, (c >> 8) & 255, c & 255];
  };
  const near = (x, y, pred) => {
    for (let dy = -2; dy <= 2; dy++)
      for (let dx = -2; dx <= 2; dx++) {
        const px = Math.round(x) + dx, py = Math.round(y) + dy;
        if (px >= 0 && py >= 0 && px < W && py < H && pred(img.px(px, py))) return true;
      }
    return false;
  };
  for (let i = 0; i < N; i++) {
    const [x, y] = project(at(data.pos, i));
    const ok = near(x, y, (c) => matches(c, want(i)));
    console.log(`limb ${i}: centre ${at(data.pos, i).map((v) => v.toFixed(2))} -> pixel (${x.toFixed(0)}, ${y.toFixed(0)}) colour ${img.px(Math.round(x), Math.round(y))} want ${want(i)}: ${ok ? "ok" : "MISSING"}`);
    if (!ok) failures++;
  }
  // Bare ground, two limb lengths from every limb centre and end, must show no limb colour.
  const far = (p) =>
    [...Array(N).keys()].every((i) =>
      [data.pos, data.parent_end, data.child_end].every((a) => Math.hypot(...sub(at(a, i), p).slice(0, 2)) > 2 * data.limb.length),
    );
  let probed = 0;
  for (let dx = -4; dx <= 4 && probed < 4; dx += 1)
    for (let dy = -4; dy <= 4 && probed < 4; dy += 1) {
      const p = [centre[0] + dx, centre[1] + dy, 0.0];
      if (!far(p)) continue;
      const [x, y] = project(p);
      if (x < 0 || y < 0 || x >= W || y >= H) continue;
      probed++;
      const limbHere = [...Array(N).keys()].some((i) => matches(img.px(Math.round(x), Math.round(y)), want(i)));
      console.log(`ground (${p.map((v) => v.toFixed(1))}) -> pixel (${x.toFixed(0)}, ${y.toFixed(0)}) colour ${img.px(Math.round(x), Math.round(y))}: ${limbHere ? "LIMB COLOUR" : "ok"}`);
      if (limbHere) failures++;
    }
  if (probed === 0) throw new Error("no bare-ground probe point in view");
} finally {
  await browser.close();
}
if (failures) {
  console.error(`${failures} check(s) failed`);
  process.exit(1);
}
console.log("browser check passed");
