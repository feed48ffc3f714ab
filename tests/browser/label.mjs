// The label tab in headless Debian Chromium (release wasm, www/dist):
//
//   node tests/browser/label.mjs [DIST_DIR] [SCREENSHOT_DIR]
//
// Opens the bundled CartPole pool (?label=pools/cartpole.safetensors) and labels 100 pairs with
// key presses that follow the true returns (read from the pool file's `snippet_returns` through
// the view's data-left-snippet / data-right-snippet hooks), reloading the page half-way. Checks:
// the reload keeps every label; the tree trained in the page agrees with >= 90% of the held-out
// labels; the downloaded labels train natively (`ddt-train train`) to >= 95% on the standard
// CartPole validation pairs (`data create cartpole --seed 0`); a corrupt file keeps the
// session. Measures the longest gap between animation frames while labelling and training, and
// answer -> updated tree view. Prints "N passed, M failed"; exits non-zero on any failure.
import { readFile, mkdir, writeFile } from "node:fs/promises";
import { join, resolve } from "node:path";
import { tmpdir } from "node:os";
import { execFileSync } from "node:child_process";
import { existsSync } from "node:fs";

import { checker, checkFrameGaps, launch, serve, tensor } from "./harness.mjs";

const repo = resolve(new URL("../..", import.meta.url).pathname);
const dist = resolve(process.argv[2] ?? join(repo, "www/dist"));
const shots = resolve(process.argv[3] ?? join(repo, "target/screenshots"));
const targetDir = process.env.CARGO_TARGET_DIR ?? join(repo, "target");
const ddtTrain = process.env.DDT_TRAIN_BIN ?? join(targetDir, "debug/ddt-train");
const work = join(tmpdir(), `ddt-label-test-${process.pid}`);
const LABELS = 100;

await mkdir(work, { recursive: true });
await mkdir(shots, { recursive: true });
const returns = tensor(await readFile(join(dist, "pools/cartpole.safetensors")), "snippet_returns");
const { server, base } = await serve(dist);
const { check, finish } = checker();

// Before any page script: the longest gap between animation frames, once asked to record.
const frameGaps = () => {
  window.__maxGap = 0;
  window.__gaps = [];
  window.__recording = false;
  let last = performance.now();
  const tick = (t) => {
    if (window.__recording) { window.__maxGap = Math.max(window.__maxGap, t - last); window.__gaps.push(t - last); }
    last = t;
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
};

const hooks = (page) => page.$eval("#label-view", (v) => ({ ...v.dataset }));
// Presses the key the true returns call for, once the pair on screen is a new one.
async function labelOne(page, previousLabelled) {
  await page.waitForFunction((n) => {
    const v = document.querySelector("#label-view");
    return v && Number(v.dataset.labelled) === n && v.dataset.leftSnippet !== undefined;
  }, previousLabelled, { timeout: 10000 });
  const h = await hooks(page);
  const l = returns[Number(h.leftSnippet)], r = returns[Number(h.rightSnippet)];
  await page.keyboard.press(l > r ? "ArrowLeft" : r > l ? "ArrowRight" : "ArrowDown");
}

const browser = await launch();
const result = {};
try {
  const context = await browser.newContext({ viewport: { width: 1280, height: 1000 }, acceptDownloads: true });
  const page = await context.newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.addInitScript(frameGaps);
  const url = `${base}/?label=pools/cartpole.safetensors`;
  await page.goto(url);
  await page.waitForSelector("#label-view[data-pair-index]", { timeout: 30000 });
  check("the label tab opens on a pair of the bundled CartPole pool", (await hooks(page)).pairIndex !== undefined);
  // Random pairs: "most uncertain" (the default, which the MNIST part below keeps) picks the
  // pairs the tree finds hardest, so its held-out answers are the hardest to agree with (90-100%
  // observed on 20); the agreement bound is about the tree, so the CartPole session draws at random.
  await page.selectOption("#strategy", "random");
  for (let k = 0; k < LABELS / 2; k++) await labelOne(page, k);
  await page.waitForFunction((n) => Number(document.querySelector("#label-view").dataset.labelled) === n, LABELS / 2);
  await page.screenshot({ path: join(shots, "label-cartpole.png"), fullPage: true });
  await page.reload();
  await page.waitForSelector("#label-view[data-pair-index]", { timeout: 30000 });
  const resumed = await hooks(page);
  check(`a reload half-way keeps every label (${LABELS / 2})`, Number(resumed.labelled) === LABELS / 2, JSON.stringify(resumed));
  await page.evaluate(() => { window.__recording = true; });
  const updates = [];
  for (let k = LABELS / 2; k < LABELS; k++) {
    await labelOne(page, k);
    const u = Number((await hooks(page)).updateMs);
    if (Number.isFinite(u)) updates.push(u);
  }
  // Training on all 100 labels runs to its end (early stopping); then read the numbers.
  await page.waitForFunction(() => document.querySelector("#label-tree-status")?.textContent.startsWith("tree trained on 100"), null, { timeout: 120000 });
  [result.maxFrameGapMs, result.p99FrameGapMs, result.frames] = await page.evaluate(() => {
    window.__recording = false;
    const g = [...window.__gaps].sort((a, b) => a - b);
    return [window.__maxGap, g[Math.floor(0.99 * (g.length - 1))], g.length];
  });
  const done = await hooks(page);
  result.longestSliceMs = Number(done.longestSliceMs);
  result.longestPublishMs = Number(done.longestPublishMs);
  result.agreement = Number(done.agreement);
  updates.sort((a, b) => a - b);
  result.answerToTreeMs = updates[Math.floor(updates.length / 2)];
  check(`the in-browser tree agrees with >= 90% of the held-out labels`, result.agreement >= 90, `${done.agreement}%`);
  // The foresight: the trees on screen predicted the answers before training on them (the
  // first trees, on 10-20 answers, are the weak ones), a number no answer chose.
  result.foresight = Number(done.foresight);
  check("the trees on screen predicted >= 75% of the answers before training on them", result.foresight >= 75, `${done.foresight}%`);
  check("no page errors", errors.length === 0, errors.join(" | "));
  await page.screenshot({ path: join(shots, "label-trained.png"), fullPage: true });

  // The downloaded labels, trained natively.
  const [download] = await Promise.all([page.waitForEvent("download"), page.click("#download-labels")]);
  const labels = join(work, "cartpole-labels.safetensors");
  await download.saveAs(labels);
  if (existsSync(ddtTrain)) {
    const run = (args) => execFileSync(ddtTrain, args, { maxBuffer: 1 << 26 }).toString();
    check("ddt-train data validate accepts the downloaded labels", run(["data", "validate", labels]).includes("valid"));
    const tree = join(work, "tree.json");
    run(["train", "--data", labels, "--seed", "0", "--runs", join(work, "runs"), "--progress", "none", "--out", tree]);
    const standard = join(work, "cartpole-seed0.safetensors");
    run(["data", "create", "cartpole", "--seed", "0", "--out", standard]);
    const evaluated = run(["eval", tree, "--data", standard]);
    result.nativeAccuracy = Number(/soft reward accuracy ([0-9.]+)%/.exec(evaluated)?.[1]);
    check("the downloaded labels train natively to >= 95% on the standard CartPole validation pairs", result.nativeAccuracy >= 95, evaluated.trim());
    const inspected = run(["data", "inspect", labels]);
    check("the downloaded file names its labeler human", inspected.includes("labeler: human"), inspected.split("\n")[2]);
  } else {
    check("native ddt-train available", false, ddtTrain);
  }

  // A corrupt file: the message, and the session stays.
  const bad = join(work, "corrupt.safetensors");
  await writeFile(bad, Buffer.from("this is not a dataset file"));
  await page.setInputFiles("#pool-file", bad);
  await page.waitForSelector("#label-error", { timeout: 10000 });
  const message = await page.textContent("#label-error");
  const after = await hooks(page);
  check("a corrupt file shows the reader's message naming the file", message.includes("corrupt.safetensors"), message);
  check("a corrupt file keeps the session", Number(after.labelled) === LABELS && (await page.textContent("#pool-name")).includes("cartpole"), JSON.stringify(after));
  await page.screenshot({ path: join(shots, "label-error.png"), fullPage: true });

  // The MNIST 0-3 pool: digits as strips; a tree from the 10th label on.
  await page.click("text=MNIST 0-3 pool");
  await page.waitForFunction(() => document.querySelector("#pool-name")?.textContent.includes("mnist-0-3"), null, { timeout: 30000 });
  await page.waitForSelector(".snippet img.strip", { timeout: 10000 });
  const mnistStart = Number((await hooks(page)).labelled);
  const digits = tensor(await readFile(join(dist, "pools/mnist-0-3.safetensors")), "snippet_returns");
  for (let k = 0; k < 12; k++) {
    await page.waitForFunction((n) => Number(document.querySelector("#label-view").dataset.labelled) === n, mnistStart + k, { timeout: 10000 });
    const h = await hooks(page);
    const l = digits[Number(h.leftSnippet)], r = digits[Number(h.rightSnippet)];
    await page.keyboard.press(l > r ? "ArrowLeft" : r > l ? "ArrowRight" : "=");
  }
  await page.waitForSelector("#left-sum", { timeout: 60000 });
  check("the MNIST 0-3 pool shows digit strips and trains a tree from the 10th label", true);
  // The tree is editable: depth 3 starts it over on the same answers.
  await page.selectOption("#tree-depth", "3");
  const deeper = await page.waitForFunction(() => document.querySelector(".text-tree")?.textContent.includes("depth 3"), null, { timeout: 60000 }).then(() => true, () => false);
  check("choosing depth 3 retrains a depth-3 tree on the same answers", deeper);
  // And its leaves: CRL over MNIST 0-3's rewards 0..3, with the routing penalty on.
  await page.selectOption("#tree-leaves", "crl");
  await page.check("#tree-penalty");
  const crl = await page.waitForFunction(() => document.querySelector(".text-tree")?.textContent.includes("depth 3, beta 1, 7 nodes, 8 leaves, CRL leaves, R = [0.0, 1.0, 2.0, 3.0]"), null, { timeout: 60000 }).then(() => true, () => false);
  check("choosing CRL leaves and the penalty retrains a CRL tree over the rewards 0..3", crl, await page.textContent(".text-tree").catch(() => "no tree text"));
  await page.screenshot({ path: join(shots, "label-mnist.png"), fullPage: true });

  // Speed: the measured numbers, for the note and docs/label-mode.
  console.log(`label tab: median answer -> updated tree view ${result.answerToTreeMs?.toFixed(1)} ms; frame gaps while labelling and training: longest ${result.maxFrameGapMs.toFixed(1)} ms, 99th percentile ${result.p99FrameGapMs.toFixed(1)} ms of ${result.frames} (longest training slice ${result.longestSliceMs} ms, longest tree update ${result.longestPublishMs} ms); agreement ${result.agreement}% (foresight ${result.foresight}%); native accuracy of the downloaded labels ${result.nativeAccuracy}%`);
  await writeFile(join(shots, "label.json"), JSON.stringify(result, null, 2));
  checkFrameGaps(check, result);
} finally {
  await browser.close();
  server.close();
}
finish();
