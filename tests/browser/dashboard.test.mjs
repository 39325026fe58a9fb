// Headless Chromium test of the Scout dashboard: live data arrives, the scan, the four kinds
// of lines and the currents graph are drawn, the planner's map canvas and plan state are on
// the page (and, with the planner running, a map and the plan's state are drawn), a goal set
// through the form makes the robot turn toward it, and a screenshot is saved. Run through
// ./run.sh (it starts a server).
import { chromium } from "playwright-core";
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";

const url = process.env.SCOUT_URL;
const shot = process.env.SCOUT_SCREENSHOT || "target/browser/dashboard.png";
const turnTimeoutMs = Number(process.env.SCOUT_TURN_TIMEOUT_MS || 20000);
// The simulator reads its config from SCOUT_<SECTION>__<FIELD> too, so
// `SCOUT_NAV__MODE=planner ./run.sh` runs the planner and checks its map and path as well.
const expectMap = process.env.SCOUT_EXPECT_MAP === "1" || process.env.SCOUT_NAV__MODE === "planner";
if (!url) {
  console.error("SCOUT_URL is not set (run ./run.sh)");
  process.exit(2);
}

const failures = [];
function check(ok, what) {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures.push(what);
}

const userDataDir = mkdtempSync(join(tmpdir(), "scout-chromium-"));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  viewport: { width: 1600, height: 1000 },
  args: [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
  ],
});
const t0 = Date.now();
try {
  const page = context.pages()[0] || (await context.newPage());
  const consoleErrors = [];
  page.on("console", (m) => { if (m.type() === "error") consoleErrors.push(m.text()); });
  page.on("pageerror", (e) => consoleErrors.push(String(e)));

  await page.goto(url, { waitUntil: "load" });
  await page.waitForFunction(() => window.scoutDebug && window.scoutDebug.connected, null, { timeout: 15000 });
  check(true, "WebSocket connected");
  await page.waitForFunction(() => window.scoutDebug.states >= 10 && window.scoutDebug.last.scan, null, { timeout: 15000 });
  const first = await page.evaluate(() => window.scoutDebug.last);
  check(first.type === "state" && first.schema >= 1, `state messages arrive (schema ${first.schema})`);
  check(first.scan.ranges_m.length === 271, `scan has ${first.scan.ranges_m.length} ranges (271 expected)`);

  // Let the graph gather a few samples and wait for a scan with echoes (in the simulator the
  // robot may start in the open, with nothing within 4 m), then read what was drawn.
  await page.waitForFunction(() => window.scoutDebug.graphSamples > 40 && window.scoutDebug.scanDraws > 5, null, { timeout: 15000 });
  await page.waitForFunction(() => window.scoutDebug.scanPoints >= 10, null, { timeout: 30000 }).catch(() => {});
  const d = await page.evaluate(() => {
    const count = (id, pred) => {
      const c = document.getElementById(id);
      const px = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      let n = 0;
      for (let i = 0; i < px.length; i += 4) if (px[i + 3] > 120 && pred(px[i], px[i + 1], px[i + 2])) n++;
      return n;
    };
    const dbg = window.scoutDebug;
    return {
      scanPoints: dbg.scanPoints,
      scanEchoes: dbg.scanEchoes,
      lines: dbg.lines,
      light: count("scan", (r, g, b) => r > 200 && g > 200 && b > 200),
      red: count("scan", (r, g, b) => r > 200 && g < 100 && b < 100),
      yellow: count("scan", (r, g, b) => r > 200 && g > 170 && b < 80),
      blue: count("scan", (r, g, b) => b > 200 && r < 100 && g > 90 && g < 160),
      graphBlack: count("graph", (r, g, b) => r < 40 && g < 40 && b < 40),
      graphBlue: count("graph", (r, g, b) => b > 200 && r < 60 && g < 120),
      rows: document.querySelectorAll("#values tr").length,
      params: document.querySelectorAll("#params tbody tr").length,
    };
  });
  console.log("drawn:", JSON.stringify(d));
  check(d.scanPoints >= 10 && d.scanPoints === d.scanEchoes && d.light > 40,
    `laser points drawn: ${d.scanPoints} points for ${d.scanEchoes} echoes, ${d.light} light pixels`);
  check(d.lines.red > 0 && d.red > 30, `red avoidance line drawn (${d.red} px)`);
  check(d.lines.yellow > 0 && d.yellow > 30, `yellow ultrasonic lines drawn (${d.yellow} px)`);
  check(d.lines.blue > 0 && d.blue > 30, `blue north line drawn (${d.blue} px)`);
  check(d.graphBlack > 50, `currents graph: electronics drawn in black (${d.graphBlack} px)`);
  check(d.graphBlue > 50, `currents graph: motors drawn in blue (${d.graphBlue} px)`);
  check(d.rows > 20, `sensor value panel has ${d.rows} rows`);
  check(d.params > 5, `${d.params} live parameters listed`);

  // The planner's map and the plan's state: always on the page; drawn when a planner runs.
  const m0 = await page.evaluate(() => ({
    canvas: !!document.querySelector("canvas#map"),
    planState: document.getElementById("plan-state") && document.getElementById("plan-state").textContent,
    mapDraws: window.scoutDebug.mapDraws,
  }));
  check(m0.canvas && typeof m0.planState === "string", `map canvas and plan state on the page (plan: ${m0.planState})`);
  if (expectMap) {
    // A goal ahead gives the planner something to plan to; the map comes about once a second.
    await page.waitForFunction(() => window.scoutDebug.maps >= 1 && window.scoutDebug.mapDraws > 2 && window.scoutDebug.planState, null, { timeout: 15000 })
      .catch(() => {});
    const m = await page.evaluate(() => {
      const c = document.getElementById("map");
      const px = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      let grey = 0;
      for (let i = 0; i < px.length; i += 4) if (Math.abs(px[i] - px[i + 1]) < 4 && Math.abs(px[i + 1] - px[i + 2]) < 4 && px[i + 3] > 200) grey++;
      const dbg = window.scoutDebug;
      return { maps: dbg.maps, cells: dbg.mapCells, planState: dbg.planState, text: document.getElementById("plan-state").textContent, grey };
    });
    console.log("map:", JSON.stringify(m));
    check(m.maps >= 1 && m.cells > 10000, `planner map received (${m.maps} maps of ${m.cells} cells)`);
    check(m.grey > 10000, `map drawn as grey levels (${m.grey} px)`);
    check(!!m.planState && m.text !== "–" && m.text !== "none", `plan state shown: ${m.text}`);
  }

  // A goal 15 m to the robot's right: the green line appears and the robot turns toward it.
  await page.waitForFunction(() => { const s = window.scoutDebug.last; return s.gps && s.heading_deg !== null; }, null, { timeout: 30000 });
  const s = await page.evaluate(() => window.scoutDebug.last);
  const R = 6371008.8, rad = Math.PI / 180;
  const b = (s.heading_deg + 90) % 360; // bearings turn clockwise: +90° is to the right
  const lat = s.gps.lat + ((15 * Math.cos(b * rad)) / R) / rad;
  const lon = s.gps.lon + ((15 * Math.sin(b * rad)) / (R * Math.cos(s.gps.lat * rad))) / rad;
  await page.fill("#goal-lat", lat.toFixed(8));
  await page.fill("#goal-lon", lon.toFixed(8));
  const acksBefore = await page.evaluate(() => window.scoutDebug.acks);
  await page.click("#goal-form button[type=submit]");
  await page.waitForFunction((n) => window.scoutDebug.acks > n, acksBefore, { timeout: 5000 });
  const ack = await page.evaluate(() => window.scoutDebug.replies[window.scoutDebug.replies.length - 1]);
  check(ack.type === "ack" && ack.cmd === "set_goal", `goal form acknowledged: ${JSON.stringify(ack)}`);
  // Wait until the navigator steers to the new goal (its bearing is the one we placed it at).
  await page.waitForFunction(
    (bearing) => {
      const g = window.scoutDebug.last.goal;
      return g && Math.abs(((g.bearing_deg - bearing + 540) % 360) - 180) < 15;
    },
    b,
    { timeout: 10000 },
  );
  const g0 = await page.evaluate(() => ({ rel: window.scoutDebug.last.goal.relative_deg, heading: window.scoutDebug.last.heading_deg }));
  console.log(`goal seen at ${g0.rel.toFixed(1)}° (robot frame), heading ${g0.heading.toFixed(1)}°`);
  check(g0.rel < -30, `the new goal is to the right (${g0.rel.toFixed(1)}°)`);
  const turned = await page
    .waitForFunction(
      (start) => {
        const s = window.scoutDebug.last;
        return s.goal && Math.abs(s.goal.relative_deg) < Math.abs(start) - 25 && s.behaviour !== "idle";
      },
      g0.rel,
      { timeout: turnTimeoutMs, polling: 200 },
    )
    .then(() => true, () => false);
  const g1 = await page.evaluate(() => ({ rel: window.scoutDebug.last.goal && window.scoutDebug.last.goal.relative_deg, heading: window.scoutDebug.last.heading_deg, behaviour: window.scoutDebug.last.behaviour }));
  check(turned, `robot turned toward the goal: ${g0.rel.toFixed(1)}° → ${g1.rel === null ? "–" : g1.rel.toFixed(1)}°, heading ${g0.heading.toFixed(0)}° → ${g1.heading.toFixed(0)}°, behaviour ${g1.behaviour}`);
  const green = await page.evaluate(() => window.scoutDebug.lines.green);
  check(green > 0, "green goal line drawn");
  if (expectMap) {
    // With a goal, the planner has a path, drawn in magenta in the scan view.
    await page.waitForFunction(() => window.scoutDebug.lines.magenta > 0, null, { timeout: 10000 }).catch(() => {});
    const p = await page.evaluate(() => {
      const c = document.getElementById("scan");
      const px = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      let n = 0;
      for (let i = 0; i < px.length; i += 4) if (px[i] > 190 && px[i + 1] < 110 && px[i + 2] > 200) n++;
      return { lines: window.scoutDebug.lines.magenta, points: window.scoutDebug.pathPoints, px: n, state: window.scoutDebug.planState };
    });
    check(p.lines > 0 && p.points >= 2, `planned path drawn in the scan view (${p.points} points, ${p.px} magenta px, plan ${p.state})`);
  }

  mkdirSync(dirname(shot), { recursive: true });
  await page.screenshot({ path: shot, fullPage: true });
  console.log(`screenshot: ${shot}`);
  const errors = consoleErrors.filter((e) => !/favicon/.test(e));
  check(errors.length === 0, `no console errors${errors.length ? ": " + errors.join(" | ") : ""}`);
} catch (e) {
  failures.push(String(e));
  console.error("FAIL", e);
} finally {
  await context.close();
  rmSync(userDataDir, { recursive: true, force: true });
}
console.log(`${failures.length ? "FAILED" : "passed"} in ${((Date.now() - t0) / 1000).toFixed(1)} s`);
process.exit(failures.length ? 1 : 0);
