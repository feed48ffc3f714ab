// Real-browser test of the explorer's RLHF loop rounds (www/dist, `?loop=loops/cartpole-edge.json`,
// written by `ddt-train loop bundle`): the first round's tree and numbers appear; `]` and the
// slider step through the rounds, each round's tree replacing the shown one with the input
// kept; the edge probe's preferred lean at x = +2.4 equals the round's theta* in the bundle (the
// native loop's `rl cartpole-probe` number); `[` at round 0 stays there. Prints "N passed, M
// failed" and exits non-zero on any failure.
//
//   node tests/browser/loop.mjs [DIST_DIR] [SCREENSHOT_DIR]
import { mkdir, readFile } from "node:fs/promises";
import { join, resolve } from "node:path";

import { checker, launch, serve } from "./harness.mjs";

const repo = resolve(new URL("../..", import.meta.url).pathname);
const dist = resolve(process.argv[2] ?? join(repo, "www/dist"));
const shots = resolve(process.argv[3] ?? join(repo, "target/screenshots"));
const bundle = JSON.parse(await readFile(join(repo, "www/loops/cartpole-edge.json"), "utf8"));
const rounds = bundle.rounds;
const { server, base } = await serve(dist);
const { check, finish } = checker();
await mkdir(shots, { recursive: true });
const browser = await launch();
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  await page.goto(`${base}/?loop=loops/cartpole-edge.json`);
  await page.waitForSelector("#loop-summary", { timeout: 20000 });
  const summary = () => page.textContent("#loop-summary");
  const rightEdge = async () => {
    const line = await page.$$eval("#edge-probe li", (els) => els.map((e) => e.textContent)[2] ?? "");
    return Number((line.match(/: ([+-][0-9.]+)°/) ?? [])[1]);
  };
  const waitRound = (k) => page.waitForFunction((k) => document.querySelector("#loop-summary")?.textContent.startsWith(`round ${k}:`), k, { timeout: 5000 }).then(() => true, () => false);
  check("round 0 is shown first", (await summary()).startsWith("round 0:"), await summary());
  check("the tree is named by the bundle and round", (await page.textContent("#tree-name")).includes("loops/cartpole-edge.json (round 0)"));
  const near = (a, b) => Math.abs(a - b) < 0.006;
  check("the edge probe says round 0's theta*", near(await rightEdge(), rounds[0].record.theta_star_degrees), `${await rightEdge()} vs ${rounds[0].record.theta_star_degrees}`);
  // A state of the user's own: the pole-angle slider moved; it stays through the rounds.
  await page.$eval("#feature-1", (el) => { el.value = "0.05"; el.dispatchEvent(new Event("input", { bubbles: true })); });
  const soft0 = await page.textContent("#soft-reward");
  await page.keyboard.press("]");
  check("] steps to round 1", await waitRound(1), await summary());
  check("the input is kept", (await page.$eval("#feature-1", (el) => el.value)) === "0.05");
  const last = rounds.length - 1;
  await page.$eval("#loop-round", (el, last) => { el.value = String(last); el.dispatchEvent(new Event("input", { bubbles: true })); }, last);
  check(`the slider picks the last round (${last})`, await waitRound(last), await summary());
  check("the edge probe says the last round's theta*", near(await rightEdge(), rounds[last].record.theta_star_degrees), `${await rightEdge()} vs ${rounds[last].record.theta_star_degrees}`);
  check("the summary names the last round's labels", (await summary()).includes(`the tree now has ${rounds[last].record.labels_after} labels`), await summary());
  const changed = rounds[last].record.theta_star_degrees !== rounds[0].record.theta_star_degrees;
  check("the soft reward of the same state changed with the tree", !changed || (await page.textContent("#soft-reward")) !== soft0);
  await page.screenshot({ path: join(shots, "loop-rounds.png"), fullPage: true });
  await page.$eval("#loop-round", (el) => { el.value = "0"; el.dispatchEvent(new Event("input", { bubbles: true })); });
  await waitRound(0);
  await page.keyboard.press("[");
  await page.waitForTimeout(200);
  check("[ at round 0 stays at round 0", (await summary()).startsWith("round 0:"), await summary());
  check("no page errors", errors.length === 0, errors.join(" | "));
} finally {
  await browser.close();
  server.close();
}
finish();
