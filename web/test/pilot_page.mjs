// Drives the pilot page in the system's headless Chromium (playwright-core, never a downloaded browser).
// Used by test/test_pilot_page.py; prints one JSON object per line on stdout, for the test to follow.
//
//   node web/test/pilot_page.mjs validate URL SCREENSHOT   click a pose, ask for its validation, wait for the
//                                                         belief to change on the page, take a screenshot
//   node web/test/pilot_page.mjs evidence URL "" INDEX  click pose INDEX, state a- (eta 0.9), wait for the fused
//                                                         belief to show disbelief there
//   node web/test/pilot_page.mjs request URL              click pose 0, validate it, pause and resume the executor
//   node web/test/pilot_page.mjs latency URL "" REPEATS   time belief arrival and drawing (bench/pilot_console.py)
//   node web/test/pilot_page.mjs shot URL SCREENSHOT      wait for belief, primitives and camera cloud; screenshot
//   node web/test/pilot_page.mjs refused URL              load the page without the token: report the HTTP status
import { chromium } from "playwright-core";
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";

const [mode, url, screenshot] = process.argv.slice(2);
const say = (obj) => process.stdout.write(JSON.stringify(obj) + "\n");
const profile = mkdtempSync(join(tmpdir(), "pilot-chromium-"));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  viewport: { width: 1280, height: 760 },
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
});
let code = 0;
try {
  const page = context.pages()[0] || await context.newPage();
  page.on("console", (m) => { if (m.type() === "error") say({ event: "console", text: m.text() }); });
  const response = await page.goto(url);
  if (mode === "refused") {
    say({ event: "loaded", status: response.status(), hasPilot: await page.evaluate(() => "pilot" in window) });
  } else if (mode === "shot") {
    // Everything of a session on the page (belief, primitives, camera cloud), framed, then a screenshot.
    await page.waitForFunction(() => window.pilot && window.pilot.beliefDrawnMs && window.pilot.primitives.length &&
      window.pilot.cameraCount() > 0, null, { timeout: 60000 });
    say({ event: "shown", n: await page.evaluate(() => window.pilot.beliefCount),
      primitives: await page.evaluate(() => window.pilot.primitives.length),
      camera: await page.evaluate(() => window.pilot.cameraCount()) });
    await page.evaluate(() => window.pilot.frameBelief(Number(new URLSearchParams(location.search).get("zoom") || 1.4)));
    await page.waitForTimeout(500);   // frames for the screenshot only; nothing is asserted after it
    await page.screenshot({ path: screenshot });
    say({ event: "screenshot", path: screenshot });
  } else if (mode === "latency") {
    // For bench/pilot_console.py --browser: "ready" after each drawn belief; the next one's arrival and drawing.
    const repeats = Number(process.argv[5] || 1);
    await page.waitForFunction(() => window.pilot && window.pilot.beliefDrawnMs, null, { timeout: 60000 });
    for (let r = 0; r < repeats; r++) {
      const v = await page.evaluate(() => window.pilot.beliefVersion);
      say({ event: "ready", version: v });
      await page.waitForFunction((v0) => window.pilot.beliefVersion > v0 && window.pilot.beliefDrawnMs >= window.pilot.beliefWallMs,
        v, { timeout: 60000, polling: 10 });
      say({ event: "latency", ...(await page.evaluate(() => ({ wall: window.pilot.beliefWallMs,
        drawn: window.pilot.beliefDrawnMs, n: window.pilot.beliefCount }))) });
    }
  } else if (mode === "request") {
    // Click pose 0, ask for its validation, then pause and resume the executor from the page.
    await page.waitForFunction(() => window.pilot && window.pilot.beliefCount > 0, null, { timeout: 60000 });
    await page.evaluate(() => { const p = window.pilot.poseOf(0).position; window.pilot.lookAt(p.x, p.y, p.z, 0.6); });
    const xy = await page.evaluate(() => window.pilot.screenOfPose(0));
    await page.mouse.click(xy.x, xy.y);
    await page.waitForFunction(() => window.pilot.selection && window.pilot.selection.type === "pose", null,
      { timeout: 10000 });
    say({ event: "selected", pose: await page.evaluate(() => window.pilot.selection.pose) });
    await page.click("#validate");
    await page.click("#pause");
    await page.waitForFunction(() => document.getElementById("state").textContent.includes("(paused)"), null,
      { timeout: 30000 });
    say({ event: "paused", state: await page.evaluate(() => document.getElementById("state").textContent) });
    await page.click("#resume");
    await page.waitForFunction(() => !document.getElementById("state").textContent.includes("(paused)"), null,
      { timeout: 30000 });
    say({ event: "resumed", status: await page.evaluate(() => window.pilot.statuses.map((s) => s.message)) });
  } else if (mode === "evidence") {
    // Click a pose, state a- with eta 0.9, wait for the fused belief to move there.
    await page.waitForFunction(() => window.pilot && window.pilot.beliefCount > 0, null, { timeout: 60000 });
    const index = Number(process.argv[5] || 0);
    await page.evaluate((i) => { const p = window.pilot.poseOf(i).position; window.pilot.lookAt(p.x, p.y, p.z, 0.6); },
      index);
    const xy = await page.evaluate((i) => window.pilot.screenOfPose(i), index);
    await page.mouse.click(xy.x, xy.y);
    await page.waitForFunction(() => window.pilot.selection && window.pilot.selection.type === "pose", null,
      { timeout: 10000 });
    const before = await page.evaluate(() => window.pilot.selection);
    say({ event: "selected", index: before.index, pose: before.pose });
    await page.fill("#eta", "0.9");
    await page.click("#aminus");
    await page.waitForFunction((d) => window.pilot.selection.pose.masses[1] > d + 0.3, before.pose.masses[1],
      { timeout: 60000 });
    say({ event: "changed", masses: await page.evaluate(() => window.pilot.selection.pose.masses),
      status: await page.evaluate(() => window.pilot.statuses.map((s) => s.message)) });
  } else {
    await page.waitForFunction(() => window.pilot && window.pilot.beliefCount > 0, null, { timeout: 30000 });
    const first = await page.evaluate(() => ({ n: window.pilot.beliefCount, webgl: window.pilot.webgl,
      version: window.pilot.beliefVersion }));
    say({ event: "belief", ...first });
    // Look at pose 0 from close by, then click it where it is drawn.
    await page.evaluate(() => { const p = window.pilot.poseOf(0).position; window.pilot.lookAt(p.x, p.y, p.z, 0.6); });
    const xy = await page.evaluate(() => window.pilot.screenOfPose(0));
    await page.mouse.click(xy.x, xy.y);
    await page.waitForFunction(() => window.pilot.selection && window.pilot.selection.type === "pose", null,
      { timeout: 10000 });
    const sel = await page.evaluate(() => window.pilot.selection);
    say({ event: "selected", index: sel.index, pose: sel.pose });
    await page.click("#validate");
    await page.waitForFunction(() => window.pilot.statuses.some((s) => s.message.startsWith("validation of")), null,
      { timeout: 15000 });
    say({ event: "requested", status: await page.evaluate(() => window.pilot.statuses.at(-1).message) });
    // The robot's answer: a new belief, in which the selected pose is now certain.
    await page.waitForFunction((v) => window.pilot.beliefVersion > v && window.pilot.selection.pose.masses[2] < 0.05,
      first.version, { timeout: 30000 });
    const after = await page.evaluate(() => ({ masses: window.pilot.selection.pose.masses,
      text: document.getElementById("selection").textContent }));
    say({ event: "changed", ...after });
    if (screenshot) {
      await page.evaluate(() => window.pilot.lookAt(1.0, 1.0, 0.6, 4.5));
      await page.waitForTimeout(300);   // one more frame for the screenshot only; nothing is asserted after it
      await page.screenshot({ path: screenshot });
      say({ event: "screenshot", path: screenshot });
    }
  }
} catch (err) {
  say({ event: "error", text: String(err) });
  code = 1;
} finally {
  await context.close();
  rmSync(profile, { recursive: true, force: true });
}
process.exit(code);
