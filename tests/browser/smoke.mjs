// Real-browser smoke test of the built explorer (www/dist), in headless Debian Chromium driven
// by playwright-core (installed by scripts/setup.sh; no browser download).
//
//   node tests/browser/smoke.mjs [DIST_DIR] [SCREENSHOT_DIR]
//
// Serves DIST_DIR (default www/dist) on 127.0.0.1 with shared/tests/fixtures under /fixtures/,
// loads the golden CartPole tree, and checks that the app mounted, that the displayed soft and
// argmax rewards are the hand-computed golden numbers, that moving a slider updates them, that
// a corrupt upload shows ddt-core's error and keeps the tree, and that the console shows no
// errors. Screenshots go to SCREENSHOT_DIR (default target/screenshots). Prints
// "N passed, M failed" and exits non-zero on any failure.
import { createServer } from "node:http";
import { readFile, mkdir, writeFile } from "node:fs/promises";
import { extname, join, resolve, normalize } from "node:path";
import { tmpdir } from "node:os";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const { chromium } = require("playwright-core");

const repo = resolve(new URL("../..", import.meta.url).pathname);
const dist = resolve(process.argv[2] ?? join(repo, "www/dist"));
const shots = resolve(process.argv[3] ?? join(repo, "target/screenshots"));
const fixtures = join(repo, "shared/tests/fixtures");
const types = { ".html": "text/html", ".js": "text/javascript", ".wasm": "application/wasm", ".css": "text/css", ".json": "application/json", ".png": "image/png" };

const server = createServer(async (req, res) => {
  const url = new URL(req.url, "http://x");
  let path = decodeURIComponent(url.pathname);
  const root = path.startsWith("/fixtures/") ? fixtures : dist;
  if (path.startsWith("/fixtures/")) path = path.slice("/fixtures".length);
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
const base = `http://127.0.0.1:${server.address().port}`;

let passed = 0, failed = 0;
function check(name, ok, detail = "") {
  if (ok) { passed++; console.log(`test ${name} ... ok`); }
  else { failed++; console.log(`test ${name} ... FAILED ${detail}`); }
}

await mkdir(shots, { recursive: true });
const browser = await chromium.launch({
  executablePath: "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"],
});
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  const consoleErrors = [];
  page.on("console", (m) => { if (m.type() === "error") consoleErrors.push(m.text()); });
  page.on("pageerror", (e) => consoleErrors.push(String(e)));

  const t0 = Date.now();
  await page.goto(`${base}/?tree=fixtures/cartpole_depth2_crl.json`);
  await page.waitForSelector("#ddt-app", { timeout: 15000 });
  await page.waitForSelector("#soft-reward", { timeout: 15000 });
  const loadMs = Date.now() - t0;
  check("app mounts and shows rewards", true);
  console.log(`first load to rewards shown: ${loadMs} ms`);

  // Golden numbers (shared/tests/common/golden_cases.rs): state (0, 0) -> soft 0.66136485,
  // argmax leaf 2 whose argmax reward is -1; routing (0.5, 0.5, 0.7310586).
  const soft = await page.textContent("#soft-reward");
  const argmax = await page.textContent("#argmax-reward");
  check("soft reward is the golden 0.6614", soft.trim() === "0.6614", soft);
  check("argmax reward is the golden -1.0000", argmax.trim() === "-1.0000", argmax);
  const p2 = await page.textContent("#p-left-2");
  check("node 2 routing is the golden 0.731", p2.includes("0.731"), p2);
  await page.screenshot({ path: join(shots, "smoke-cartpole.png"), fullPage: true });

  // Move the pole-angle slider to ln(3)/10 = 0.10986: p(left) at the root becomes 0.75.
  await page.$eval("#feature-1", (el) => { el.value = "0.10986123"; el.dispatchEvent(new Event("input", { bubbles: true })); });
  await page.waitForFunction(() => document.querySelector("#p-left-0")?.textContent.includes("0.750"), null, { timeout: 5000 }).catch(() => {});
  const p0 = await page.textContent("#p-left-0");
  check("slider updates routing live", p0.includes("0.750"), p0);

  // A corrupt upload shows ddt-core's message and keeps the current tree.
  const bad = join(tmpdir(), "ddt-corrupt-tree.json");
  await writeFile(bad, '{"format": "ddt-reward-tree", "version": 1, "depth": 40}');
  await page.setInputFiles("#tree-file", bad);
  await page.waitForSelector("#load-error", { timeout: 5000 }).catch(() => {});
  const err = (await page.textContent("#load-error").catch(() => "")) ?? "";
  check("corrupt upload shows the reader's error", err.includes("ddt-corrupt-tree.json") && err.includes("missing field"), err);
  const name = await page.textContent("#tree-name");
  check("previous tree stays loaded", name.includes("cartpole_depth2_crl.json"), name);
  const softAfter = await page.textContent("#soft-reward");
  check("previous tree still evaluates", softAfter.trim().length > 0, softAfter);
  await page.screenshot({ path: join(shots, "smoke-error.png"), fullPage: true });

  // The bundled default tree loads too.
  await page.goto(`${base}/`);
  await page.waitForSelector("#soft-reward", { timeout: 15000 });
  check("bundled default tree loads", true);
  await page.screenshot({ path: join(shots, "smoke-default.png"), fullPage: true });

  check("console shows no errors", consoleErrors.length === 0, consoleErrors.join(" | "));
} catch (e) {
  check("smoke run", false, String(e));
} finally {
  await browser.close();
  server.close();
}
console.log(`\nbrowser: ${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
