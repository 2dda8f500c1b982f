// The dashboard end to end in headless Chromium against a real rig (issue 11):
// plantsim (the EMA PMSM preset, lockstep), the emulated controller (`rig ctrl`)
// and `rig serve --tokens` as separate processes on the UDP multicast bus, and the
// page driven as a user drives it:
//   1. a viewer signs in; the page's start of a cascade is refused (403) and says
//      why, and nothing starts;
//   2. an operator signs in and starts a cascade from the form; the progress bar
//      goes through point 1, 2, 3 of 3; the scope shows each loop in its units (V
//      and A for the current loops, A and rad/s for the speed loop) and sample time;
//   3. in the speed stage's run, a design picked in the design picker draws its
//      measured step over the predicted one;
//   4. during the relay test of a second campaign the emergency stop button ends
//      it: the plant reports the inverter off, and the periods it took are printed
//      and kept in e2e-estop.json.
// Screenshots e2e-*.png (e2e-step.png: the picked design's step plot) and the processes' logs go to --out.
//
//   node rig_e2e_test.mjs --rig build/bin/rig --plantsim build/bin/plantsim --node-modules web/node_modules --doc docs/web.md --out DIR
//
// Run it in a private network namespace (./rig.sh _in-private-net; CTest is run so).
// Exit 0 pass, 1 fail, 77 skipped (web/node_modules absent).
import { spawn, execFileSync } from 'node:child_process';
import { mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync, createWriteStream } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { once } from 'node:events';
import assert from 'node:assert/strict';
import { checks, installReadCheck, launchBrowser, loadChromium, nonBlankPixels, parseArgs, parseContract, pixelsOfColour }
  from './browser_support.mjs';

const args = parseArgs(process.argv.slice(2));
const chromium = loadChromium(args['node-modules']);
const OVERALL_S = 150;
const overall = setTimeout(() => { console.error(`FAIL: the test took longer than ${OVERALL_S} s`); process.exit(1); }, OVERALL_S * 1000);
const t0 = Date.now();
const elapsed = () => `${((Date.now() - t0) / 1000).toFixed(1)} s`;

mkdirSync(args.out, { recursive: true });
const work = mkdtempSync(join(tmpdir(), 'relayrig-e2e-'));
const rig = `e2e-${process.pid}`;
const lcmUrl = process.env.RELAYRIG_TEST_LCM_URL
  || `udpm://239.255.76.67:${17000 + (process.pid % 20000)}?ttl=0&recv_buf_size=2097152`;
const PRESET = 'ema-pmsm-10pp';

// ------------------------------------------------------------------ processes
const children = [];
// Every way out (the overall timeout's process.exit, an unhandled rejection) kills what is still running:
// the finally block's orderly stop does not run on those.
process.on('exit', () => {
  for (const { child } of children) if (child.exitCode === null && child.signalCode === null) child.kill('SIGKILL');
});
function start(name, argv) {
  const log = createWriteStream(join(args.out, `e2e-${name}.log`));
  const child = spawn(argv[0], argv.slice(1), { stdio: ['ignore', 'pipe', 'pipe'] });
  child.text = '';
  for (const stream of [child.stdout, child.stderr]) {
    stream.on('data', (chunk) => { child.text += chunk; log.write(chunk); });
  }
  child.exited = once(child, 'exit');
  children.push({ name, child });
  return child;
}
async function stopAll() {
  for (const { child } of children.reverse()) {
    if (child.exitCode === null && child.signalCode === null) child.kill('SIGTERM');
    const gone = await Promise.race([child.exited.then(() => true), new Promise((r) => setTimeout(() => r(false), 5000))]);
    if (!gone) child.kill('SIGKILL');
  }
}
// Polls `probe` until it returns a value other than undefined, false or a string (which says why not; bounded).
async function until(what, timeoutMs, probe) {
  const end = Date.now() + timeoutMs;
  let last;
  for (;;) {
    try {
      last = await probe();
      if (last !== undefined && last !== false && typeof last !== 'string') return last;
    } catch (e) { last = e.message; }
    if (Date.now() > end) throw new Error(`${what}: not within ${timeoutMs / 1000} s (last: ${JSON.stringify(last)})`);
    await new Promise((r) => setTimeout(r, 100));
  }
}

const bin = (name) => args[name];
const tokensFile = join(work, 'tokens.json');
const token = (role) => execFileSync(bin('rig'), ['token', 'add', '--role', role, '--tokens', tokensFile], { encoding: 'utf8' }).trim();
const operatorToken = token('operator');
const viewerToken = token('viewer');

// The local rigs' lockstep transport (rig tune --spawn-local): each end's own UDP sockets.
start('plantsim', [bin('plantsim'), 'run', '--preset', PRESET, '--rig-id', rig, '--mode', 'lockstep', '--lcm-url', lcmUrl,
  '--lockstep-transport', 'udp']);
// --lease-s 10: only the emergency stop can be what disarms the relay test of step 4.
start('ctrl', [bin('rig'), 'ctrl', '--rig-id', rig, '--lcm-url', lcmUrl, '--lockstep-transport', 'udp', '--lease-s', '10']);
const serve = start('serve', [bin('rig'), 'serve', '--port', '0', '--tokens', tokensFile, '--store', join(work, 'runs.sqlite'),
  '--lcm-url', lcmUrl]);

const { check, results, failed, summary } = checks();
let closeBrowser;
const figures = {};
try {
  const port = await until('rig serve names its port', 15_000, () => {
    const m = serve.text.match(/dashboard on http:\/\/127\.0\.0\.1:(\d+)/);
    return m ? Number(m[1]) : serve.exitCode !== null ? Promise.reject(new Error(`rig serve exited: ${serve.text}`)) : false;
  });
  const origin = `http://127.0.0.1:${port}`;
  const api = async (path, tokenValue) => {
    const r = await fetch(origin + path, { headers: { Authorization: `Bearer ${tokenValue}` } });
    return { status: r.status, body: await r.json() };
  };
  await until('the dashboard hears the plant (POST /api/campaigns checks a request against it)', 20_000, async () => {
    const { body } = await api('/api/rigs', viewerToken);
    return body.rigs.some((r) => r.rig_id === rig && r.plant && r.plant.machine === 'pmsm');
  });
  console.log(`# rig ${rig} on the bus, dashboard ${origin} (${elapsed()})`);

  const launched = await launchBrowser(chromium, { width: 1400, height: 1600 });
  closeBrowser = launched.close;
  const { page } = launched;
  await page.addInitScript(installReadCheck, parseContract(readFileSync(args.doc, 'utf8')));
  const pageErrors = [];
  let expect403 = false;
  page.on('console', (m) => {
    const refused = expect403 && m.location().url.endsWith('/api/campaigns');
    if (m.type() === 'error' && !refused) pageErrors.push(`${m.text()} (${m.location().url})`);
  });
  page.on('pageerror', (e) => pageErrors.push(String(e)));
  // Every frame the page's WebSocket receives, with when it arrived (the plant's reports: status frames).
  const frames = [];
  page.on('websocket', (ws) => ws.on('framereceived', ({ payload }) => {
    try { frames.push({ at: Date.now(), ...JSON.parse(payload) }); } catch (e) { /* not JSON: not ours to judge here */ }
  }));
  const ours = (type, since = 0) => frames.filter((f) => f.type === type && f.rig_id === rig && f.at >= since);

  async function signIn(tokenValue, role) {
    if (page.url().startsWith(origin)) await page.click('#sign-out');  // the page reloads, signed out
    else await page.goto(`${origin}/`, { waitUntil: 'load' });
    await page.waitForSelector('#sign-in:not([hidden])', { timeout: 10_000 });
    await page.fill('#sign-in-token', tokenValue);
    await page.click('#sign-in button[type=submit]');
    await page.waitForFunction((r) => document.getElementById('session-state').textContent.startsWith(r), role, { timeout: 10_000 });
    // The rig in the form's list: heard on /api/rigs or the WebSocket's rigs frames.
    await page.waitForSelector(`#campaign-rig option[value="${rig}"]`, { state: 'attached', timeout: 10_000 });
    await page.selectOption('#campaign-rig', rig);
  }
  // The cascade of step 2 in the form: one current-loop design on each axis; two speed-loop points, so that
  // the speed stage has a fitted model (2 points at distinct frequencies) and its designs a predicted step.
  const POINTS = 4;
  const CASCADE_FORM = { 'campaign-loop': 'cascade', 'campaign-delays': '1', 'campaign-margins': '60', 'campaign-amplitude': '10',
    'speed-delays': '3, 5', 'speed-margins': '60', 'speed-amplitude': '2', 'speed-omega': '50', 'cascade-max-overshoot': '25' };
  // Sets the form's fields by id, as a user types and picks them.
  async function fillForm(fields) {
    for (const [id, value] of Object.entries(fields)) {
      if (await page.$eval(`#${id}`, (e) => e.tagName === 'SELECT')) await page.selectOption(`#${id}`, value);
      else await page.fill(`#${id}`, value);
    }
  }
  const submitted = () => page.waitForResponse((r) => r.url() === `${origin}/api/campaigns` && r.request().method() === 'POST',
    { timeout: 10_000 });

  // ---------------------------------------------------------------- 1. a viewer
  const viewerOk = await check('a viewer signs in, and the page\'s start of a cascade is refused with 403 saying why', async () => {
    await signIn(viewerToken, 'viewer');
    await fillForm(CASCADE_FORM);
    expect403 = true;
    const answer = submitted();
    await page.click('#campaign-submit');
    assert.equal((await answer).status(), 403);
    await page.waitForSelector('#campaign-message.error', { timeout: 5_000 });
    const text = await page.textContent('#campaign-message');
    assert.match(text, /Refused \(HTTP 403\): role: POST \/api\/campaigns needs operator/);
    expect403 = false;
    const { body } = await api('/api/runs', operatorToken);
    assert.deepEqual(body.runs, [], 'nothing started');
    await page.screenshot({ path: join(args.out, 'e2e-viewer.png'), fullPage: true });
  });
  if (!viewerOk) throw new Error('the viewer\'s step failed');

  // ---------------------------------------------------------------- 2. an operator's cascade
  await signIn(operatorToken, 'operator');
  // What the page shows, as it changes: the progress bar, and the scope's loop, axes and caption.
  await page.evaluate(() => {
    window.e2eSeen = { progress: [], scope: [] };
    const text = (id) => document.getElementById(id).textContent;
    setInterval(() => {
      const bar = document.getElementById('campaign-progress-bar');
      const p = [bar.value, bar.max, text('campaign-progress-text')];
      const lastP = window.e2eSeen.progress.at(-1);
      if (!lastP || lastP.join('|') !== p.join('|')) window.e2eSeen.progress.push(p);
      const s = [text('scope-rig'), (window.relayrigDashboard.axisLabels().scope || []).join('|'), text('scope-caption')];
      const lastS = window.e2eSeen.scope.at(-1);
      if (!lastS || lastS.join('#') !== s.join('#')) window.e2eSeen.scope.push(s);
    }, 20);
  });
  let cascadeId;
  const started = await check('an operator starts a cascade on the PMSM rig from the form (202)', async () => {
    await fillForm(CASCADE_FORM);
    const answer = submitted();
    await page.click('#campaign-submit');
    const reply = await answer;
    assert.equal(reply.status(), 202, await reply.text());
    cascadeId = (await reply.json()).campaign_id;
    await page.waitForFunction((id) => document.getElementById('campaign-message').textContent.includes(`Campaign ${id} started`),
      cascadeId, { timeout: 5_000 });
  });
  if (!started) throw new Error('the cascade did not start');
  console.log(`# cascade ${cascadeId} started (${elapsed()})`);

  await check('the scope draws the current loop\'s relay test in V and A at T_s = 80 µs', async () => {
    await page.waitForFunction(() => /current_[dq] loop/.test(document.getElementById('scope-rig').textContent)
      && document.querySelector('#scope-plot canvas'), null, { timeout: 20_000 });
    assert.deepEqual(await page.evaluate(() => window.relayrigDashboard.axisLabels().scope),
      ['time [s]', 'relay output u [V]', 'relay input e, output y [A]']);
    assert.match(await page.textContent('#scope-caption'), /T_s = 80 µs/);
    const [c] = await nonBlankPixels(page, '#scope-plot canvas');
    assert.ok(c.other > 500, `scope canvas nearly blank: ${JSON.stringify(c)}`);
  });
  await check('the scope draws the speed loop\'s relay test in A and rad/s at the speed loop\'s own sample time', async () => {
    await page.waitForFunction(() => / speed loop/.test(document.getElementById('scope-rig').textContent), null, { timeout: 60_000 });
    assert.deepEqual(await page.evaluate(() => window.relayrigDashboard.axisLabels().scope),
      ['time [s]', 'relay output u [A]', 'relay input e, output y [rad/s]']);
    // The caption's T_s is the speed loop's scope frames' (the firmware decimates the speed loop).
    const speedFrames = ours('scope').filter((f) => f.loop === 'speed');
    assert.ok(speedFrames.length > 0, 'no speed-loop scope frame heard');
    const ts = speedFrames[0].sample_time_s;
    assert.ok(ts > 80e-6, `speed loop T_s ${ts} s`);
    assert.deepEqual(speedFrames[0].units, { relay_output: 'A', relay_input: 'rad/s', loop_input: 'A', loop_output: 'rad/s' });
    const caption = await page.textContent('#scope-caption');
    const shown = Number(caption.match(/T_s = ([\d.e+-]+) µs/)[1]);
    assert.ok(Math.abs(shown - ts * 1e6) <= 0.0005 * ts * 1e6, `caption ${caption} against ${ts} s`);
  });
  await check(`the progress bar goes through point 1 to ${POINTS} of ${POINTS} and the cascade finishes`, async () => {
    // On the record of what the page showed (kept every 20 ms), so that its last entry is the end.
    // Each text ends with the time since the start, and, while the cascade runs, the time left.
    await page.waitForFunction((id) => window.e2eSeen.progress.at(-1)[2].startsWith(`${id}: finished, stage 3 of 3 (speed) (`),
      cascadeId, { timeout: 90_000 });
    const seen = await page.evaluate(() => window.e2eSeen.progress);
    const timing = /\(([0-9.]+) s(, about ([0-9.]+) s left)?\)$/;
    for (const [, , t] of seen) if (t) assert.match(t, timing, JSON.stringify(seen));  // "" before the start
    assert.equal(timing.exec(seen.at(-1)[2])[2], undefined, `no time left once finished: ${seen.at(-1)[2]}`);
    assert.ok(seen.some(([, , t]) => /about [0-9.]+ s left\)$/.test(t)), `no time left shown while running: ${JSON.stringify(seen)}`);
    const points = seen.map(([, , t]) => (t.match(new RegExp(`point (\\d) of ${POINTS}`)) || [])[1]).filter(Boolean).map(Number);
    for (let k = 1; k <= POINTS; k++) assert.ok(points.includes(k), `point ${k} of ${POINTS} never shown: ${JSON.stringify(seen)}`);
    const values = seen.map(([v]) => v);
    for (let i = 1; i < values.length; i++) assert.ok(values[i] >= values[i - 1], `the bar went back: ${JSON.stringify(seen)}`);
    assert.deepEqual(seen.at(-1).slice(0, 2), [POINTS, POINTS], JSON.stringify(seen));
    assert.ok(new Set(values).size === POINTS + 1, `the bar did not advance point by point: ${JSON.stringify(seen)}`);
    console.log(`# cascade finished (${elapsed()}); the bar showed ${JSON.stringify(seen.map(([v, m, t]) => `${v}/${m} ${t.replace(`${cascadeId}: `, '')}`))}`);
  });
  await check('the events read as sentences with their units, the raw data one click away', async () => {
    const readable = await page.evaluate(() => [...document.querySelectorAll('#events li .readable')].map((n) => n.textContent));
    for (const pattern of [/^relay test: τ = \d+ samples, U = [0-9.]+, T_s = (80|4000) µs$/, /^identified: ω = [0-9.]+ rad\/s, \|P\| = /,
      /^designed for φm 60°: K_p = /, /^step on the rig, φm 60°: overshoot [0-9.]+ %/, /^finished$/])
      assert.ok(readable.some((t) => pattern.test(t)), `no event reads ${pattern}: ${JSON.stringify(readable.slice(0, 12))}`);
    const raw = await page.$$eval('#events li details.payload', (d) => d.length);
    assert.ok(raw > 0, 'no event keeps its raw data');
  });
  await check('the scope followed the stages, current_d and current_q in V and A, then speed in A and rad/s', async () => {
    const seen = await page.evaluate(() => window.e2eSeen.scope);
    const units = { current_d: 'time [s]|relay output u [V]|relay input e, output y [A]',
      current_q: 'time [s]|relay output u [V]|relay input e, output y [A]', speed: 'time [s]|relay output u [A]|relay input e, output y [rad/s]' };
    const loops = [];
    for (const [rigText, labels] of seen) {
      const loop = (rigText.match(/, (\w+) loop$/) || [])[1];
      if (!loop) continue;
      assert.equal(labels, units[loop], `${loop}: ${labels}`);
      if (loops.at(-1) !== loop) loops.push(loop);
    }
    assert.deepEqual(loops, ['current_d', 'current_q', 'speed']);
  });
  await page.screenshot({ path: join(args.out, 'e2e-cascade.png'), fullPage: true });

  // ---------------------------------------------------------------- 3. the design picker
  await check('the cascade\'s three stages are in the run history, finished, on current_d, current_q and speed', async () => {
    await page.waitForFunction((id) => [...document.querySelectorAll('#runs-table tbody tr')]
      .filter((tr) => tr.textContent.includes(`${id}-`) && tr.textContent.includes('finished')).length === 3, cascadeId, { timeout: 10_000 });
    const rows = await page.$$eval('#runs-table tbody tr[data-run]', (trs) => trs.map((tr) => [...tr.cells].map((c) => c.textContent)));
    const stages = rows.filter((r) => r[2].startsWith(`${cascadeId}-`)).map((r) => [r[2], r[1], r[5]]).sort();
    assert.deepEqual(stages, [[`${cascadeId}-1`, 'finished', 'current_d'], [`${cascadeId}-2`, 'finished', 'current_q'],
      [`${cascadeId}-3`, 'finished', 'speed']]);
  });
  await check('a speed-loop design picked in the design picker draws its measured step over the predicted one', async () => {
    const runId = await page.$$eval('#runs-table tbody tr[data-run]', (trs, id) =>
      trs.find((tr) => tr.cells[2].textContent === `${id}-3`).dataset.run, cascadeId);
    await page.click(`#runs-table tbody tr[data-run="${runId}"]`);
    await page.waitForFunction((id) => document.getElementById('details-title').textContent.includes(`run ${id}`), runId, { timeout: 10_000 });
    await page.waitForFunction(() => document.querySelectorAll('#designs-table tbody tr[data-design]').length === 2, null, { timeout: 10_000 });
    const rows = await page.$$eval('#designs-table tbody tr[data-design]', (trs) => trs.map((tr) => [tr.dataset.point, tr.dataset.design, tr.textContent]));
    // The one the rule did not recommend (the page draws the recommended one first), else the second.
    const starred = rows.filter((r) => r[2].startsWith('★'));
    const pick = starred.length === 1 ? rows.find((r) => r !== starred[0]) : rows[1];
    assert.match(pick[2], /validated/, `the speed design was not stepped on the rig: ${pick[2]}`);
    const view = page.waitForResponse((r) => r.url().endsWith(`/api/runs/${runId}/designs/${pick[0]}/${pick[1]}`), { timeout: 10_000 });
    await page.click(`#designs-table tbody tr[data-point="${pick[0]}"][data-design="${pick[1]}"]`);
    const design = await (await view).json();
    await page.waitForFunction(([p, d]) => { const s = window.relayrigDashboard.pickedDesign();
      return String(s.point) === p && String(s.design) === d && window.relayrigDashboard.stepSeries()?.measured; }, [pick[0], pick[1]], { timeout: 10_000 });
    const series = await page.evaluate(() => window.relayrigDashboard.stepSeries());
    assert.equal(series.model, true, 'no predicted step');
    assert.equal(series.measured, true, 'no measured step');
    // Both curves carry data, and both are drawn: pixels of the predicted (blue) and measured (orange) strokes.
    assert.ok(design.model_step.y.length > 10 && design.measured_step.y.length > 10,
      `model ${design.model_step.y.length}, measured ${design.measured_step.y.length} samples`);
    assert.ok(design.measured_step.step_amplitude > 0, `step of ${design.measured_step.step_amplitude} rad/s`);
    // Both are drawn (a curve over 1 s of the plot's 8.6 s axis, the true step's, leaves ~50 pixels of its
    // line at the least: over 30 of its colour is a drawn curve, 0 none). The measured curve (orange) lies over the predicted one (blue) where they agree, which on this
    // rig is nearly everywhere: hidden from the plot's legend, as a user compares them, the prediction shows beneath.
    const strokes = async () => ({ blue: await pixelsOfColour(page, '#step-plot canvas', '#1f5fbf'),
      orange: await pixelsOfColour(page, '#step-plot canvas', '#d9730d') });
    const legend = (label) => page.locator('#step-plot .u-legend tr.u-series', { hasText: label });
    const shown = await until('the measured step drawn', 5_000, async () => { const c = await strokes(); return c.orange > 30 ? c : JSON.stringify(c); });
    await legend('measured on the rig').click();
    const beneath = await until('the predicted step drawn beneath', 5_000, async () => {
      const c = await strokes();
      return c.blue > 30 && c.orange === 0 ? c : JSON.stringify(c);
    });
    await legend('measured on the rig').click();
    await until('the measured step drawn again', 5_000, async () => { const c = await strokes(); return c.orange > 30 ? c : JSON.stringify(c); });
    console.log(`# step plot pixels: measured ${shown.orange} orange over ${shown.blue} blue; predicted alone ${beneath.blue} blue`);
    assert.match(await page.textContent('#step-caption'), /measured on the rig \(step of [\d.]+\)/);
    // The speed loop's gains in its units.
    assert.match(await page.textContent('#design-gains'), /Kp = [\d.e+-]+ A·s\/rad\s+Ki = [\d.e+-]+ A\/rad/);
    assert.match(await page.textContent('#design-chosen'), new RegExp(`φm target ${Number(design.phase_margin_deg)}°`));
    await page.screenshot({ path: join(args.out, 'e2e-design.png'), fullPage: true });
    await page.locator('#step-plot').screenshot({ path: join(args.out, 'e2e-step.png') });
  });

  // ---------------------------------------------------------------- 4. the emergency stop
  await check('the emergency stop button ends a relay test, and the plant reports the inverter off', async () => {
    await page.click('#campaign-more summary');
    // A record of 10^6 samples, 80 s of plant time: the relay test outlasts the test.
    await fillForm({ 'campaign-loop': 'current_d', 'campaign-delays': '5', 'campaign-margins': '60', 'campaign-amplitude': '20',
      'campaign-record': '1000000' });
    const since = Date.now();
    const answer = submitted();
    await page.click('#campaign-submit');
    const reply = await answer;
    assert.equal(reply.status(), 202, await reply.text());
    const campaignId = (await reply.json()).campaign_id;
    // Under way: the page hears the relay test's record and the plant reporting the inverter on.
    await until('the relay test under way', 20_000, () => ours('scope', since).some((f) => f.loop === 'current_d')
      && ours('status', since).some((s) => s.inverter_enabled));
    // When the button is pressed, on the page's wall clock (the host's CLOCK_REALTIME, as the frames' t_wall_us).
    await page.evaluate(() => document.getElementById('estop').addEventListener('click', () => {
      window.e2ePressedUs = Math.round((performance.timeOrigin + performance.now()) * 1000);
    }, { capture: true, once: true }));
    const disarm = page.waitForResponse((r) => r.url() === `${origin}/api/rigs/${rig}/disarm`, { timeout: 10_000 });
    const clicked = Date.now();
    await page.click('#estop');
    const response = await disarm;
    assert.equal(response.status(), 200, await response.text());  // 200: the controller acknowledged it
    const d = await response.json();
    assert.equal(d.acknowledged, true);
    assert.equal(d.campaign_id, campaignId);
    await page.waitForFunction(([r, step, c]) => document.getElementById('estop-result').textContent
      .includes(`${r}: controller disarmed from step ${step}, campaign ${c} ended`), [rig, d.effective_step, campaignId], { timeout: 5_000 });
    const pressedUs = await page.evaluate(() => window.e2ePressedUs);
    // The plant's own reports (plant_status_t, relayed as status frames): off, and three more after it still off.
    const firstOff = await until('the plant reporting the inverter off, three reports in a row', 10_000, () => {
      const after = ours('status', clicked);
      const k = after.findLastIndex((s) => s.inverter_enabled);
      const off = after.slice(k + 1);
      return off.length >= 4 ? off[0] : false;
    });
    // The plant step at the press, from below: the newest step of a record block or a plant report that the back
    // end relayed before the press (its t_wall_us), whenever the page received it. The page itself shows frames
    // later than that (its lag, printed below), so a step it had drawn would make a looser reference.
    const relayedBefore = [...ours('scope', since).map((f) => [f.t_wall_us, f.first_step + f.channels.loop_output.length - 1]),
      ...ours('status', since).map((f) => [f.t_wall_us, f.step])].filter(([t]) => t <= pressedUs);
    assert.ok(relayedBefore.length > 0, 'no frame relayed before the press');
    const atPress = Math.max(...relayedBefore.map(([, step]) => step));
    const lags = ours('scope', since).filter((f) => f.at <= clicked).map((f) => f.at - f.t_wall_us / 1000).sort((a, b) => a - b);
    figures.periods_to_disarm = d.effective_step - atPress;
    figures.periods_to_plant_report = firstOff.step - atPress;
    figures.plant_report_after_disarm_periods = firstOff.step - d.effective_step;
    figures.press_to_plant_report_ms = Math.round((firstOff.t_wall_us - pressedUs) / 100) / 10;
    figures.scope_frame_lag_ms = { p50: Math.round(lags[lags.length >> 1]), max: Math.round(lags.at(-1)), frames: lags.length };
    figures.sample_time_s = 80e-6;
    console.log(`# emergency stop: the controller's MODE_DISABLED acts ${figures.periods_to_disarm} periods after the newest step `
      + `the back end had relayed at the press, the plant reports the inverter off ${figures.periods_to_plant_report} periods after it `
      + `(${figures.plant_report_after_disarm_periods} after the disarm acted; relayed ${figures.press_to_plant_report_ms} ms after `
      + `the press); scope frames reached the test ${figures.scope_frame_lag_ms.p50} ms (median), at most `
      + `${figures.scope_frame_lag_ms.max} ms after the back end sent them`);
    // The bounds of test_emergency_stop (docs/web.md, "Emergency stop"): 1250 periods (100 ms of plant time) to the
    // controller's disarm, and the plant's report within that plus its status period in lockstep steps (2100).
    assert.ok(figures.periods_to_disarm >= 0, JSON.stringify(figures));
    assert.ok(figures.periods_to_disarm <= 1250, JSON.stringify(figures));
    assert.ok(figures.plant_report_after_disarm_periods >= 0, JSON.stringify(figures));
    assert.ok(figures.periods_to_plant_report <= 1250 + 2100, JSON.stringify(figures));
    writeFileSync(join(args.out, 'e2e-estop.json'), `${JSON.stringify(figures, null, 2)}\n`);

    // The campaign ended "stopped" with the reason, de-energised, in the page and in its run.
    await page.waitForFunction((c) => document.getElementById('campaign-progress-text').textContent.startsWith(`${c}: stopped: emergency stop (`),
      campaignId, { timeout: 10_000 });
    await page.waitForFunction((c) => [...document.querySelectorAll('#runs-table tbody tr')]
      .some((tr) => tr.cells[2].textContent === c && tr.cells[1].textContent === 'stopped'), campaignId, { timeout: 10_000 });
    const { body: runs } = await api('/api/runs', viewerToken);
    const run = runs.runs.find((r) => r.campaign_id === campaignId);
    const { body: detail } = await api(`/api/runs/${run.id}`, viewerToken);
    assert.equal(detail.summary.error, 'emergency stop');
    assert.equal(detail.summary.de_energised.inverter_off, true, JSON.stringify(detail.summary));
    await page.evaluate(() => window.scrollTo(0, 0));
    await page.screenshot({ path: join(args.out, 'e2e-estop.png') });
  });

  await check('every key the page read of the real back end\'s JSON is documented in docs/web.md; no page error', async () => {
    const { violations } = await page.evaluate(() => window.relayrigContractReads());
    assert.deepEqual(violations, []);
    assert.deepEqual(pageErrors, []);
  });
} catch (e) {
  results.push(['the end-to-end test ran to the end', false]);
  console.log(`not ok - the end-to-end test ran to the end\n  ${e.stack}`);
} finally {
  if (closeBrowser) await closeBrowser();
  await stopAll();
  rmSync(work, { recursive: true, force: true });
  clearTimeout(overall);
}
console.log(`# wall time ${elapsed()}; screenshots and logs in ${args.out}`);
summary();
process.exit(failed() ? 1 : 0);
