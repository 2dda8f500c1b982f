// The dashboard in headless Chromium (Debian's /usr/bin/chromium, driven by npm's
// playwright-core; no browser is downloaded): it loads from the fixture server,
// renders the plots with non-blank pixels, lists the runs, shows the live scope
// and shows the server's 400 message for a bad campaign. Takes a screenshot.
// Every key the page reads from the server's JSON is checked against the tables
// of docs/web.md (see installReadCheck).
//
//   node dashboard_test.mjs --server PATH --node-modules web/node_modules --doc docs/web.md --out DIR
//
// Exit 0 pass, 1 fail, 77 skipped (web/node_modules absent: `npm ci` not run).
import { spawn } from 'node:child_process';
import { mkdirSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { once } from 'node:events';
import assert from 'node:assert/strict';
import { checks, installReadCheck, launchBrowser, loadChromium, nonBlankPixels, parseArgs, parseContract, pixelsOfColour }
  from './browser_support.mjs';

const args = parseArgs(process.argv.slice(2));
const chromium = loadChromium(args['node-modules']);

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

const { check, results, failed, summary } = checks();

const { child, port } = await startServer();
let closeBrowser;
try {
  const launched = await launchBrowser(chromium, { width: 1600, height: 1500 });
  closeBrowser = launched.close;
  const { browser, page } = launched;
  await browser.grantPermissions(['clipboard-read', 'clipboard-write'], { origin: `http://127.0.0.1:${port}` });
  const contract = parseContract(readFileSync(args.doc, 'utf8'));
  await page.addInitScript(installReadCheck, contract);
  const runDetailRequests = [];
  page.on('request', (r) => { if (r.url().endsWith('/api/runs/3')) runDetailRequests.push(Date.now()); });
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
    assert.deepEqual(rows, ['3', '2', '1']);  // newest first, as the store lists them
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
    // The units are the frames' (current_q loop: V and A): the page has no table of its own.
    const labels = await page.evaluate(() => window.relayrigDashboard.axisLabels().scope);
    assert.deepEqual(labels, ['time [s]', 'relay output u [V]', 'relay input e, output y [A]']);
    assert.match(await page.textContent('#scope-rig'), /bench-1, current_q loop/);
    assert.match(await page.textContent('#scope-caption'), /T_s = 80 µs/);
  });
  // A digest of a canvas's pixels: equal digests, the same picture.
  const canvasDigest = (selector) => page.$eval(selector, (c) => {
    const { data } = c.getContext('2d').getImageData(0, 0, c.width, c.height);
    let h = 2166136261;
    for (let i = 0; i < data.length; i += 3) h = Math.imul(h ^ data[i], 16777619);
    return `${c.width}x${c.height}:${h >>> 0}`;
  });
  const scopeView = () => page.evaluate(() => window.relayrigDashboard.scopeView());
  await check('the scope pauses: the view holds while frames keep arriving, the lag stays live, resume returns to live', async () => {
    await page.waitForFunction(() => { const v = window.relayrigDashboard.scopeView(); return v && v.samples >= 600; }, null, { timeout: 5_000 });
    await page.click('#scope-pause');
    await page.waitForTimeout(100);  // a frame already scheduled draws the frozen data once
    const held = await scopeView();
    const picture = await canvasDigest('#scope-plot canvas');
    assert.equal(held.paused, true);
    assert.equal(await page.getAttribute('#scope-pause', 'aria-pressed'), 'true');
    await page.waitForTimeout(800);  // the fixture sends 50 scope frames a second
    const later = await scopeView();
    assert.ok(later.framesReceived >= held.framesReceived + 10, `frames stopped arriving: ${held.framesReceived} → ${later.framesReceived}`);
    assert.deepEqual([later.first, later.last, later.xMin, later.xMax], [held.first, held.last, held.xMin, held.xMax], 'the paused view moved');
    assert.equal(await canvasDigest('#scope-plot canvas'), picture, 'the paused scope was redrawn');
    const lag = await page.textContent('#scope-lag');
    // A frame the loaded browser took in late may have been dropped as stale, and counted.
    const num = '-?[\\d.]+(?:e[+-]?\\d+)?';
    const m = lag.match(new RegExp(`^paused; (\\d+) frames arrived since · lag (${num}) ms · (\\d+) frames missed(?: · \\d+ stale dropped)?$`));
    assert.ok(m && Number(m[1]) >= 10, `lag indicator: '${lag}'`);
    assert.ok(Number.isFinite(Number(m[2])), `lag of a same-host frame: '${lag}'`);
    // The caption names the span held: 48 ms when the 600-sample window was full at the click.
    const caption = await page.textContent('#scope-caption');
    const heldMs = Number((held.samples * 80e-6 * 1e3).toPrecision(3)).toString();  // as the page's fmt writes it
    assert.ok(caption.includes(`paused on ${heldMs} ms ending at t = `), `caption '${caption}' for ${held.samples} samples held`);
    await page.click('#scope-pause');
    await page.waitForFunction((last) => { const v = window.relayrigDashboard.scopeView(); return !v.paused && v.last > last; }, held.last, { timeout: 3_000 });
    assert.match(await page.textContent('#scope-lag'), /^live · lag/);
  });
  await check('dragging across the scope zooms its time axis, the cursor reads every trace in its unit, reset and resume restore it', async () => {
    const over = await page.$eval('#scope-plot .u-over', (e) => { const r = e.getBoundingClientRect(); return { x: r.left, y: r.top, w: r.width, h: r.height }; });
    await page.mouse.move(over.x + 0.25 * over.w, over.y + over.h / 2);
    await page.mouse.down();
    await page.mouse.move(over.x + 0.5 * over.w, over.y + over.h / 2, { steps: 6 });
    await page.mouse.up();
    await page.waitForFunction(() => window.relayrigDashboard.scopeView().paused, null, { timeout: 2_000 });
    const z = await scopeView();
    // The span of the record paused by the drag (a trace restarted before it would make the earlier read wrong).
    const span = z.last - z.first, zspan = z.xMax - z.xMin;
    assert.ok(zspan > 0.15 * span && zspan < 0.35 * span, `zoomed to ${zspan} s of ${span} s`);
    assert.ok(z.xMin > z.first && z.xMax < z.last, `the zoom lies inside the record: ${JSON.stringify(z)}`);
    assert.match(await page.textContent('#scope-caption'), /zoomed to [\d.]+ … [\d.]+ s/);
    assert.equal(await page.$eval('#scope-zoom-reset', (b) => b.disabled), false);
    // The cursor read-out: the time and each trace, in the frames' units (current_q loop: V and A).
    await page.mouse.move(over.x + 0.4 * over.w, over.y + over.h / 2);
    const num = '-?[\\d.]+(?:e[+-]?\\d+)?';
    const readout = new RegExp(`^t = (${num}) s · relay output ${num} V · loop input ${num} V · relay input ${num} A · loop output ${num} A$`);
    await page.waitForFunction((re) => new RegExp(re).test(document.getElementById('scope-readout').textContent), readout.source, { timeout: 2_000 });
    const readT = async (when) => {
      const text = await page.textContent('#scope-readout');
      const found = text.match(readout);
      assert.ok(found, `cursor read-out ${when}: '${text}'`);
      return Number(found[1]);
    };
    const t = await readT('hovered');
    assert.ok(t >= z.xMin && t <= z.xMax, `cursor at t = ${t} s outside the zoom ${z.xMin} … ${z.xMax}`);
    // From the keyboard: the arrow keys move the cursor one sample (80 µs).
    await page.mouse.move(0, 0);
    await page.focus('#scope-plot');
    await page.keyboard.press('ArrowRight');
    const t1 = await readT('after →');
    await page.keyboard.press('ArrowRight');
    const t2 = await readT('after → →');
    assert.ok(Math.abs(t2 - t1 - 80e-6) < 1e-9, `one sample right: ${t1} → ${t2}`);
    await page.click('#scope-zoom-reset');
    const full = await scopeView();
    assert.ok(Math.abs(full.xMin - full.first) < 1e-9 && Math.abs(full.xMax - full.last) < 1e-9, `reset: ${JSON.stringify(full)}`);
    assert.equal(full.paused, true, 'reset keeps the view paused');
    await page.click('#scope-zoom-in');
    const half = await scopeView();
    assert.ok(Math.abs((half.xMax - half.xMin) - (full.xMax - full.xMin) / 2) < 1e-9, `zoom in halves: ${JSON.stringify(half)}`);
    await page.click('#scope-pause');
    await page.waitForFunction((last) => { const v = window.relayrigDashboard.scopeView(); return !v.paused && v.last > last && v.samples >= 600; },
      full.last, { timeout: 5_000 });
    const back = await scopeView();
    // Live and unzoomed: the x axis spans the whole window of 600 samples again.
    assert.ok(Math.abs((back.xMax - back.xMin) - (back.last - back.first)) < 1e-9 && Math.abs((back.last - back.first) - 599 * 80e-6) < 1e-9,
      `live again, unzoomed: ${JSON.stringify(back)}`);
  });
  await check('a scope frame 5 s late is dropped and counted, not drawn', async () => {
    // In one evaluation, so that no live frame comes between (one the browser took
    // too late on a loaded machine is dropped and counted as well).
    const { before, after } = await page.evaluate(() => {
      const d = window.relayrigDashboard;
      const before = d.scopeView();
      d.feedScope({ rig_id: 'late-rig', loop: 'current_q', first_step: 0,
        sample_time_s: 8e-5, t_wall_us: (Date.now() - 5000) * 1000, seq: 0,
        channels: { relay_output: [9], loop_input: [9], relay_input: [9], loop_output: [9] } });
      return { before, after: d.scopeView() };
    });
    assert.equal(after.staleDropped, before.staleDropped + 1);
    await page.waitForFunction((n) => {
      const m = /· (\d+) stale dropped$/.exec(document.getElementById('scope-lag').textContent);
      return m && Number(m[1]) >= n;
    }, after.staleDropped, { timeout: 2_000 });
    // The live trace went on: a frame of another rig would have started a fresh one.
    await page.waitForFunction((last) => window.relayrigDashboard.scopeView().last > last, after.last, { timeout: 3_000 });
    assert.ok((await scopeView()).samples >= 600);
    // A clock stepped 5 s: a second of frames all that late is a new offset, not a backlog, and the next is drawn.
    const rebased = await page.evaluate(() => {
      const frame = (i) => ({ rig_id: 'late-rig', loop: 'current_q', first_step: i, sample_time_s: 8e-5,
        t_wall_us: (Date.now() - 5000) * 1000, seq: 0, channels: { relay_output: [9], loop_input: [9], relay_input: [9], loop_output: [9] } });
      const d = window.relayrigDashboard;
      // A frame on time first: a live frame the browser took too late to (a stall on a
      // loaded machine) would otherwise have begun the run of stale frames already.
      d.feedScope({ ...frame(0), t_wall_us: Date.now() * 1000 });
      const before = d.scopeView().staleDropped;
      for (let i = 1; i <= 50; i++) d.feedScope(frame(i));
      const dropped = d.scopeView().staleDropped - before;
      d.feedScope(frame(51));
      return { dropped, after: d.scopeView().staleDropped - before };
    });
    assert.deepEqual(rebased, { dropped: 50, after: 50 }, JSON.stringify(rebased));
    await page.waitForFunction(() => window.relayrigDashboard.scopeView().samples >= 600, null, { timeout: 5_000 });
  });
  await check('the Nyquist, Bode and step plots of the first run have non-blank pixels', async () => {
    await page.waitForFunction(() => document.querySelectorAll('#bode-mag canvas, #bode-phase canvas, #step-plot canvas').length === 3, null, { timeout: 10_000 });
    await page.waitForTimeout(300);
    for (const selector of ['#nyquist-plot', '#bode-mag canvas', '#bode-phase canvas', '#step-plot canvas']) {
      const [c] = await nonBlankPixels(page, selector);
      assert.ok(c && c.width > 100 && c.other > 300, `${selector} nearly blank: ${JSON.stringify(c)}`);
    }
    const pointRows = await page.$$eval('#points-table tbody tr', (trs) => trs.length);
    assert.equal(pointRows, 4);
    const head = await page.textContent('#points-table thead');
    assert.match(head, /\|P\| DF \[A\/V\].*Kp \[V\/A\].*Ki = Kp\/Ti \[V\/\(A·s\)\]/);
  });
  await check('the design picker lists every design of every delay and margin, the recommended one marked and drawn', async () => {
    // Run 2 (the newest finished): 4 points x 2 margins.
    const rows = await page.$$eval('#designs-table tbody tr', (trs) => trs.map((tr) => [tr.dataset.point, tr.dataset.design, tr.textContent]));
    assert.equal(rows.length, 8, JSON.stringify(rows));
    assert.equal(rows.filter((r) => r[2].startsWith('★')).length, 1, 'one recommended design');
    const picked = await page.evaluate(() => window.relayrigDashboard.pickedDesign());
    const starred = rows.find((r) => r[2].startsWith('★'));
    assert.deepEqual([String(picked.point), String(picked.design)], [starred[0], starred[1]], 'the recommended design is drawn first');
    assert.match(await page.textContent('#design-chosen'), /★ Recommended design/);
    // The fixture's plant is R = 0.5 ohm, L = 2 mH; its Fourier points err by 0.4 % in magnitude, 0.002 rad in phase.
    const rl = (await page.textContent('#model-line')).match(/R = ([\d.]+) Ω, L = ([\d.]+) mH/);
    assert.ok(rl && Math.abs(rl[1] - 0.5) < 0.01 && Math.abs(rl[2] - 2) < 0.04, `R and L: ${rl && rl[0]}`);
  });
  await check('picking a design draws its model Bode with the margin marked and its measured step over the predicted', async () => {
    await page.click('#designs-table tbody tr[data-point="0"][data-design="0"]');
    // The picked design's view arrives by its own request: wait for it (the recommended design drawn
    // before the click also has a measured step), bounded; a view without its truth then times out.
    await page.waitForFunction(() => { const p = window.relayrigDashboard.pickedDesign(); const s = window.relayrigDashboard.stepSeries();
      return p.point === 0 && p.design === 0 && s && s.measured && s.truth; }, null, { timeout: 5_000 });
    assert.deepEqual(await page.evaluate(() => window.relayrigDashboard.stepSeries()), { model: true, truth: true, measured: true });
    // The fixture designs on points of a first-order plant with dead time: the fitted model is that plant,
    // so the design's margin on it is its 45 deg target (within the Fourier estimate's 0.4 % error).
    const marks = await page.evaluate(() => window.relayrigDashboard.bodeMarks());
    assert.ok(Math.abs(marks.pm - 45) < 1, JSON.stringify(marks));
    assert.match(await page.textContent('#step-caption'), /measured on the rig \(step of 2\)/);
    await page.click('#designs-table tbody tr[data-point="2"][data-design="1"]');
    await page.waitForFunction(() => { const p = window.relayrigDashboard.pickedDesign(); return p.point === 2 && p.design === 1; }, null, { timeout: 5_000 });
    await page.waitForFunction(() => /60°/.test(document.getElementById('design-chosen').textContent), null, { timeout: 5_000 });
    // The truth's curves are kept for a point's first design only; the model and the measurement for every one.
    assert.deepEqual(await page.evaluate(() => window.relayrigDashboard.stepSeries()), { model: true, truth: false, measured: true });
    for (const selector of ['#bode-mag canvas', '#bode-phase canvas', '#step-plot canvas']) {
      const [c] = await nonBlankPixels(page, selector);
      assert.ok(c && c.other > 300, `${selector} nearly blank: ${JSON.stringify(c)}`);
    }
  });
  await check('the picked design\'s gains copy and its firmware header downloads as rig export-gains writes it', async () => {
    await page.click('#copy-gains');
    await page.waitForFunction(() => document.getElementById('copy-message').textContent !== '', null, { timeout: 5_000 });
    const copied = await page.evaluate(() => navigator.clipboard.readText().catch((e) => `unreadable: ${e}`));
    assert.match(copied, /^Kp = [\d.e-]+ V\/A\nKi = [\d.e-]+ V\/\(A·s\)\nTs = 0\.00008 s\n$/);
    const href = await page.$eval('#gains-header', (a) => a.getAttribute('href'));
    assert.equal(href, '/api/runs/2/designs/2/1/gains?format=c-header');
    const header = await page.evaluate(async (h) => { const r = await fetch(h); return [r.status, r.headers.get('content-disposition'), await r.text()]; }, href);
    assert.equal(header[0], 200);
    assert.match(header[1], /attachment; filename="relayrig_current_q_run2_point2_pm60\.h"/);
    assert.match(header[2], /#define RELAYRIG_CURRENT_Q_KP [\d.e-]+/);
  });
  await check('the regression trend plots each case and metric across firmware ids and names the regression', async () => {
    await page.waitForSelector('#history-plots .history-plot canvas', { timeout: 5_000 });
    const plots = await page.$$eval('#history-plots .history-plot', (ds) => ds.map((d) => `${d.dataset.case}|${d.dataset.metric}`));
    assert.deepEqual(plots, ['current_d step|overshoot_pct', 'current_d step|rise_time_s', 'current_d step|achieved_phase_margin_deg',
      'current_q step|overshoot_pct', 'current_q step|rise_time_s']);
    assert.match(await page.textContent('#history-regressions'), /current_d step: passed on relayrig-0\.1\.0\+e4f5a6b → failed on relayrig-0\.1\.0\+c7d8e9f\+defect-gain \(overshoot 31\.4 % > 25 %\)/);
    const [c] = await nonBlankPixels(page, '#history-plots canvas');
    assert.ok(c.other > 100, `trend plot nearly blank: ${JSON.stringify(c)}`);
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
    assert.equal(marks.length, 4 * 3, 'DF, Fourier and true marks of 4 points');
    const fourier = marks.find((m) => m.label === 'Fourier');
    await page.mouse.move(box.x + fourier.x, box.y + fourier.y);
    await page.waitForSelector('#nyquist-tip:not([hidden])', { timeout: 2_000 });
    const tip = await page.textContent('#nyquist-tip');
    assert.match(tip, /\|P\| = .* A\/V, ∠P = .*°, ω = .* rad\/s/);
    await page.mouse.move(0, 0);
    await page.click('#nyquist-zoom', { timeout: 5_000 });
  });
  await check('seed 2\'s designs of a run show beside its phase-margin designs, with units and why one failed', async () => {
    const rows = await page.$$eval('#seed2-table tbody tr', (trs) => trs.map((tr) => tr.textContent));
    assert.equal(rows.length, 2);
    assert.match(rows[0], /validated/);
    assert.match(rows[1], /no design: no dominant solution/);
    assert.match(await page.textContent('#seed2-table thead'), /Kp \[V\/A\].*Ki \[V\/\(A·s\)\].*overshoot measured \[%\]/);
    assert.equal(await page.$eval('#seed2', (e) => e.hidden), false);
  });
  await check('overlaying another run draws its design as series named after it and its points on the Nyquist plane', async () => {
    // Run 2 is selected, its design 2/1 (tau = 4, 60 deg) picked; run 1 has one more sample of delay.
    const options = await page.$$eval('#overlay-run option', (os) => os.map((o) => o.value));
    assert.deepEqual(options, ['', '1'], 'the other run of the same loop (run 3 is the speed loop\'s)');
    await page.selectOption('#overlay-run', '1');
    await page.waitForFunction(() => { const s = window.relayrigDashboard.seriesOf('step'); return s && s.some((x) => /^run 1 /.test(x.label)); }, null, { timeout: 5_000 });
    const step = await page.evaluate(() => window.relayrigDashboard.seriesOf('step'));
    const named = (list, label) => list.find((x) => x.label === label) || { values: 0 };
    assert.ok(named(step, 'run 1 measured on the rig').values > 100, JSON.stringify(step));
    assert.ok(named(step, 'run 2 measured on the rig').values > 100, JSON.stringify(step));
    assert.ok(named(step, 'run 1 predicted (model)').values > 10, JSON.stringify(step));
    const mag = await page.evaluate(() => window.relayrigDashboard.seriesOf('bodeMag'));
    assert.ok(named(mag, 'run 1 |L| C·M model').values > 10 && named(mag, 'run 2 |L| C·M model').values > 10, JSON.stringify(mag));
    const legend = await page.$$eval('#bode-mag .u-legend .u-series', (rows) => rows.map((r) => r.textContent));
    assert.ok(legend.some((t) => t.includes('run 1')) && legend.some((t) => t.includes('run 2')), `Bode legend: ${legend}`);
    const line = await page.textContent('#overlay-line');
    const m = line.match(/^run 2 vs run 1 \(the same τ and φm: τ = 4, φm 60°\): Kp ([\d.]+) vs ([\d.]+) V\/A, Ki .* V\/\(A·s\), overshoot measured/);
    assert.ok(m && m[1] !== m[2], `overlay line: '${line}'`);
    assert.match(await page.textContent('#nyquist-legend'), /filled: run 2 · hollow, purple: run 1/);
    // Its marks on the Nyquist plane, in the overlay's colour #8e44ad.
    const purple = await pixelsOfColour(page, '#nyquist-plot', '#8e44ad');
    assert.ok(purple > 100, `${purple} pixels of the overlaid run on the Nyquist plane`);
  });
  await check('the stabilising (Kp, Ki) region of the fitted model is drawn with the designs, the picked one inside', async () => {
    await page.waitForFunction(() => { const r = window.relayrigDashboard.regionMarks(); return r && r.picked && r.others > 0; }, null, { timeout: 5_000 });
    const r = await page.evaluate(() => window.relayrigDashboard.regionMarks());
    const [c] = await nonBlankPixels(page, '#region-plot canvas');
    assert.ok(c && c.width > 100 && c.other > 300, `region canvas nearly blank: ${JSON.stringify(c)}`);
    const reachable = await page.$$eval('#designs-table tbody tr[tabindex="0"]', (trs) => trs.length);
    assert.equal(r.designs, reachable, 'every design with gains is a point');
    // Inside by the boundary itself: Ki below the served boundary, interpolated at the picked Kp.
    const { kp, ki } = r.picked;
    assert.ok(kp > r.kpMin && kp < r.kpMax, `Kp ${kp} outside (${r.kpMin}, ${r.kpMax})`);
    const i = r.kp.findIndex((x, k) => k + 1 < r.kp.length && x <= kp && kp <= r.kp[k + 1]);
    const bound = r.kiMax[i] + (r.kiMax[i + 1] - r.kiMax[i]) * (kp - r.kp[i]) / (r.kp[i + 1] - r.kp[i]);
    assert.ok(ki > 0 && ki < bound, `picked Ki ${ki} not under the boundary's ${bound}`);
    assert.equal(r.picked.inside, true);
    const note = (await page.textContent('#region-note')).match(/D-partition.*; (\d+) of (\d+) designs inside; picked: Kp [\d.]+, Ki [\d.e+-]+ inside$/);
    assert.ok(note && Number(note[1]) === reachable && Number(note[2]) === reachable, `region note: ${await page.textContent('#region-note')}`);
    const labels = await page.evaluate(() => window.relayrigDashboard.axisLabels().region);
    assert.deepEqual(labels, ['K_p [V/A]', 'K_i [V/(A·s)]']);
    // Zoomed to the designs: the K_i axis ends far lower, still above the picked design.
    await page.click('#region-zoom');
    await page.waitForFunction((whole) => window.relayrigDashboard.regionMarks().kiShown !== whole, r.kiShown, { timeout: 2_000 });
    const zoomed = await page.evaluate(() => window.relayrigDashboard.regionMarks());
    assert.ok(zoomed.kiShown < 0.5 * r.kiShown && zoomed.kiShown > r.picked.ki, `K_i axis to ${zoomed.kiShown}, whole ${r.kiShown}, picked ${r.picked.ki}`);
    const [drawn] = await nonBlankPixels(page, '#region-plot canvas');
    assert.ok(drawn.other > 300, `zoomed region nearly blank: ${JSON.stringify(drawn)}`);
    await page.click('#region-zoom');  // the whole region again
    await page.waitForFunction((whole) => window.relayrigDashboard.regionMarks().kiShown === whole, r.kiShown, { timeout: 2_000 });
  });
  await check('clicking a run loads its details', async () => {
    await page.click('#runs-table tbody tr[data-run="3"]');
    await page.waitForFunction(() => document.getElementById('details-title').textContent.includes('run 3'), null, { timeout: 5_000 });
    // Run 3 is the speed loop's: the units are the reply's.
    assert.match(await page.textContent('#points-table thead'), /\|P\| DF \[\(rad\/s\)\/A\].*Kp \[A·s\/rad\]/);
    assert.equal(await page.$eval('#seed2', (e) => e.hidden), true, 'a run without seed 2 designs shows no seed 2 table');
  });
  await check('the details of a running run reload when its campaign starts the next experiment', async () => {
    // The fixture's campaign c-3 (run 3, selected above) starts an experiment every 2 s.
    const before = runDetailRequests.length;
    await page.waitForFunction(() => [...document.querySelectorAll('#events li')].some((li) => li.textContent.includes('experiment_started')), null, { timeout: 5_000 });
    await page.waitForResponse((r) => r.url().endsWith('/api/runs/3'), { timeout: 5_000 });
    assert.ok(runDetailRequests.length > before, 'no GET /api/runs/3 after an experiment_started event of its campaign');
    await page.click('#runs-table tbody tr[data-run="1"]');
    await page.waitForFunction(() => document.getElementById('details-title').textContent.includes('run 1'), null, { timeout: 5_000 });
  });
  await check('a running run has a stop button, which stops its campaign and says so', async () => {
    const buttons = await page.$$eval('#runs-table .stop-run', (bs) => bs.map((b) => b.dataset.campaign));
    assert.deepEqual(buttons, ['c-3'], 'only the running run has one');
    await page.click('#runs-table .stop-run');
    await page.waitForSelector('#runs-message.ok', { timeout: 5_000 });
    assert.match(await page.textContent('#runs-message'), /Campaign c-3 on bench-1 stopped, de-energised: stopped from the dashboard/);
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
  await check('the form starts a cascade: the current grid for d and q, the speed stage\'s own, one request', async () => {
    await page.selectOption('#campaign-loop', 'cascade');
    assert.equal(await page.$eval('#speed-stage', (e) => e.hidden), false, 'the speed stage shows for a cascade');
    await page.fill('#campaign-delays', '1, 3');
    await page.fill('#campaign-margins', '50, 60');
    await page.fill('#speed-delays', '3, 4');
    await page.fill('#speed-margins', '50');
    await page.fill('#speed-omega', '40');
    await page.fill('#speed-target', '5');
    await page.check('#speed-load');
    await page.click('#campaign-more summary');
    await page.selectOption('#campaign-estimator', 'df');
    await page.fill('#campaign-current-limit', '15');
    assert.match(await page.textContent('#campaign-grid'), /current d and q: 2 × 2 designs each; speed: 2 × 1/);
    const [request] = await Promise.all([
      page.waitForRequest((r) => r.url().endsWith('/api/campaigns') && r.method() === 'POST', { timeout: 5_000 }),
      page.click('#campaign-submit'),
    ]);
    const body = request.postDataJSON();
    assert.equal(body.loop, 'cascade');
    assert.deepEqual(body.current.delays_samples, [1, 3]);
    assert.deepEqual(body.current.phase_margins_deg, [50, 60]);
    assert.deepEqual(body.speed.delays_samples, [3, 4]);
    assert.equal(body.speed.speed_rad_s, 40);
    assert.equal(body.speed.relay_target_amplitude, 5);
    assert.equal(body.speed.load_connected, true);
    assert.equal(body.current.relay_target_amplitude, undefined, 'an empty auto-range field is left out');
    assert.equal(body.estimator, 'df');
    assert.equal(body.current_limit_a, 15);
    assert.equal(body.select.rule, 'fastest_within_overshoot');
    await page.waitForSelector('#campaign-message.ok', { timeout: 5_000 });
    assert.match(await page.textContent('#campaign-message'), /Campaign c-\d+ started/);
    // The back end's cascade parser names the stage's field of a bad request.
    await page.fill('#speed-omega', '0');
    await page.click('#campaign-submit');
    await page.waitForSelector('#campaign-message.error', { timeout: 5_000 });
    assert.match(await page.textContent('#campaign-message'), /HTTP 400.*speed\.speed_rad_s/);
    await page.fill('#speed-omega', '50');
    await page.uncheck('#speed-load');
    await page.selectOption('#campaign-estimator', 'fourier');
    await page.fill('#campaign-current-limit', '20');
    await page.selectOption('#campaign-loop', 'scalar');
    assert.equal(await page.$eval('#speed-stage', (e) => e.hidden), true);
  });
  await check('every key the page read from the server is documented in docs/web.md', async () => {
    // The check can fail: a read of an undocumented key is recorded.
    await page.evaluate(() => window.relayrigCheckReads('ws/hello', { type: 'hello' }).undocumented_key);
    const { violations, reads } = await page.evaluate(() => window.relayrigContractReads());
    assert.deepEqual(violations.filter((v) => v !== 'ws/hello: undocumented_key'), []);
    assert.ok(violations.includes('ws/hello: undocumented_key'), 'the read check recorded nothing');
    // Every shape the page receives was read, and the keys of the drifts found in review.
    for (const shape of ['rest/health', 'rest/rigs', 'rest/runs', 'rest/run', 'rest/campaign_accepted', 'rest/error',
      'rest/design', 'rest/stop', 'rest/suites', 'rest/history', 'history_case', 'rest/region', 'region_design',
      'ws/hello', 'ws/rigs', 'ws/status', 'ws/scope', 'ws/event', 'rig', 'run', 'point', 'nyquist_point']) {
      assert.ok(reads[shape] && reads[shape].length, `nothing read of ${shape}`);
    }
    for (const [shape, key] of [['ws/event', 'run_id'], ['ws/scope', 'units.relay_output'], ['ws/scope', 'units.loop_output'],
      ['ws/scope', 'sample_time_s'], ['rest/run', 'units.plant'], ['run', 'loop']]) {
      assert.ok(reads[shape].includes(key), `${shape}: ${key} not read`);
    }
  });
  await check('the page requested nothing off the server and logged no errors', async () => {
    assert.deepEqual(offHost, []);
    assert.deepEqual(consoleErrors, []);
  });

  await check('at phone width (390 px) nothing overflows the page; at 1400 px the rigs table stays in its card', async () => {
    mkdirSync(args.out, { recursive: true });
    // With run 2 drawn over the selected run 1: the overlay's legends and line must fit too.
    await page.selectOption('#overlay-run', '2');
    await page.waitForFunction(() => /run 1 vs run 2/.test(document.getElementById('overlay-line').textContent), null, { timeout: 5_000 });
    for (const width of [390, 1400]) {
      await page.setViewportSize({ width, height: 1200 });
      await page.waitForTimeout(500);  // the page redraws its plots 150 ms after a resize
      const m = await page.evaluate(() => {
        const right = (sel) => document.querySelector(sel).getBoundingClientRect().right;
        const ths = document.querySelectorAll('#rigs-table thead th');
        return { scroll: document.documentElement.scrollWidth, client: document.documentElement.clientWidth,
          rigsCard: right('#rigs-card'), lastHeader: ths[ths.length - 1].getBoundingClientRect().right,
          rigsScroll: right('#rigs-card .table-scroll'), form: document.querySelector('#campaign-card').getBoundingClientRect().left,
          nyquist: right('#nyquist-plot'), details: right('#details-card'), region: right('#region-plot'),
          scopeControls: right('#scope-card .scope-controls'), scope: right('#scope-card') };
      });
      if (m.scroll > m.client) {
        // Name what sticks out (outside the scrolling tables) to say what to fix.
        m.wide = await page.evaluate((w) => [...document.querySelectorAll('body *')]
          .filter((e) => e.getBoundingClientRect().right > w + 1 && !e.closest('.table-scroll'))
          .slice(0, 6).map((e) => `${e.tagName.toLowerCase()}#${e.id}.${e.className} → ${Math.round(e.getBoundingClientRect().right)}`), width);
      }
      assert.ok(m.scroll <= m.client, `${width} px: the page is ${m.scroll} px wide (${JSON.stringify(m)})`);
      assert.ok(m.rigsScroll <= m.rigsCard, `${width} px: the rigs table leaves its card (${JSON.stringify(m)})`);
      assert.ok(m.nyquist <= m.details, `${width} px: the Nyquist plot leaves its card (${JSON.stringify(m)})`);
      assert.ok(m.region <= m.details, `${width} px: the region plot leaves its card (${JSON.stringify(m)})`);
      assert.ok(m.scopeControls <= m.scope, `${width} px: the scope's controls leave its card (${JSON.stringify(m)})`);
      if (width === 1400) assert.ok(m.rigsScroll < m.form, `1400 px: the rigs table reaches the form (${JSON.stringify(m)})`);
      await page.screenshot({ path: join(args.out, `dashboard-${width}.png`), fullPage: true });
    }
    await page.setViewportSize({ width: 1600, height: 1500 });
    await page.waitForTimeout(300);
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
  if (closeBrowser) await closeBrowser();
  child.kill('SIGTERM');
  await Promise.race([once(child, 'exit'), new Promise((r) => setTimeout(r, 3000))]);
  clearTimeout(overall);
}
summary();
process.exit(failed() ? 1 : 0);
