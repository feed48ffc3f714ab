// The label tab on an Atari pool, in headless Debian Chromium (release wasm, www/dist):
//
//   node tests/browser/label_atari.mjs POOL [DIST_DIR] [SCREENSHOT_DIR] [LABELS]
//
// POOL is a dataset file of 4x84x84 frame stacks (`record_atari.py`, best compacted with
// `ddt-train data compact`). Opens it with ?label=, labels LABELS pairs (default 20) with key
// presses that follow the true returns (the file's `snippet_returns`), and measures, from the
// first answer until a tree of all the answers has trained 5 s more: the gaps between animation frames (longest and 99th
// percentile) and the longest main-thread task (PerformanceObserver "longtask"). Checks the
// clip plays, a tree arrives from the 10th answer with its snippet rewards, and guards (bounds
// for regressions, not speed claims) the longest wait for a new tree view from the first tree
// to the last answer (training runs all that while: every answer restarts it; the worker aims
// at one a second) and the page's frame gaps: none over 250 ms, 99% within 100 ms (6 frames at
// 60 Hz; harness.mjs says why). Prints the numbers and "N passed, M failed"; exits non-zero on any failure.
import { readFile, mkdir, writeFile } from "node:fs/promises";
import { basename, dirname, join, resolve } from "node:path";

import { checker, checkFrameGaps, guard, launch, serve, tensor } from "./harness.mjs";

const repo = resolve(new URL("../..", import.meta.url).pathname);
if (!process.argv[2]) {
  console.error("usage: node tests/browser/label_atari.mjs POOL [DIST_DIR] [SCREENSHOT_DIR] [LABELS]");
  process.exit(2);
}
const pool = resolve(process.argv[2]);
const dist = resolve(process.argv[3] ?? join(repo, "www/dist"));
const shots = resolve(process.argv[4] ?? join(repo, "target/screenshots"));
const LABELS = Number(process.argv[5] ?? 20);
// Regression guard (ms) on the longest wait between tree views; the worker aims at one a second.
const TREE_WAIT_GUARD_MS = 2500;

// Before any page script: frame gaps and the longest task, once asked to record.
const recorders = () => {
  window.__gaps = [];
  window.__recording = false;
  window.__longest = 0;
  window.__treesAt = [];
  let last = performance.now();
  let shown;
  const tick = (t) => {
    if (window.__recording) window.__gaps.push(t - last);
    last = t;
    // A frame that shows a new tree (the view's count of trees shown changed).
    const n = document.querySelector("#label-view")?.dataset.treesShown;
    if (window.__recording && n !== shown && Number(n) > 0) window.__treesAt.push(t);
    shown = n;
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
  new PerformanceObserver((list) => {
    if (!window.__recording) return;
    for (const e of list.getEntries()) window.__longest = Math.max(window.__longest, e.duration);
  }).observe({ type: "longtask" });
};

await mkdir(shots, { recursive: true });
const returns = tensor(await readFile(pool), "snippet_returns");
const { server, base } = await serve(dist, [["atari", dirname(pool)]]);
const { check, finish } = checker();
const hooks = (page) => page.$eval("#label-view", (v) => ({ ...v.dataset }));

const browser = await launch();
const result = { pool: basename(pool), labels: LABELS };
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 1000 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.addInitScript(recorders);
  const t0 = Date.now();
  await page.goto(`${base}/?label=atari/${encodeURIComponent(basename(pool))}`);
  await page.waitForSelector("#label-view[data-pair-index]", { timeout: 60000 });
  result.openMs = Date.now() - t0;
  check("the Atari pool opens on a pair", (await hooks(page)).pairIndex !== undefined);
  await page.selectOption("#strategy", "random");
  const frame = () => page.$eval(".snippet canvas.clip", (c) => c.toDataURL());
  const first = await frame();
  await page.waitForTimeout(300);
  check("the clip plays (its canvas changes)", (await frame()) !== first);
  await page.evaluate(() => { window.__recording = true; });
  for (let k = 0; k < LABELS; k++) {
    await page.waitForFunction((n) => {
      const v = document.querySelector("#label-view");
      return v && Number(v.dataset.labelled) === n && v.dataset.leftSnippet !== undefined;
    }, k, { timeout: 20000 }).catch(async (e) => { console.log(`at answer ${k}:`, JSON.stringify(await hooks(page)), await page.textContent("#label-progress")); throw e; });
    const h = await hooks(page);
    const l = returns[Number(h.leftSnippet)], r = returns[Number(h.rightSnippet)];
    await page.keyboard.press(l > r ? "ArrowLeft" : r > l ? "ArrowRight" : "ArrowDown");
    // A person takes a second or more per pair; the tree trains meanwhile.
    await page.waitForTimeout(700);
  }
  // The longest wait for a new tree from the first one to the last answer.
  result.longestTreeWaitMs = await page.evaluate(() => {
    const end = performance.now();
    const at = window.__treesAt.filter((t) => t <= end);
    return at.length ? Math.max(...at.slice(1).map((t, i) => t - at[i]), end - at[at.length - 1]) : Infinity;
  });
  // The worker posts the tree in training as it stands when no better one would come for
  // LIVE_EVERY_MS (850 ms); without those mid-epoch trees the view waits for whole epochs.
  guard(check, "the longest wait between tree views while training runs", result.longestTreeWaitMs, TREE_WAIT_GUARD_MS);
  // An Atari epoch takes seconds in the browser: the window ends once a tree of every answer
  // is on screen and has trained 5 s more (the rest of the training works the same way).
  await page.waitForFunction((n) => document.querySelector("#label-tree-status")?.textContent.includes(` on ${n} labels`), LABELS, { timeout: 300000 });
  await page.waitForSelector("#left-sum", { timeout: 60000 });
  await page.waitForTimeout(5000);
  [result.maxFrameGapMs, result.p99FrameGapMs, result.frames, result.longestTaskMs] = await page.evaluate(() => {
    window.__recording = false;
    const g = [...window.__gaps].sort((a, b) => a - b);
    return [g[g.length - 1], g[Math.floor(0.99 * (g.length - 1))], g.length, window.__longest];
  });
  const done = await hooks(page);
  result.agreement = Number(done.agreement);
  result.updateMs = Number(done.updateMs);
  check("a tree trained on the answers shows the snippets' summed rewards", Number.isFinite(Number(await page.textContent("#left-sum"))));
  check("no page errors", errors.length === 0, errors.join(" | "));
  await page.screenshot({ path: join(shots, "label-atari.png"), fullPage: true });
  console.log(`label tab, Atari: opened in ${result.openMs} ms; ${LABELS} answers; frame gaps from the first answer to 5 s after a tree of all of them: longest ${result.maxFrameGapMs.toFixed(1)} ms, 99th percentile ${result.p99FrameGapMs.toFixed(1)} ms of ${result.frames}; longest main-thread task ${result.longestTaskMs.toFixed(0)} ms; last answer -> tree view ${result.updateMs} ms; longest wait between trees ${result.longestTreeWaitMs.toFixed(0)} ms; held-out agreement ${result.agreement}%`);
  await writeFile(join(shots, "label-atari.json"), JSON.stringify(result, null, 2));
  checkFrameGaps(check, result);
} finally {
  await browser.close();
  server.close();
}
finish();
