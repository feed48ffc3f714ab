// What the browser tests share: a static server for the built explorer (extra directories
// mounted under URL prefixes), Debian's headless Chromium through playwright-core, and the
// "test NAME ... ok / FAILED" lines with their counts, and the draw pad's stroke timing.
import { createServer } from "node:http";
import { readFile } from "node:fs/promises";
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
    try {
      const body = await readFile(file);
      res.writeHead(200, { "content-type": types[extname(file)] ?? "application/octet-stream" }).end(body);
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

// Pass/fail bookkeeping: check(name, ok, detail) prints a line; counts() gives the totals.
export function checker() {
  let passed = 0, failed = 0;
  const check = (name, ok, detail = "") => {
    if (ok) { passed++; console.log(`test ${name} ... ok`); }
    else { failed++; console.log(`test ${name} ... FAILED ${detail}`); }
  };
  return { check, counts: () => ({ passed, failed }) };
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
