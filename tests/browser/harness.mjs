// What the browser tests share: a static server for the built explorer (extra directories
// mounted under URL prefixes), Debian's headless Chromium through playwright-core, and the
// "test NAME ... ok / FAILED" lines with their counts, regression guards on timings, the draw
// pad's stroke timing and the Atari panel's stack loads, a safetensors reader for the pools' tensors and the label tab's
// frame-gap guards.
import { createServer } from "node:http";
import { stat } from "node:fs/promises";
import { createReadStream } from "node:fs";
import { extname, join, normalize } from "node:path";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const { chromium } = require("playwright-core");

const types = { ".html": "text/html", ".js": "text/javascript", ".wasm": "application/wasm", ".css": "text/css", ".json": "application/json", ".png": "image/png" };

// Serves `dist` on 127.0.0.1 (a free port), and each `mounts` entry [prefix, dir] under
// /prefix/; returns { server, base }.
export async function serve(dist, mounts = []) {
  const server = createServer(async (req, res) => {
    let path = decodeURIComponent(new URL(req.url, "http://x").pathname);
    let root = dist;
    for (const [prefix, dir] of mounts) {
      if (path.startsWith(`/${prefix}/`)) { root = dir; path = path.slice(prefix.length + 1); break; }
    }
    if (path.endsWith("/")) path += "index.html";
    const file = normalize(join(root, path));
    if (!file.startsWith(root)) { res.writeHead(403).end(); return; }
    // Streamed with its length, as a static file server sends it (a large tree's first bytes
    // and its Content-Length arrive before the whole file is read).
    try {
      const info = await stat(file);
      if (!info.isFile()) throw new Error("not a file");
      const size = info.size;
      res.writeHead(200, { "content-type": types[extname(file)] ?? "application/octet-stream", "content-length": size });
      createReadStream(file, { highWaterMark: 1 << 20 }).pipe(res);
    } catch {
      res.writeHead(404).end("not found");
    }
  });
  await new Promise((r) => server.listen(0, "127.0.0.1", r));
  return { server, base: `http://127.0.0.1:${server.address().port}` };
}

// Headless Debian Chromium (no browser download; --no-sandbox as root).
export function launch() {
  return chromium.launch({
    executablePath: "/usr/bin/chromium",
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"],
  });
}

// Pass/fail bookkeeping: check(name, ok, detail) prints a line; counts() gives the totals;
// finish() prints them and exits.
export function checker() {
  let passed = 0, failed = 0;
  const check = (name, ok, detail = "") => {
    if (ok) { passed++; console.log(`test ${name} ... ok`); }
    else { failed++; console.log(`test ${name} ... FAILED ${detail}`); }
  };
  // The closing "N passed, M failed" line (after `label`), and the exit status it calls for.
  const finish = (label = "") => {
    console.log(`\n${label}${passed} passed, ${failed} failed`);
    process.exit(failed === 0 ? 0 : 1);
  };
  return { check, counts: () => ({ passed, failed }), finish };
}

// Strokes on the draw pad: for each of `n` single-point strokes at seeded random places of a
// cleared pad, the time from the pointer event to the changed display (soft reward or tree
// SVG), giving up after `timeoutMs`; returns the times sorted, in ms.
export function strokeTimes(page, n, { seed = 11, timeoutMs = 2000 } = {}) {
  return page.evaluate(async ([n, seed, timeoutMs]) => {
    const pad = document.querySelector("#draw-pad");
    const soft = document.querySelector("#soft-reward");
    const svg = document.querySelector("#tree-svg");
    const r = pad.getBoundingClientRect();
    const channel = new MessageChannel();
    const yieldNow = () => new Promise((res) => { channel.port1.onmessage = () => res(); channel.port2.postMessage(0); });
    const settle = async () => { for (let i = 0; i < 3; i++) await new Promise(requestAnimationFrame); };
    const out = [];
    const rand = () => { seed = (seed * 1103515245 + 12345) % 2147483648; return seed / 2147483648; };
    for (let k = 0; k < n; k++) {
      document.querySelector("#clear-pad").click();
      await settle();
      const before = soft.textContent + svg.textContent;
      const x = 0.3 + 0.4 * rand(), y = 0.3 + 0.4 * rand();
      const t0 = performance.now();
      pad.dispatchEvent(new PointerEvent("pointerdown", { bubbles: true, pointerId: 1, buttons: 1, clientX: r.left + x * r.width, clientY: r.top + y * r.height }));
      while (soft.textContent + svg.textContent === before && performance.now() - t0 < timeoutMs) await yieldNow();
      out.push(performance.now() - t0);
      pad.dispatchEvent(new PointerEvent("pointerup", { bubbles: true, pointerId: 1, buttons: 0 }));
    }
    return out.sort((a, b) => a - b);
  }, [n, seed, timeoutMs]);
}

// Loads of recorded Atari stacks: `n` clicks alternately on stacks 0 and 7 of the Atari panel,
// each the time from the click to the changed display (soft reward or tree SVG), giving up
// after 1 s; returns the times sorted, in ms.
export function stackTimes(page, n) {
  return page.evaluate(async (n) => {
    const soft = document.querySelector("#soft-reward");
    const svg = document.querySelector("#tree-svg");
    const channel = new MessageChannel();
    const yieldNow = () => new Promise((res) => { channel.port1.onmessage = () => res(); channel.port2.postMessage(0); });
    const settle = async () => { for (let i = 0; i < 3; i++) await new Promise(requestAnimationFrame); };
    const out = [];
    for (let k = 0; k < n; k++) {
      const before = soft.textContent + svg.textContent;
      const t0 = performance.now();
      document.querySelector(`#stack-${k % 2 === 0 ? 0 : 7}`).click();
      while (soft.textContent + svg.textContent === before && performance.now() - t0 < 1000) await yieldNow();
      out.push(performance.now() - t0);
      await settle();
    }
    return out.sort((a, b) => a - b);
  }, n);
}

// A safetensors file's header (DATASETS.md: u64 header length, JSON header): { n, h }.
export function header(bytes) {
  const n = Number(bytes.readBigUInt64LE(0));
  return { n, h: JSON.parse(bytes.subarray(8, 8 + n).toString()) };
}

// The tensor `name` as plain numbers (I64 or F32).
export function numbers(bytes, name) {
  const { n, h } = header(bytes);
  const [start, end] = h[name].data_offsets;
  const data = bytes.subarray(8 + n + start, 8 + n + end);
  const buf = data.buffer.slice(data.byteOffset, data.byteOffset + data.length);
  return h[name].dtype === "I64" ? Array.from(new BigInt64Array(buf), Number) : Array.from(new Float32Array(buf));
}

// The F32 tensor `name` of a safetensors file (DATASETS.md: u64 header length, JSON header).
export function tensor(bytes, name) {
  const n = Number(bytes.readBigUInt64LE(0));
  const header = JSON.parse(bytes.subarray(8, 8 + n).toString());
  const [start, end] = header[name].data_offsets;
  const data = bytes.subarray(8 + n + start, 8 + n + end);
  return new Float32Array(data.buffer.slice(data.byteOffset, data.byteOffset + data.length));
}

// A regression guard: a timing bound set well above the spread that tests/browser/bench.mjs
// measures on an idle 2-core machine, which still fails when the behaviour it names is removed
// (docs/performance.md gives both measurements). It is not a speed claim: the
// bench is.
export function guard(check, what, value, bound, unit = "ms") {
  check(`regression guard: ${what} (bound ${bound} ${unit})`, value <= bound, `${value.toFixed(1)} ${unit}`);
}

// The label tab's responsiveness guards on the gaps between animation frames (ms), while it
// labels and trains. Frame times come in 16.7 ms steps at 60 Hz and jitter by a fraction of a
// millisecond, so the 99th percentile reads 33.4, 50.0 or 66.7 ms on the 2-core test machine
// (2 of 12 Atari runs at 66.7, with cf3fd70's build as with today's): its bound is six frames
// (100 ms), above that spread and far below the 383 ms of training on the page's thread with no
// worker, the behaviour it guards. Single gaps of 50-100 ms come
// from the scheduler, so the longest gap's bound (250 ms) guards only against training or
// redrawing in one long task.
export function checkFrameGaps(check, { p99FrameGapMs, maxFrameGapMs, frames }) {
  guard(check, `99% of ${frames} frame gaps within six 60 Hz frames while labelling and training`, p99FrameGapMs, 100);
  guard(check, "no frame gap over 250 ms while labelling and training", maxFrameGapMs, 250);
}
