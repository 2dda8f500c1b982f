// The dashboard in headless Chromium (Debian's /usr/bin/chromium, driven by npm's
// playwright-core; no browser is downloaded): it loads from the fixture server,
// renders the plots with non-blank pixels, lists the runs, shows the live scope
// and shows the server's 400 message for a bad campaign. Takes a screenshot.
//
//   node dashboard_test.mjs --server PATH --node-modules web/node_modules --out DIR
//
// Exit 0 pass, 1 fail, 77 skipped (web/node_modules absent: `npm ci` not run).
import { spawn } from 'node:child_process';
import { existsSync, mkdtempSync, mkdirSync, rmSync } from 'node:fs';
import { createRequire } from 'node:module';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import { once } from 'node:events';
import assert from 'node:assert/strict';

const args = Object.fromEntries(process.argv.slice(2).reduce((pairs, v, i, all) => {
  if (v.startsWith('--')) pairs.push([v.slice(2), all[i + 1]]);
  return pairs;
}, []));
const SKIP = 77;
const CHROMIUM = '/usr/bin/chromium';

if (!args['node-modules'] || !existsSync(join(args['node-modules'], 'playwright-core'))) {
  console.log(`SKIP: ${args['node-modules']}/playwright-core is absent (run npm ci in web/)`);
  process.exit(SKIP);
}
if (!existsSync(CHROMIUM)) {
  console.error(`FAIL: ${CHROMIUM} is missing (Debian package chromium; ./rig.sh setup installs it)`);
  process.exit(1);
}
const require = createRequire(join(resolve(args['node-modules']), 'noop.js'));
const { chromium } = require('playwright-core');

const overall = setTimeout(() => { console.error('FAIL: the test took longer than 90 s'); process.exit(1); }, 90_000);

async function startServer() {
  const child = spawn(args.server, ['--port', '0', '--seconds', '120'], { stdio: ['ignore', 'pipe', 'inherit'] });
  let text = '';
  const port = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('fixture server did not report its port within 10 s')), 10_000);
    child.stdout.on('data', (chunk) => {
      text += chunk;
      const m = text.match(/listening http:\/\/127\.0\.0\.1:(\d+)\//);
      if (m) { clearTimeout(timer); resolve(Number(m[1])); }
    });
    child.on('exit', (code) => reject(new Error(`fixture server exited with ${code}`)));
  });
  return { child, port };
}

// Counts pixels of a canvas that differ from its most common colour.
async function nonBlankPixels(page, selector) {
  return page.$$eval(selector, (canvases) => canvases.map((c) => {
    const g = c.getContext('2d');
    const { data } = g.getImageData(0, 0, c.width, c.height);
    const counts = new Map();
    for (let i = 0; i < data.length; i += 4 * 7) {
      const key = (data[i] << 24) | (data[i + 1] << 16) | (data[i + 2] << 8) | data[i + 3];
      counts.set(key, (counts.get(key) || 0) + 1);
    }
    let top = 0, total = 0;
    for (const n of counts.values()) { total += n; top = Math.max(top, n); }
    return { width: c.width, height: c.height, other: total - top };
  }));
}

const results = [];
async function check(name, body) {
  try {
    await body();
    results.push([name, true]);
    console.log(`ok - ${name}`);
  } catch (e) {
    results.push([name, false]);
    console.log(`not ok - ${name}\n  ${String(e.message).split('\n').join('\n  ')}`);
  }
}

const { child, port } = await startServer();
const profile = mkdtempSync(join(tmpdir(), 'relayrig-chromium-'));
let browser;
try {
  // A fresh profile directory (playwright passes it as --user-data-dir).
  browser = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    viewport: { width: 1600, height: 1500 },
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
      '--disable-component-update', '--disable-sync', '--no-first-run'],
  });
  const page = browser.pages()[0] || await browser.newPage();
  const consoleErrors = [];
  const offHost = [];
  // The refused campaign's 400 is expected; any other error is not.
  page.on('console', (m) => {
    if (m.type() === 'error' && !m.location().url.endsWith('/api/campaigns')) consoleErrors.push(`${m.text()} (${m.location().url})`);
  });
  page.on('pageerror', (e) => consoleErrors.push(String(e)));
  page.on('request', (r) => { if (!r.url().startsWith(`http://127.0.0.1:${port}/`) && !r.url().startsWith(`ws://127.0.0.1:${port}/`)) offHost.push(r.url()); });
  await page.goto(`http://127.0.0.1:${port}/`, { waitUntil: 'load' });

  await check('the runs table lists every run of /api/runs', async () => {
    await page.waitForSelector('#runs-table tbody tr[data-run]', { timeout: 10_000 });
    const rows = await page.$$eval('#runs-table tbody tr[data-run]', (trs) => trs.map((tr) => tr.dataset.run));
    assert.deepEqual(rows, ['1', '2', '3']);
  });
  await check('the rigs table shows the rigs and flags the incompatible one', async () => {
    const rows = await page.$$eval('#rigs-table tbody tr', (trs) => trs.map((tr) => tr.textContent));
    assert.equal(rows.length, 3);
    assert.match(rows[2], /incompatible/);
  });
  await check('the live WebSocket connects and greets with the server version', async () => {
    await page.waitForFunction(() => document.getElementById('ws-state').textContent.includes('connected'), null, { timeout: 10_000 });
    await page.waitForFunction(() => document.getElementById('server-version').textContent.includes('0.1.0-fixture'), null, { timeout: 5_000 });
  });
  await check('the live scope draws the relay test with an x axis in seconds', async () => {
    await page.waitForSelector('#scope-plot canvas', { timeout: 10_000 });
    await page.waitForTimeout(600);
    const [scope] = await nonBlankPixels(page, '#scope-plot canvas');
    assert.ok(scope.other > 500, `scope canvas nearly blank: ${JSON.stringify(scope)}`);
    const labels = await page.evaluate(() => window.relayrigDashboard.axisLabels().scope);
    assert.deepEqual(labels, ['time [s]', 'relay output u [V]', 'relay input e, output y [A]']);
  });
  await check('the Nyquist, Bode and step plots of the first run have non-blank pixels', async () => {
    await page.waitForFunction(() => document.querySelectorAll('#bode-mag canvas, #bode-phase canvas, #step-plot canvas').length === 3, null, { timeout: 10_000 });
    await page.waitForTimeout(300);
    for (const selector of ['#nyquist-plot', '#bode-mag canvas', '#bode-phase canvas', '#step-plot canvas']) {
      const [c] = await nonBlankPixels(page, selector);
      assert.ok(c && c.width > 100 && c.other > 300, `${selector} nearly blank: ${JSON.stringify(c)}`);
    }
    const pointRows = await page.$$eval('#points-table tbody tr', (trs) => trs.length);
    assert.equal(pointRows, 8);
  });
  await check('every plot axis names its unit', async () => {
    const labels = await page.evaluate(() => window.relayrigDashboard.axisLabels());
    for (const [plot, axes] of Object.entries(labels)) {
      for (const label of axes) assert.match(label, /\[.+\]$/, `${plot}: axis '${label}' has no unit`);
    }
    assert.deepEqual(labels.bodeMag, ['frequency [Hz]', 'magnitude [dB]']);
    assert.deepEqual(labels.bodePhase, ['frequency [Hz]', 'phase [deg]']);
    assert.deepEqual(labels.step, ['time [s]', 'output / reference y/r [1]']);
  });
  await check('the Nyquist zoom toggles and hovering a point reads it out', async () => {
    await page.click('#nyquist-zoom', { timeout: 5_000 });
    const [c] = await nonBlankPixels(page, '#nyquist-plot');
    assert.ok(c.other > 300, `zoomed Nyquist nearly blank: ${JSON.stringify(c)}`);
    const box = await page.$eval('#nyquist-plot', (el) => { const r = el.getBoundingClientRect(); return { x: r.left, y: r.top }; });
    const marks = await page.evaluate(() => window.relayrigDashboard.nyquistMarks());
    assert.equal(marks.length, 8 * 3, 'DF, Fourier and true marks of 8 points');
    const fourier = marks.find((m) => m.label === 'Fourier');
    await page.mouse.move(box.x + fourier.x, box.y + fourier.y);
    await page.waitForSelector('#nyquist-tip:not([hidden])', { timeout: 2_000 });
    const tip = await page.textContent('#nyquist-tip');
    assert.match(tip, /\|P\| = .* A\/V, ∠P = .*°, ω = .* rad\/s/);
    await page.mouse.move(0, 0);
    await page.click('#nyquist-zoom', { timeout: 5_000 });
  });
  await check('clicking a run loads its details', async () => {
    await page.click('#runs-table tbody tr[data-run="3"]');
    await page.waitForFunction(() => document.getElementById('details-title').textContent.includes('run 3'), null, { timeout: 5_000 });
    await page.click('#runs-table tbody tr[data-run="1"]');
    await page.waitForFunction(() => document.getElementById('details-title').textContent.includes('run 1'), null, { timeout: 5_000 });
  });
  await check('a campaign the server refuses shows its 400 error message', async () => {
    await page.fill('#campaign-margins', '45, 120');
    await page.click('#campaign-submit');
    await page.waitForSelector('#campaign-message.error', { timeout: 5_000 });
    const text = await page.textContent('#campaign-message');
    assert.match(text, /HTTP 400/);
    assert.match(text, /phase_margins_deg\[1\]: expected a number in \(0, 90\) deg, got 120/);
  });
  await check('an accepted campaign shows its id and a campaign_started event arrives', async () => {
    await page.fill('#campaign-margins', '45, 60');
    await page.click('#campaign-submit');
    await page.waitForSelector('#campaign-message.ok', { timeout: 5_000 });
    assert.match(await page.textContent('#campaign-message'), /Campaign c-\d+ started/);
    await page.waitForFunction(() => document.getElementById('events').textContent.includes('campaign_started'), null, { timeout: 5_000 });
  });
  await check('the page requested nothing off the server and logged no errors', async () => {
    assert.deepEqual(offHost, []);
    assert.deepEqual(consoleErrors, []);
  });

  // Put the refused campaign back on screen for the screenshot: it shows the error box.
  await page.fill('#campaign-margins', '45, 120');
  await page.click('#campaign-submit');
  await page.waitForSelector('#campaign-message.error', { timeout: 5_000 }).catch(() => {});
  await page.waitForTimeout(400);
  mkdirSync(args.out, { recursive: true });
  const shot = join(args.out, 'dashboard.png');
  await page.screenshot({ path: shot, fullPage: true });
  console.log(`screenshot: ${shot}`);
} catch (e) {
  results.push(['the dashboard test ran to the end', false]);
  console.log(`not ok - the dashboard test ran to the end\n  ${e.stack}`);
} finally {
  if (browser) await browser.close().catch(() => {});
  child.kill('SIGTERM');
  await Promise.race([once(child, 'exit'), new Promise((r) => setTimeout(r, 3000))]);
  rmSync(profile, { recursive: true, force: true });
  clearTimeout(overall);
}
const failed = results.filter(([, ok]) => !ok).length;
console.log(`${results.length - failed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
