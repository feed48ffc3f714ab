// The RLHF loop driven from a browser through the label service (release wasm, www/dist):
//
//   node tests/browser/loop_service.mjs [DIST_DIR] [SCREENSHOT_DIR]
//
// `ddt-train serve` on a fresh SQLite file; `ddt-train loop cartpole --teacher service` at toy
// sizes makes the run's pool with an invite for ada and waits for each round's answers; ada's
// page (the invite link, opened once) labels every pair by the true returns of the round it came
// from (read from the run's queries files, matched to the service's batches by fingerprint).
// Checks: the run ends; between the rounds the page says it has nothing now and then opens the
// next round's pairs without a reload; the loop's labels are exactly ada's answers; the pool's
// batches are the rounds' queries, each answered. Prints "N passed, M failed".
import { readFile, mkdir, rm, access } from "node:fs/promises";
import { createHash } from "node:crypto";
import { join, resolve } from "node:path";
import { tmpdir } from "node:os";
import { spawn } from "node:child_process";
import { createInterface } from "node:readline";

import { checker, launch, numbers } from "./harness.mjs";

const repo = resolve(new URL("../..", import.meta.url).pathname);
const dist = resolve(process.argv[2] ?? join(repo, "www/dist"));
const shots = resolve(process.argv[3] ?? join(repo, "target/screenshots"));
const targetDir = process.env.CARGO_TARGET_DIR ?? join(repo, "target");
const ddtTrain = process.env.DDT_TRAIN_BIN ?? join(targetDir, "debug/ddt-train");
const work = join(tmpdir(), `ddt-loop-service-test-${process.pid}`);
const run = join(work, "lp/seed-0");
const { check, finish } = checker();
await rm(work, { recursive: true, force: true });
await mkdir(work, { recursive: true });
await mkdir(shots, { recursive: true });

const exists = (f) => access(f).then(() => true, () => false);
// P(b better) by the true returns (ties 0.5), as the loop's file teacher tests answer.
const preference = (returns, a, b) => (returns[b] > returns[a] ? 1 : returns[b] < returns[a] ? 0 : 0.5);

// The rounds' queries so far, by fingerprint: { pairs, returns }.
async function queries() {
  const out = new Map();
  for (let r = 1; r < 10; r++) {
    const f = join(run, `rounds/${String(r).padStart(3, "0")}/queries.safetensors`);
    if (!(await exists(f))) continue;
    const bytes = await readFile(f);
    const print = "sha256:" + createHash("sha256").update(bytes).digest("hex");
    out.set(print, { pairs: numbers(bytes, "pairs"), returns: numbers(bytes, "snippet_returns") });
  }
  return out;
}

const service = spawn(ddtTrain, ["serve", "--db", join(work, "labels.sqlite"), "--www", dist, "--addr", "127.0.0.1:0",
  "--admin-token-file", join(work, "admin-token"), "--retrain-every", "0"], { stdio: ["ignore", "pipe", "inherit"] });
const base = await new Promise((ok, fail) => {
  service.on("error", fail);
  createInterface({ input: service.stdout }).once("line", (line) => {
    const url = /http:\/\/[0-9.:]+/.exec(line)?.[0];
    url ? ok(url) : fail(new Error(`no address in ${line}`));
  });
});
const admin = (await readFile(join(work, "admin-token"), "utf8")).trim();
const api = async (path) => (await fetch(`${base}${path}`, { headers: { authorization: `Bearer ${admin}` } })).json();

const loop = spawn(ddtTrain, ["loop", "cartpole", "--preset", "fast", "--labels", "10,20", "--per-round", "10",
  "--steps-per-round", "512", "--eval-episodes", "3", "--out", "lp", "--teacher", "service", "--service", base,
  "--admin-token-file", "admin-token", "--invite", "ada", "--answers-timeout", "240", "--min-answers", "10",
  "--progress", "silent"], { cwd: work, stdio: ["ignore", "inherit", "inherit"] });
let loopExit = null;
loop.on("exit", (code) => { loopExit = code; });

const browser = await launch();
const result = { answers: [], waitedBetweenRounds: false };
try {
  const deadline = Date.now() + 240_000;
  while (!(await exists(join(run, "invites.json"))) && loopExit === null && Date.now() < deadline) await new Promise((r) => setTimeout(r, 100));
  const links = JSON.parse(await readFile(join(run, "invites.json"), "utf8"));
  check("the loop made its pool and ada's invite", links.length === 1 && links[0].name === "ada" && links[0].url.startsWith(base), JSON.stringify(links));
  const context = await browser.newContext({ viewport: { width: 1280, height: 1000 } });
  const page = await context.newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto(links[0].url);
  const pools = await api("/api/pools");
  const poolId = pools[0]?.id;
  let last = null;
  while (loopExit === null && Date.now() < deadline) {
    const h = await page.$eval("#label-view", (v) => ({ ...v.dataset })).catch(() => ({}));
    const s = await page.$eval("#service-status", (v) => ({ ...v.dataset })).catch(() => ({}));
    if (s.finished === "true" && result.answers.length === 10) {
      result.waitedBetweenRounds = true;
      result.waitingLine ??= await page.textContent("#service-status");
    }
    if (h.sourcePair === undefined || h.sourcePair === last) {
      await new Promise((r) => setTimeout(r, 50));
      continue;
    }
    const pair = Number(h.sourcePair);
    const batches = (await api(`/api/pools/${poolId}/stats`)).batches;
    const b = batches.find((x) => pair >= x.first_pair && pair < x.first_pair + x.pairs);
    const q = (await queries()).get(b.fingerprint);
    const k = pair - b.first_pair;
    const label = preference(q.returns, q.pairs[2 * k], q.pairs[2 * k + 1]);
    const swapped = h.swapped === "true";
    await page.keyboard.press(label === 0.5 ? "ArrowDown" : (label === 1) === swapped ? "ArrowLeft" : "ArrowRight");
    result.answers.push({ pair, label });
    last = h.sourcePair;
    if (result.answers.length === 15) await page.screenshot({ path: join(shots, "loop-service.png"), fullPage: true });
  }
  while (loopExit === null && Date.now() < deadline) await new Promise((r) => setTimeout(r, 100));
  check("the loop ran to its end", loopExit === 0, `exit ${loopExit}`);
  check("ada answered both rounds' 20 queries", result.answers.length === 20, `${result.answers.length} answers`);
  check("between the rounds the page had nothing, then opened round 2's pairs without a reload",
    result.waitedBetweenRounds && /no more pairs for ada now/.test(result.waitingLine ?? ""), result.waitingLine);
  for (const e of errors) console.log(`page error: ${e}`);
  check("no page errors", errors.length === 0, errors.join(" | "));

  const labels = await readFile(join(run, "rounds/002/labels.safetensors"));
  const lp = numbers(labels, "pairs"), ll = numbers(labels, "labels"), lr = numbers(labels, "snippet_returns");
  const match = ll.every((l, i) => l === preference(lr, lp[2 * i], lp[2 * i + 1]));
  check("the loop's 20 labels are ada's answers (the true returns' preferences)", ll.length === 20 && match, `${ll.length} labels`);
  const stats = await api(`/api/pools/${poolId}/stats`);
  const known = await queries();
  check("the pool's batches are the two rounds' queries, each answered",
    stats.batches.length === 2 && stats.batches.every((b) => known.has(b.fingerprint) && b.complete === b.pairs), JSON.stringify(stats.batches));
  const rounds = JSON.parse(await readFile(join(run, "rounds.json"), "utf8"));
  check("four rounds, 20 labels after round 2", rounds.length === 4 && rounds[2].labels_after === 20, `${rounds.length} rounds`);
} finally {
  await browser.close();
  if (loopExit === null) loop.kill("SIGKILL");
  service.kill("SIGKILL");
}
finish("loop through the label service: ");
