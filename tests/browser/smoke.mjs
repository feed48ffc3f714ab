// Real-browser smoke test of the built explorer (www/dist), in headless Debian Chromium driven
// by playwright-core (installed by scripts/setup.sh; no browser download).
//
//   node tests/browser/smoke.mjs [DIST_DIR] [SCREENSHOT_DIR]
//
// Serves DIST_DIR (default www/dist) on 127.0.0.1 with shared/tests/fixtures under /fixtures/,
// loads the golden CartPole tree, and checks that the app mounted, that the displayed soft and
// argmax rewards are the hand-computed golden numbers, that moving a slider updates them, that
// a corrupt upload shows ddt-core's error and keeps the tree, and that the console shows no
// errors; then, on the bundled depth-4 MNIST tree, paints a stroke with synthetic pointer events
// and checks the displayed rewards and routing against the native ddt-train's output for the same
// 28x28 image (read back from the URL hash, which holds it exactly), reloads the shared URL,
// checks that each of 100 strokes updates the display, loads sample digits and checks
// the traces and the disabled Atari panel; then loads the bundled Breakout tree, clicks a recorded
// stack, compares rewards and routing with the native ddt-train again, checks its traces and guards
// the median of 20 stack loads. Timings here are regression guards; tests/browser/bench.mjs
// measures the speed. Screenshots go to SCREENSHOT_DIR (default target/screenshots). Prints
// "N passed, M failed" and exits non-zero on any failure.
import { mkdir, writeFile } from "node:fs/promises";
import { join, resolve } from "node:path";
import { tmpdir } from "node:os";
import { execFileSync } from "node:child_process";
import { existsSync } from "node:fs";

import { checker, guard, launch, serve, stackTimes as stackTimesOf, strokeTimes } from "./harness.mjs";

const repo = resolve(new URL("../..", import.meta.url).pathname);
const dist = resolve(process.argv[2] ?? join(repo, "www/dist"));
const shots = resolve(process.argv[3] ?? join(repo, "target/screenshots"));
const fixtures = join(repo, "shared/tests/fixtures");
// The native ddt-train (ddt-core's inference on the command line) for the paint-and-compare test.
const targetDir = process.env.CARGO_TARGET_DIR ?? join(repo, "target");
const ddtTrain = process.env.DDT_TRAIN_BIN ?? join(targetDir, "debug/ddt-train");
// Regression guard (ms): above tests/browser/bench.mjs's spread on an idle 2-core machine
// (6.8-8.8 ms over 5 rounds), below the 28.5 ms of thumbnails made on every redraw.
const STACK_GUARD_MS = 20;
const { server, base } = await serve(dist, [["fixtures", fixtures]]);
const { check, finish } = checker();

await mkdir(shots, { recursive: true });
const browser = await launch();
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
  // The edge probe: the preferred pole angle at x = -2.4, the current x (0) and +2.4, the same
  // numbers as the native `ddt-train rl cartpole-probe`.
  const probe = await page.$$eval("#edge-probe li", (els) => els.map((e) => e.textContent));
  check("the edge probe lists both edges and the current x", probe.length === 3 && probe[0].startsWith("left edge, x = -2.40:") && probe[1].startsWith("now, x = +0.00:") && probe[2].startsWith("right edge, x = +2.40:"), probe.join(" | "));
  if (existsSync(ddtTrain)) {
    const out = execFileSync(ddtTrain, ["rl", "cartpole-probe", "--model", join(fixtures, "cartpole_depth2_crl.json"), "--x", "-2.4,0,2.4"]).toString();
    const nativeDeg = [...out.matchAll(/x = [+-][0-9.]+: ([+-][0-9.]+) deg/g)].map((m) => m[1]);
    const shownDeg = probe.map((l) => (l.match(/: ([+-][0-9.]+)°/) ?? [])[1]);
    check("edge probe angles equal native ddt-train's", nativeDeg.length === 3 && nativeDeg.every((d, i) => d === shownDeg[i]), `${shownDeg} vs ${nativeDeg}`);
  } else {
    check("native ddt-train available for the probe comparison", false, ddtTrain);
  }
  await page.screenshot({ path: join(shots, "smoke-cartpole.png"), fullPage: true });

  // Move the pole-angle slider to ln(3)/10 = 0.10986: p(left) at the root becomes 0.75.
  await page.$eval("#feature-1", (el) => { el.value = "0.10986123"; el.dispatchEvent(new Event("input", { bubbles: true })); });
  await page.waitForFunction(() => document.querySelector("#p-left-0")?.textContent.includes("0.750"), null, { timeout: 5000 }).catch(() => {});
  const p0 = await page.textContent("#p-left-0");
  check("slider updates routing live", p0.includes("0.750"), p0);

  // A click on a node's 2-D map sets (cart position, pole angle): 75% across, 25% down of
  // ranges [-4.8, 4.8] x [-0.42, 0.42] is (2.4, 0.21).
  const box = await (await page.$("#map-0")).boundingBox();
  await page.mouse.click(box.x + 0.75 * box.width, box.y + 0.25 * box.height);
  await page.waitForFunction(() => document.querySelectorAll(".slider .num")[0]?.textContent !== "+0.000", null, { timeout: 5000 }).catch(() => {});
  const nums = await page.$$eval(".slider .num", (els) => els.map((e) => Number(e.textContent)));
  // Pointer coordinates are whole CSS pixels: allow one pixel of the map.
  const okX = Math.abs(nums[0] - 2.4) <= 9.6 / box.width, okY = Math.abs(nums[1] - 0.21) <= 0.84 / box.height;
  check("a click on a routing map sets the point", okX && okY, `${nums.join(" ")} (map ${box.width.toFixed(1)} px)`);
  const qBars = await page.$$eval("#leaf-q-0 rect", (r) => r.length);
  check("CRL leaves show their class distribution", qBars >= 2, `${qBars} bars`);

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


  // --- MNIST: paint, compare with native ddt-core, share, time. ---
  const mnist = "trees/mnist-0-9.json";
  await page.goto(`${base}/?tree=${mnist}`);
  await page.waitForSelector("#draw-pad", { timeout: 15000 });
  await page.waitForSelector("#sample-3", { timeout: 15000 });
  const blankSoft = (await page.textContent("#soft-reward")).trim();
  await page.waitForFunction(() => location.hash.includes("x=u8:"), null, { timeout: 5000 }).catch(() => {});
  const blankHash = await page.evaluate(() => location.hash);
  // A synthetic stroke: pointerdown, moves along a "7", pointerup (pad coordinates in 0..1).
  const stroke = async (points) => page.evaluate((pts) => {
    const pad = document.querySelector("#draw-pad");
    const r = pad.getBoundingClientRect();
    const ev = (type, [x, y]) => new PointerEvent(type, { bubbles: true, pointerId: 1, pointerType: "pen", buttons: type === "pointerup" ? 0 : 1, clientX: r.left + x * r.width, clientY: r.top + y * r.height });
    pad.dispatchEvent(ev("pointerdown", pts[0]));
    for (const p of pts.slice(1)) pad.dispatchEvent(ev("pointermove", p));
    pad.dispatchEvent(ev("pointerup", pts[pts.length - 1]));
  }, points);
  await stroke([[0.3, 0.25], [0.5, 0.25], [0.7, 0.25], [0.6, 0.45], [0.5, 0.65], [0.45, 0.8]]);
  // The hash is written at most every 250 ms: wait for the painted image to reach it.
  await page.waitForFunction((h) => location.hash !== h && location.hash.includes("x=u8:"), blankHash, { timeout: 5000 }).catch(() => {});
  const hash = await page.evaluate(() => location.hash);
  const x = new URLSearchParams(hash.slice(1)).get("x") ?? "";
  const levels = Buffer.from(x.replace(/^u8:/, ""), "base64url");
  check("the hash holds the painted 28x28 image", levels.length === 784 && levels.some((v) => v > 0), `${levels.length} bytes`);
  const shown = await page.evaluate(() => ({
    soft: Number(document.querySelector("#soft-reward").textContent),
    argmax: Number(document.querySelector("#argmax-reward").textContent),
    routing: [...document.querySelectorAll("[id^=p-left-]")].sort((a, b) => Number(a.id.slice(7)) - Number(b.id.slice(7))).map((e) => Number(e.textContent.replace("p(L) ", ""))),
  }));
  check("painting changes the reward", String(shown.soft.toFixed(4)) !== blankSoft, `${blankSoft} -> ${shown.soft}`);
  if (existsSync(ddtTrain)) {
    const stateFile = join(tmpdir(), "ddt-painted-state.json");
    await writeFile(stateFile, JSON.stringify([...levels].map((v) => v / 255)));
    const native = JSON.parse(execFileSync(ddtTrain, ["inspect", join(repo, "www", mnist), "--state", stateFile]).toString());
    check("displayed soft reward equals native ddt-core", Math.abs(shown.soft - native.soft_reward) <= 5e-5, `${shown.soft} vs ${native.soft_reward}`);
    check("displayed argmax reward equals native ddt-core", Math.abs(shown.argmax - native.argmax_reward) <= 5e-5, `${shown.argmax} vs ${native.argmax_reward}`);
    const worst = Math.max(...native.routing.map((p, i) => Math.abs(p - shown.routing[i])));
    check("displayed routing (15 nodes) equals native ddt-core", shown.routing.length === 15 && worst <= 5e-4, `worst ${worst}`);
  } else {
    check("native ddt-train available for the comparison", false, ddtTrain);
  }
  await page.screenshot({ path: join(shots, "smoke-mnist-paint.png"), fullPage: true });

  // The shared URL restores the same view.
  const shared = await page.evaluate(() => location.href);
  const page2 = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  await page2.goto(shared);
  await page2.waitForSelector("#soft-reward", { timeout: 15000 });
  await page2.waitForFunction((v) => Number(document.querySelector("#soft-reward")?.textContent) === v, shown.soft, { timeout: 5000 }).catch(() => {});
  const soft2 = Number(await page2.textContent("#soft-reward"));
  check("a shared URL restores tree and drawing", soft2 === shown.soft && (await page2.textContent("#tree-name")).includes(mnist), `${soft2} vs ${shown.soft}`);
  await page2.close();

  // 100 strokes: from the pointer event to the updated display, median (performance.now).
  const times = await strokeTimes(page, 100, { seed: 7, timeoutMs: 500 });
  const median = times[50];
  console.log(`stroke -> display (depth-4 MNIST tree, 100 strokes): median ${median.toFixed(2)} ms, p90 ${times[90].toFixed(2)} ms, max ${times[99].toFixed(2)} ms`);
  // Behaviour, not speed (tests/browser/bench.mjs measures that): every stroke changed the
  // display before the 500 ms timeout.
  check("each of 100 strokes updates the display", times[99] < 500, `slowest ${times[99].toFixed(1)} ms`);

  // Sample digits and traces; the Atari panel says why it is disabled.
  const beforeSample = await page.textContent("#soft-reward");
  await page.click("#sample-3");
  await page.waitForFunction((b) => document.querySelector("#soft-reward").textContent !== b, beforeSample, { timeout: 5000 }).catch(() => {});
  check("a sample digit loads", (await page.textContent("#soft-reward")) !== beforeSample);
  const traceCells = await page.$$eval("#trace-node-0 img", (imgs) => imgs.length);
  check("node 0's synthetic trace shows 5 samples", traceCells === 5, `${traceCells}`);
  const atari = (await page.textContent("#atari-reason").catch(() => "")) ?? "";
  check("the Atari panel is disabled with its reason", atari.includes("pick a Breakout or BeamRider tree"), atari);
  await page.screenshot({ path: join(shots, "smoke-mnist-traces.png"), fullPage: true });

  // --- Atari: the bundled Breakout tree on its recorded stacks, compared with native ddt-core. ---
  const atariTree = "trees/atari-breakout.json";
  await page.goto(`${base}/?tree=${atariTree}`);
  await page.waitForSelector("#stack-3", { timeout: 15000 });
  check("the Atari panel shows the current stack's frames", (await page.$$("#atari-frames img")).length === 1);
  const beforeStack = await page.textContent("#soft-reward");
  await page.click("#stack-7");
  await page.waitForFunction((b) => document.querySelector("#soft-reward").textContent !== b, beforeStack, { timeout: 5000 }).catch(() => {});
  await page.waitForFunction(() => location.hash.includes("x=u8:"), null, { timeout: 5000 }).catch(() => {});
  await page.waitForTimeout(400); // the hash follows at most 250 ms later
  const stackHash = await page.evaluate(() => location.hash);
  const stackLevels = Buffer.from((new URLSearchParams(stackHash.slice(1)).get("x") ?? "").replace(/^u8:/, ""), "base64url");
  check("the hash holds the 4x84x84 stack", stackLevels.length === 4 * 84 * 84, `${stackLevels.length} bytes`);
  const shownStack = await page.evaluate(() => ({
    soft: Number(document.querySelector("#soft-reward").textContent),
    argmax: Number(document.querySelector("#argmax-reward").textContent),
    routing: [...document.querySelectorAll("[id^=p-left-]")].sort((a, b) => Number(a.id.slice(7)) - Number(b.id.slice(7))).map((e) => Number(e.textContent.replace("p(L) ", ""))),
  }));
  if (existsSync(ddtTrain)) {
    const stateFile = join(tmpdir(), "ddt-atari-state.json");
    await writeFile(stateFile, JSON.stringify([...stackLevels].map((v) => v / 255)));
    const native = JSON.parse(execFileSync(ddtTrain, ["inspect", join(repo, "www", atariTree), "--state", stateFile], { maxBuffer: 1 << 26 }).toString());
    check("Atari: displayed soft reward equals native ddt-core", Math.abs(shownStack.soft - native.soft_reward) <= 5e-5, `${shownStack.soft} vs ${native.soft_reward}`);
    const worst = Math.max(...native.routing.map((p, i) => Math.abs(p - shownStack.routing[i])));
    check("Atari: displayed routing (3 nodes) equals native ddt-core", shownStack.routing.length === 3 && worst <= 5e-4, `worst ${worst}`);
  } else {
    check("native ddt-train available for the Atari comparison", false, ddtTrain);
  }
  const stackCells = await page.$$eval("#trace-node-0 img", (imgs) => imgs.length);
  check("Atari: node 0's synthetic trace shows 5 recorded stacks", stackCells === 5, `${stackCells}`);
  // Load a stack -> updated display (forward of 3 conv nodes, frames redrawn), median of 20.
  const stackTimes = await stackTimesOf(page, 20);
  console.log(`Atari stack -> display (depth-2 sophisticated tree, 20 loads): median ${stackTimes[10].toFixed(2)} ms, max ${stackTimes[19].toFixed(2)} ms`);
  // Node thumbnails are made once per tree, not on every redraw: without that cache this
  // median read 27.8-28.5 ms (docs/testing.md).
  check("each of 20 stack loads updates the display", stackTimes[19] < 1000, `slowest ${stackTimes[19].toFixed(1)} ms`);
  guard(check, "Atari stack -> display median on the bundled Breakout tree", stackTimes[10], STACK_GUARD_MS);
  await page.screenshot({ path: join(shots, "smoke-atari.png"), fullPage: true });

  check("console shows no errors", consoleErrors.length === 0, consoleErrors.join(" | "));
} catch (e) {
  check("smoke run", false, String(e));
} finally {
  await browser.close();
  server.close();
}
finish("browser: ");
