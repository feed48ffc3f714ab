// The label service with three people in headless Debian Chromium (release wasm, www/dist):
//
//   node tests/browser/service.mjs [DIST_DIR] [SCREENSHOT_DIR]
//
// `ddt-train serve` on a fresh SQLite file serves the explorer and the API; the bundled CartPole
// pool is uploaded with overlap 2 and three invite links open three browser contexts (ada, bo
// and cy), each answering by the pool's true returns with its own share of flipped answers (0,
// 10% and 20%). A third of the way in the service is killed with SIGKILL and restarted on the
// same port; half-way cy's context goes offline (Playwright's setOffline), keeps labelling, and
// comes back. Checks: every answer the pages count as acknowledged is stored exactly once; the
// answers given offline arrived after the reconnect; the export (`ddt-train serve export`)
// trains with `ddt-train train` to >= 95% on the standard CartPole validation pairs; the
// service's Cohen's and Fleiss' kappa equal a count over the exported answers, and its admin page
// (/admin) shows them with the live tree. Prints "N passed,
// M failed"; exits non-zero on any failure.
import { readFile, mkdir, rm } from "node:fs/promises";
import { join, resolve } from "node:path";
import { tmpdir } from "node:os";
import { execFileSync, spawn } from "node:child_process";
import { createInterface } from "node:readline";

import { checker, header, launch, numbers } from "./harness.mjs";

const repo = resolve(new URL("../..", import.meta.url).pathname);
const dist = resolve(process.argv[2] ?? join(repo, "www/dist"));
const shots = resolve(process.argv[3] ?? join(repo, "target/screenshots"));
const targetDir = process.env.CARGO_TARGET_DIR ?? join(repo, "target");
const ddtTrain = process.env.DDT_TRAIN_BIN ?? join(targetDir, "debug/ddt-train");
const work = join(tmpdir(), `ddt-service-test-${process.pid}`);
const db = join(work, "labels.sqlite");
const { check, finish } = checker();
await rm(work, { recursive: true, force: true });
await mkdir(work, { recursive: true });
await mkdir(shots, { recursive: true });

const poolFile = await readFile(join(dist, "pools/cartpole.safetensors"));
const returns = numbers(poolFile, "snippet_returns");
const pairs = numbers(poolFile, "pairs");

// The service, as a process; resolves with its address once it listens.
function startService(port) {
  const child = spawn(ddtTrain, ["serve", "--db", db, "--www", dist, "--addr", `127.0.0.1:${port}`,
    "--admin-token-file", join(work, "admin-token"), "--overlap", "2"], { stdio: ["ignore", "pipe", "inherit"] });
  return new Promise((ok, fail) => {
    child.on("error", fail);
    createInterface({ input: child.stdout }).once("line", (line) => {
      const url = /http:\/\/[0-9.:]+/.exec(line)?.[0];
      url ? ok({ child, url }) : fail(new Error(`no address in ${line}`));
    });
  });
}
let service = await startService(0);
const base = service.url;
const port = new URL(base).port;
const admin = (await readFile(join(work, "admin-token"), "utf8")).trim();
const api = async (method, path, body, type = "application/json") => {
  const r = await fetch(`${base}${path}`, { method, body, headers: { authorization: `Bearer ${admin}`, "content-type": type } });
  return r.headers.get("content-type")?.includes("json") ? r.json() : Buffer.from(await r.arrayBuffer());
};
const pool = await api("POST", "/api/pools?name=cartpole&overlap=2&seed=1", poolFile, "application/octet-stream");
check("the CartPole pool is uploaded with overlap 2", pool.overlap === 2 && pool.to_label === 300, JSON.stringify(pool));

// Each person's share of flipped answers, drawn from the pool pair and their name.
const people = [["ada", 0.0], ["bo", 0.1], ["cy", 0.2]];
const flipped = (pair, k) => ((((pair + 1) * 2654435761 + k * 40503) >>> 0) % 1000) / 1000 < people[k][1];

const browser = await launch();
const result = { given: 0, offline: [] };
try {
  const pages = [];
  for (const [k, [name]] of people.entries()) {
    const invite = await api("POST", `/api/pools/${pool.id}/invites`, JSON.stringify({ name }));
    const context = await browser.newContext({ viewport: { width: 1280, height: 1000 } });
    const page = await context.newPage();
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.goto(invite.url);
    pages.push({ k, name, context, page, errors, last: null, given: 0 });
  }
  const hooks = (page) => page.$eval("#label-view", (v) => ({ ...v.dataset })).catch(() => ({}));
  const status = (page) => page.$eval("#service-status", (v) => ({ ...v.dataset })).catch(() => ({}));
  // One answer on `p`'s page if a new pair is on screen; false when none is.
  async function answer(p) {
    const h = await hooks(p.page);
    if (h.sourcePair === undefined || h.sourcePair === p.last) return false;
    const pair = Number(h.sourcePair);
    const [a, b] = [pairs[2 * pair], pairs[2 * pair + 1]];
    let bBetter = returns[b] > returns[a];
    if (flipped(pair, p.k)) bBetter = !bBetter;
    const swapped = h.swapped === "true";
    await p.page.keyboard.press(returns[a] === returns[b] ? "ArrowDown" : bBetter === swapped ? "ArrowLeft" : "ArrowRight");
    p.last = h.sourcePair;
    p.given++;
    result.given++;
    return pair;
  }
  let killed = false, offlineSince = null, reconnectedAt = null;
  const cy = pages[2];
  const deadline = Date.now() + 300_000;
  while (Date.now() < deadline) {
    let any = false;
    for (const p of pages) {
      const pair = await answer(p);
      if (pair === false) continue;
      any = true;
      if (p === cy && offlineSince !== null && reconnectedAt === null) result.offline.push(pair);
    }
    if (!killed && result.given >= 200) {
      killed = true;
      service.child.kill("SIGKILL");
      await new Promise((r) => service.child.once("exit", r));
      await new Promise((r) => setTimeout(r, 1000));
      service = await startService(port);
      result.killedAt = result.given;
    }
    if (offlineSince === null && result.given >= 300) {
      await cy.context.setOffline(true);
      offlineSince = Date.now();
    }
    if (offlineSince !== null && reconnectedAt === null && (result.offline.length >= 12 || Date.now() - offlineSince > 20_000)) {
      await cy.page.screenshot({ path: join(shots, "service-offline.png"), fullPage: true });
      result.offlineLine = await cy.page.textContent("#service-status");
      await cy.context.setOffline(false);
      reconnectedAt = Date.now();
    }
    const s = await Promise.all(pages.map((p) => status(p.page)));
    if (reconnectedAt !== null && s.every((x) => x.finished === "true")) break;
    if (!any) await new Promise((r) => setTimeout(r, 50));
  }
  const final = await Promise.all(pages.map((p) => status(p.page)));
  check("all three finished with nothing waiting in their browsers", final.every((x) => x.finished === "true" && x.waiting === "0"), JSON.stringify(final));
  check("cy's page said it was offline and kept its answers", /offline: [0-9]+ answers kept/.test(result.offlineLine ?? ""), result.offlineLine);
  check("cy labelled while offline", result.offline.length >= 5, `${result.offline.length} answers`);
  const acknowledged = final.reduce((s, x) => s + Number(x.acknowledged), 0);
  await pages[0].page.screenshot({ path: join(shots, "service-label.png"), fullPage: true });
  for (const p of pages) check(`no page errors (${p.name})`, p.errors.length === 0, p.errors.join(" | "));
  const messages = await Promise.all(pages.map((p) => p.page.textContent("#label-error").catch(() => "")));
  check("no answer was refused", messages.every((m) => !/refused/.test(m ?? "")), messages.join(" | "));

  // The database, through the export: every acknowledged answer once.
  const out = join(work, "consensus.safetensors");
  execFileSync(ddtTrain, ["serve", "export", "--db", db, "--pool", "cartpole", "--out", out]);
  const exported = await readFile(out);
  const meta = JSON.parse(header(exported).h.__metadata__.ddt);
  const answers = meta.extra.service.answers;
  const ids = new Set(answers.map((a) => a.client_id));
  check("every acknowledged answer is stored exactly once", ids.size === answers.length && answers.length === acknowledged && acknowledged === result.given,
    `${answers.length} stored, ${ids.size} distinct, ${acknowledged} acknowledged, ${result.given} given`);
  const byPair = new Map();
  for (const a of answers) byPair.set(`${a.labeller}:${a.pair}`, a);
  const late = result.offline.filter((pair) => !(byPair.get(`cy:${pair}`)?.received_ms >= reconnectedAt));
  check("every answer given offline arrived after the reconnect", result.offline.length > 0 && late.length === 0, `late: ${late}`);
  const perPair = new Map();
  for (const a of answers) perPair.set(a.pair, (perPair.get(a.pair) ?? 0) + 1);
  check("overlap 2: every pair answered by two people", perPair.size === 300 && [...perPair.values()].every((n) => n === 2), `${perPair.size} pairs`);

  // Agreement: the service's kappas against a count over the exported answers.
  const stats = await api("GET", `/api/pools/${pool.id}/stats`);
  const cat = (l) => (l < 0.25 ? 0 : l > 0.75 ? 2 : 1);
  const of = new Map(people.map(([n]) => [n, new Map()]));
  for (const a of answers) of.get(a.labeller).set(a.pair, cat(a.label));
  let cohenOk = stats.cohen.length === 3;
  for (const row of stats.cohen) {
    const shared = [...of.get(row.a).keys()].filter((p) => of.get(row.b).has(p));
    const x = shared.map((p) => of.get(row.a).get(p)), y = shared.map((p) => of.get(row.b).get(p));
    const n = shared.length, po = x.filter((v, i) => v === y[i]).length / n;
    const pe = [0, 1, 2].reduce((s, c) => s + (x.filter((v) => v === c).length / n) * (y.filter((v) => v === c).length / n), 0);
    const kappa = (po - pe) / (1 - pe);
    result[`kappa_${row.a}_${row.b}`] = kappa;
    cohenOk &&= n === row.shared && Math.abs(kappa - row.kappa) < 1e-9;
  }
  check("Cohen's kappa of each two people equals a hand count", cohenOk, JSON.stringify(stats.cohen));
  const counts = [...perPair.keys()].map((p) => { const c = [0, 0, 0]; for (const [, m] of of) if (m.has(p)) c[m.get(p)]++; return c; });
  const N = counts.reduce((s, c) => s + c[0] + c[1] + c[2], 0);
  const pBar = counts.reduce((s, c) => { const n = c[0] + c[1] + c[2]; return s + (c.reduce((t, v) => t + v * v, 0) - n) / (n * (n - 1)); }, 0) / counts.length;
  const pE = [0, 1, 2].reduce((s, j) => s + (counts.reduce((t, c) => t + c[j], 0) / N) ** 2, 0);
  result.fleiss = (pBar - pE) / (1 - pE);
  check("Fleiss' kappa equals a hand count", Math.abs(result.fleiss - stats.fleiss.kappa) < 1e-9, `${result.fleiss} vs ${stats.fleiss.kappa}`);

  // The admin's page shows the same numbers, and the live tree.
  const adminPage = await pages[0].context.newPage();
  await adminPage.goto(`${base}/admin`);
  await adminPage.fill("#token", admin);
  await adminPage.dispatchEvent("#token", "change");
  const shown = await adminPage.waitForFunction((k) => document.querySelector("#fleiss")?.textContent === k, stats.fleiss.kappa.toFixed(3), { timeout: 10000 }).then(() => true, () => false);
  check("the admin page shows the pool's Fleiss' kappa", shown, await adminPage.textContent("#cards").catch(() => "no cards"));
  const rows = await adminPage.$$eval("#annotators tbody tr", (r) => r.length);
  check("the admin page lists the three annotators", rows === 3, `${rows} rows`);
  const treeShown = await adminPage.waitForFunction(() => /live tree v[0-9]+ on [0-9]+ answers/.test(document.querySelector("#cards")?.textContent ?? ""), null, { timeout: 60000 }).then(() => true, () => false);
  check("the admin page shows the live tree and its held-out agreement", treeShown, await adminPage.textContent("#cards").catch(() => ""));
  await adminPage.screenshot({ path: join(shots, "service-admin.png"), fullPage: true });

  // The export trains natively.
  const run = (args) => execFileSync(ddtTrain, args, { maxBuffer: 1 << 26 }).toString();
  const tree = join(work, "tree.json");
  run(["train", "--data", out, "--seed", "0", "--runs", join(work, "runs"), "--progress", "none", "--out", tree]);
  const standard = join(work, "cartpole-seed0.safetensors");
  run(["data", "create", "cartpole", "--seed", "0", "--out", standard]);
  const evaluated = run(["eval", tree, "--data", standard]);
  result.accuracy = Number(/soft reward accuracy ([0-9.]+)%/.exec(evaluated)?.[1]);
  check("the export trains to >= 95% on the standard CartPole validation pairs", result.accuracy >= 95, evaluated.trim());
  console.log(`label service: ${result.given} answers by 3 people (killed at ${result.killedAt}; ${result.offline.length} offline), Fleiss' kappa ${result.fleiss.toFixed(3)}, export accuracy ${result.accuracy}%`);
} finally {
  await browser.close();
  service.child.kill("SIGTERM");
}
finish();
