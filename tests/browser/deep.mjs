// The explorer on deep trees, in headless Debian Chromium (release wasm, www/dist):
//
//   node tests/browser/deep.mjs [DIST_DIR] [SCREENSHOT_DIR]
//
// Generates random trees of depth 6, 8, 10 and 12 (tests/browser/deep_trees.mjs: 28x28 input,
// simple nodes, IL leaves), serves them with DIST_DIR, and for each measures: the time from
// navigation to the rewards shown (as the test sees it, and on the page's own clock from
// navigation start) and to the tree panel drawn, a trivial evaluate right after
// (how long the page stays busy), the longest main-thread task (PerformanceObserver
// "longtask", a regression guard), that each of 30 strokes updates the display (their median
// printed; the speed is tests/browser/bench.mjs's), the JS heap, and that the page's early
// tree worker downloaded the file (the page never fetched it). Then: a hash the explorer ignores
// drops the early read for the ?tree= file, a missing first tree is named with its HTTP
// status; and on the depth-8
// tree: the focus mode is the default, a collapsed subtree expands on a click, the wheel
// zooms, the shared URL reloads into the same view, and a large corrupt file (read by the
// page's tree worker) shows the reader's error and keeps the tree. Prints the table and
// "N passed, M failed"; exits non-zero on any failure.
import { readFile, mkdir, writeFile } from "node:fs/promises";
import { join, resolve } from "node:path";
import { tmpdir } from "node:os";
import { execFileSync } from "node:child_process";
import { existsSync } from "node:fs";
import { deepTree } from "./deep_trees.mjs";

import { checker, guard, launch, serve, strokeTimes } from "./harness.mjs";

const repo = resolve(new URL("../..", import.meta.url).pathname);
const dist = resolve(process.argv[2] ?? join(repo, "www/dist"));
const shots = resolve(process.argv[3] ?? join(repo, "target/screenshots"));
const trees = join(tmpdir(), `ddt-deep-trees-${process.pid}`);
// The native ddt-train, for the rewards of the blank image (trees over 256 KiB are read by the
// page's tree worker, so this checks that path against the command line).
const targetDir = process.env.CARGO_TARGET_DIR ?? join(repo, "target");
const ddtTrain = process.env.DDT_TRAIN_BIN ?? join(targetDir, "debug/ddt-train");
const DEPTHS = [6, 8, 10, 12];

await mkdir(trees, { recursive: true });
const sizes = {};
for (const d of DEPTHS) {
  const text = deepTree(d, d);
  sizes[d] = text.length;
  await writeFile(join(trees, `depth-${d}.json`), text);
}

const { server, base } = await serve(dist, [["deep", trees]]);
const { check, finish } = checker();

// Before any page script: record the longest main-thread task and when the rewards show.
const longTasks = () => {
  window.__longest = 0;
  new PerformanceObserver((list) => {
    for (const e of list.getEntries()) window.__longest = Math.max(window.__longest, e.duration);
  }).observe({ type: "longtask", buffered: true });
  // The page's own clock (from navigation start) when the rewards first show.
  new MutationObserver(() => {
    if (window.__shown === undefined && document.querySelector("#soft-reward")) window.__shown = performance.now();
  }).observe(document, { subtree: true, childList: true });
};

// Strokes on the draw pad: pointer event -> changed display, median of `n` (ms).
const strokeMedian = async (page, n) => (await strokeTimes(page, n))[Math.floor(n / 2)];

const browser = await launch();
const rows = [];
try {
  for (const d of DEPTHS) {
    const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.addInitScript(longTasks);
    const t0 = Date.now();
    await page.goto(`${base}/?tree=deep/depth-${d}.json`);
    await page.waitForSelector("#soft-reward", { timeout: 60000 });
    const rewardsMs = Date.now() - t0;
    const t1 = Date.now();
    await page.evaluate(() => 1);
    const busyMs = Date.now() - t1;
    await page.waitForSelector("#tree-svg", { timeout: 60000 });
    const panelMs = Date.now() - t0;
    await strokeMedian(page, 10); // warm-up: the first strokes of a page run before wasm tiers up
    const strokes = await strokeTimes(page, 30);
    const stroke = strokes[15];
    const longest = await page.evaluate(() => window.__longest);
    const shownMs = await page.evaluate(() => Math.round(window.__shown));
    const cdp = await page.context().newCDPSession(page);
    await cdp.send("Performance.enable");
    const { metrics } = await cdp.send("Performance.getMetrics");
    const heap = (metrics.find((m) => m.name === "JSHeapUsedSize")?.value ?? 0) / 2 ** 20;
    const drawn = await page.$eval("#tree-svg", (s) => Number(s.dataset.drawn));
    if (existsSync(ddtTrain)) {
      await page.click("#clear-pad");
      const shown = Number(await page.textContent("#soft-reward"));
      const blank = join(trees, "blank.json");
      await writeFile(blank, JSON.stringify(new Array(784).fill(0)));
      const native = JSON.parse(execFileSync(ddtTrain, ["inspect", join(trees, `depth-${d}.json`), "--state", blank], { maxBuffer: 1 << 26 }).toString());
      check(`depth ${d}: the blank image's soft reward equals native ddt-core's`, Math.abs(shown - native.soft_reward) <= 5e-5, `${shown} vs ${native.soft_reward}`);
    } else {
      check("native ddt-train available for the comparison", false, ddtTrain);
    }
    rows.push({ depth: d, nodes: 2 ** d - 1, mb: sizes[d] / 1e6, rewardsMs, shownMs, panelMs, busyMs, longest, stroke, heap, drawn });
    check(`depth ${d}: no page errors`, errors.length === 0, errors.join(" | "));
    // Behaviour, not speed (tests/browser/bench.mjs measures that): every stroke changed the
    // display before strokeTimes' 2 s timeout.
    check(`depth ${d}: each of 30 strokes updates the display`, strokes[29] < 2000, `slowest ${strokes[29].toFixed(1)} ms`);
    // The target is 100 ms (measured 0-112 ms on a busy 2-core machine, the largest during the
    // explorer's start); the bound leaves room for that and catches a return of the
    // main-thread parse (about 1.1 s at depth 12) or of a put-back in one task (150 ms).
    guard(check, `depth ${d}: the longest main-thread task`, longest, 250);
    // The page's own early worker downloaded it: the page never fetched the file itself.
    const fetchedByPage = await page.evaluate((n) => performance.getEntriesByType("resource").some((e) => e.name.endsWith(n)), `depth-${d}.json`);
    check(`depth ${d}: downloaded and read by the tree worker the page starts first`, !fetchedByPage);
    if (d === 12) await (await page.$(".tree-view")).screenshot({ path: join(shots, "deep-12-focus.png") });
    await page.close();
  }
  console.log("| depth | nodes | JSON | rewards shown after | (page clock) | tree panel after | busy after load (a trivial evaluate) | longest main-thread task | stroke -> display (median of 30) | JS heap | slots drawn |");
  console.log("|---|---|---|---|---|---|---|---|---|---|---|");
  for (const r of rows) {
    console.log(`| ${r.depth} | ${r.nodes} | ${r.mb.toFixed(1)} MB | ${r.rewardsMs} ms | ${r.shownMs} ms | ${r.panelMs} ms | ${r.busyMs} ms | ${r.longest.toFixed(0)} ms | ${r.stroke.toFixed(1)} ms | ${r.heap.toFixed(1)} MiB | ${r.drawn} |`);
  }
  await writeFile(join(shots, "deep-trees.json"), JSON.stringify(rows, null, 2));

  // The early read is dropped when the explorer settles on another file (a hash it ignores),
  // and reports an HTTP error as the explorer would.
  {
    const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
    await page.goto(`${base}/?tree=deep/depth-6.json#tree=%ZZ`);
    await page.waitForSelector("#soft-reward", { timeout: 30000 });
    const name = await page.textContent("#tree-name");
    const fetched = await page.evaluate(() => performance.getEntriesByType("resource").some((e) => e.name.endsWith("depth-6.json")));
    check("a hash the explorer ignores: its ?tree= file is shown, read by the page", name.includes("depth-6.json") && fetched, `${name}, fetched by the page: ${fetched}`);
    await page.goto(`${base}/?tree=deep/missing.json`);
    await page.waitForSelector("#load-error", { timeout: 30000 }).catch(() => {});
    const err = (await page.textContent("#load-error").catch(() => "")) ?? "";
    check("a missing first tree is named with its HTTP status", err.includes("deep/missing.json") && err.includes("HTTP 404"), err);
    await page.close();
  }

  // Navigation on the depth-8 tree.
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  await page.goto(`${base}/?tree=deep/depth-8.json`);
  await page.waitForSelector("#tree-svg", { timeout: 30000 });
  const panel = () => page.$eval("#tree-panel", (p) => ({ mode: p.dataset.mode, expanded: p.dataset.expanded, zoom: p.dataset.zoom, centre: p.dataset.centre }));
  const start = await panel();
  check("a depth-8 tree opens in focus mode", start.mode === "focus", JSON.stringify(start));
  const collapsed = await page.$$eval(".collapsed", (els) => els.map((e) => Number(e.dataset.node)));
  check("focus mode collapses each path node's sibling subtree", collapsed.length === 7, `${collapsed.length} collapsed`);
  const target = collapsed[0];
  await page.click(`#collapsed-${target}`);
  await page.waitForFunction((t) => document.querySelector("#tree-panel").dataset.expanded.split(",").includes(String(t)), target, { timeout: 5000 }).catch(() => {});
  const kids = await page.$$eval(`[data-node="${2 * target + 1}"], [data-node="${2 * target + 2}"]`, (els) => els.length);
  check("a click expands a collapsed subtree into its two children", (await panel()).expanded.split(",").includes(String(target)) && kids === 2, `${JSON.stringify(await panel())}, ${kids} children`);
  const box = await (await page.$("#tree-panel")).boundingBox();
  await page.mouse.move(box.x + 0.3 * box.width, box.y + 0.4 * box.height);
  await page.mouse.wheel(0, -300);
  await page.waitForFunction(() => Number(document.querySelector("#tree-panel").dataset.zoom) > 1, null, { timeout: 5000 }).catch(() => {});
  const zoomed = await panel();
  check("the wheel zooms about the cursor", Number(zoomed.zoom) > 1.9 && zoomed.centre !== "0.50000,0.50000", JSON.stringify(zoomed));
  await (await page.$(".tree-view")).screenshot({ path: join(shots, "deep-8-expanded-zoomed.png") });
  // The hash is written at most every 250 ms.
  await page.waitForFunction(() => location.hash.includes("zoom=") && location.hash.includes("open="), null, { timeout: 5000 }).catch(() => {});
  const shared = await page.evaluate(() => location.href);
  const page2 = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  await page2.goto(shared);
  await page2.waitForSelector("#tree-svg", { timeout: 30000 });
  const again = await page2.$eval("#tree-panel", (p) => ({ mode: p.dataset.mode, expanded: p.dataset.expanded, zoom: p.dataset.zoom, centre: p.dataset.centre }));
  check("the shared URL reloads into the same view", JSON.stringify(again) === JSON.stringify(zoomed), `${JSON.stringify(again)} vs ${JSON.stringify(zoomed)}`);
  // Whole-tree mode and back; "fit" resets the camera.
  await page2.click("#mode-toggle");
  const whole = await page2.$eval("#tree-svg", (s) => Number(s.dataset.drawn));
  check("the whole depth-8 tree is 511 slots", whole === 511, `${whole} drawn`);
  // Keys on the focused panel: + zooms, an arrow pans, 0 fits.
  await page2.focus("#tree-panel");
  await page2.keyboard.press("+");
  await page2.keyboard.press("ArrowRight");
  const keyed = await page2.$eval("#tree-panel", (p) => ({ zoom: Number(p.dataset.zoom), centre: p.dataset.centre }));
  await page2.keyboard.press("0");
  const fitted = await page2.$eval("#tree-panel", (p) => p.dataset.zoom);
  check("keys zoom, pan and fit", keyed.zoom > 1.2 && fitted === "1.0000", `${JSON.stringify(keyed)} then ${fitted}`);
  // A pinch: two pointers down, one moves away from the other (touch events as the browser
  // makes them from fingers).
  await page2.evaluate(() => {
    const el = document.querySelector("#tree-panel");
    const r = el.getBoundingClientRect();
    const ev = (type, id, x, y) => el.dispatchEvent(new PointerEvent(type, { bubbles: true, pointerId: id, pointerType: "touch", isPrimary: id === 1, buttons: type === "pointerup" ? 0 : 1, clientX: r.left + x * r.width, clientY: r.top + y * r.height }));
    ev("pointerdown", 1, 0.4, 0.5);
    ev("pointerdown", 2, 0.5, 0.5);
    ev("pointermove", 2, 0.6, 0.5);
    ev("pointerup", 2, 0.6, 0.5);
    ev("pointerup", 1, 0.4, 0.5);
  });
  await page2.waitForFunction(() => Number(document.querySelector("#tree-panel").dataset.zoom) > 1, null, { timeout: 3000 }).catch(() => {});
  const pinched = await page2.$eval("#tree-panel", (p) => Number(p.dataset.zoom));
  check("a pinch zooms (fingers twice as far apart: x2, within whole-pixel rounding)", Math.abs(pinched - 2) < 0.05, `${pinched}`);
  await page2.click("#fit");
  check("fit shows the whole drawing", (await page2.$eval("#tree-panel", (p) => p.dataset.zoom)) === "1.0000");
  await (await page2.$(".tree-view")).screenshot({ path: join(shots, "deep-8-whole.png") });
  // A large corrupt file (read by the worker) shows the reader's message and keeps the tree.
  const cut = join(trees, "truncated-depth-10.json");
  const full = await readFile(join(trees, "depth-10.json"), "utf8");
  await writeFile(cut, full.slice(0, Math.floor(full.length / 2)));
  await page2.setInputFiles("#tree-file", cut);
  await page2.waitForSelector("#load-error", { timeout: 30000 }).catch(() => {});
  const err = (await page2.textContent("#load-error").catch(() => "")) ?? "";
  check("a large corrupt file shows the reader's error", err.includes("truncated-depth-10.json") && err.includes("EOF"), err.slice(0, 200));
  check("and the previous tree stays", (await page2.textContent("#tree-name")).includes("depth-8.json"));
} finally {
  await browser.close();
  server.close();
}
finish();
