// The explorer's speed in headless Debian Chromium (release wasm, www/dist): a benchmark, not a
// test. It prints what it measured and how, with the spread over rounds; docs/performance.md quotes it.
// The test command's browser tests keep only regression guards, far above these numbers.
//
//   node tests/browser/bench.mjs [DIST_DIR] [ROUNDS] [OUT_JSON]
//
// Cases, each on a fresh page, ROUNDS rounds (default 5) of:
//   - first load: navigation to the bundled CartPole tree's rewards on screen (a page per round);
//   - stroke -> display on the bundled depth-4 MNIST tree (100 single-point strokes per round,
//     the median; tests/browser/harness.mjs strokeTimes: pointer event -> soft reward or tree
//     SVG changed, performance.now);
//   - the same on random deep trees of depth 6, 8, 10, 12 (tests/browser/deep_trees.mjs; 30
//     strokes per round after 10 warm-up strokes);
//   - Atari stack -> display on the bundled Breakout tree (20 clicks on recorded stacks per
//     round, the median).
// Prints, per case, the round medians and their min / median / max, and writes them as JSON to
// OUT_JSON (default target/bench/browser.json).
import { mkdir, writeFile } from "node:fs/promises";
import { dirname, join, resolve } from "node:path";
import { tmpdir } from "node:os";

import { deepTree } from "./deep_trees.mjs";
import { launch, serve, stackTimes, strokeTimes } from "./harness.mjs";

const repo = resolve(new URL("../..", import.meta.url).pathname);
const dist = resolve(process.argv[2] ?? join(repo, "www/dist"));
const ROUNDS = Number(process.argv[3] ?? 5);
const targetDir = process.env.CARGO_TARGET_DIR ?? join(repo, "target");
const outJson = resolve(process.argv[4] ?? join(targetDir, "bench/browser.json"));
const trees = join(tmpdir(), `ddt-bench-trees-${process.pid}`);
const DEPTHS = [6, 8, 10, 12];

await mkdir(trees, { recursive: true });
for (const d of DEPTHS) await writeFile(join(trees, `depth-${d}.json`), deepTree(d, d));
const { server, base } = await serve(dist, [["deep", trees]]);

const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor(xs.length / 2)];
const spread = (xs) => ({ min: Math.min(...xs), median: median(xs), max: Math.max(...xs) });

const cases = [
  { name: "stroke -> display, bundled depth-4 MNIST tree (median of 100 strokes)", url: "?tree=trees/mnist-0-9.json", ready: "#draw-pad", warm: 10, measure: (p) => strokeTimes(p, 100, { seed: 7, timeoutMs: 500 }) },
  ...DEPTHS.map((d) => ({ name: `stroke -> display, random depth-${d} tree (median of 30 strokes)`, url: `?tree=deep/depth-${d}.json`, ready: "#tree-svg", warm: 10, measure: (p) => strokeTimes(p, 30) })),
  { name: "Atari stack -> display, bundled Breakout tree (median of 20 loads)", url: "?tree=trees/atari-breakout.json", ready: "#stack-3", warm: 0, measure: (p) => stackTimes(p, 20) },
];

const browser = await launch();
const results = [];
try {
  console.log(`browser bench: ${ROUNDS} rounds per case, headless Chromium, ${dist}`);
  // First load: a fresh page per round, navigation to the golden CartPole tree's rewards shown.
  const loads = [];
  for (let r = 0; r < ROUNDS; r++) {
    const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
    const t0 = Date.now();
    await page.goto(`${base}/?tree=trees/cartpole.json`);
    await page.waitForSelector("#soft-reward", { timeout: 60000 });
    loads.push(Date.now() - t0);
    await page.close();
  }
  const l = spread(loads);
  results.push({ case: "first load -> rewards shown (bundled CartPole tree)", rounds: loads, ...l });
  console.log(`first load -> rewards shown (bundled CartPole tree): min ${l.min} / median ${l.median} / max ${l.max} ms over ${ROUNDS} pages (${loads.join(", ")})`);
  for (const c of cases) {
    const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
    await page.goto(`${base}/${c.url}`);
    await page.waitForSelector(c.ready, { timeout: 60000 });
    await page.waitForSelector("#soft-reward", { timeout: 60000 });
    if (c.warm) await strokeTimes(page, c.warm); // the first strokes run before wasm tiers up
    const rounds = [];
    for (let r = 0; r < ROUNDS; r++) rounds.push(median(await c.measure(page)));
    await page.close();
    const s = spread(rounds);
    results.push({ case: c.name, rounds, ...s });
    console.log(`${c.name}: min ${s.min.toFixed(2)} / median ${s.median.toFixed(2)} / max ${s.max.toFixed(2)} ms over ${ROUNDS} rounds (${rounds.map((m) => m.toFixed(1)).join(", ")})`);
  }
} finally {
  await browser.close();
  server.close();
}
await mkdir(dirname(outJson), { recursive: true });
await writeFile(outJson, JSON.stringify({ rounds: ROUNDS, results }, null, 2));
console.log(`wrote ${outJson}`);
