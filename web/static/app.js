// RelayRig dashboard: renders the JSON of docs/web.md from the REST routes and the
// /ws stream. Plain browser JavaScript, no build step; uPlot (npm, vendored under
// vendor/) draws the time series and Bode plots, a 2-D canvas the Nyquist plane.
'use strict';

(function () {
  const $ = (id) => document.getElementById(id);
  const SCOPE_WINDOW_SAMPLES = 600;    // shown history of the live scope (48 ms at 80 us)
  // A scope frame later than this beyond the least lag seen (the clocks' offset
  // plus the path's own delay) shows the past: dropped and counted, not drawn.
  const SCOPE_STALE_MS = 1000;
  // So many stale frames in a row (a second of frames at the relay record's
  // pace) are no backlog but a new offset (a clock stepped): the least lag is
  // taken again from the next frame, and the lag shown says how late they are.
  const SCOPE_STALE_REBASE_FRAMES = 50;
  const EVENTS_KEPT = 60;

  // Units come from the server with the data (docs/web.md, "Loops and their units"):
  // the run reply's `units`, each scope frame's `units`. Null when the server does not
  // know the loop; then '?' is shown rather than a guess.
  const UNKNOWN_RUN_UNITS = { u: '?', y: '?', plant: '?', kp: '?', ki: '?' };
  const UNKNOWN_SCOPE_UNITS = { relay_output: '?', relay_input: '?', loop_input: '?', loop_output: '?' };
  const runUnits = (detail) => (detail && detail.units) || UNKNOWN_RUN_UNITS;

  // Every JSON value from the server enters through fromServer(shape, value), named by
  // its table in docs/web.md ("The JSON the dashboard reads"). In use it is the value
  // itself. The headless test (tests/web/dashboard_test.mjs) installs
  // window.relayrigCheckReads, which wraps the value so that every key the page reads
  // is checked against that table: the page cannot read a key the server is not
  // documented to send.
  const fromServer = (shape, value) =>
    (typeof window.relayrigCheckReads === 'function' ? window.relayrigCheckReads(shape, value) : value);

  const state = {
    rigs: [],
    runs: [],
    selectedRun: null,
    scope: null,          // { rig_id, t: [], ch: {...}, nextStep }
    scopePlot: null,
    scopeDirty: false,
    scopeFrozen: null,    // the data shown while paused (frames keep arriving into `scope`)
    scopeZoom: null,      // [t_min, t_max] of a drag-selected zoom [s], or null
    scopeLive: { frames: 0, framesAtPause: 0, lagMs: null, arrivedMs: null, lastSeq: null, missed: 0, floorMs: null, stale: 0, staleRun: 0 },
    plots: {},            // uPlot instances of the details view
    detail: null,
  };

  // ---------------------------------------------------------------- helpers
  function el(tag, attrs, ...children) {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === 'class') node.className = v;
      else if (k.startsWith('on')) node.addEventListener(k.slice(2), v);
      else node.setAttribute(k, v);
    }
    for (const c of children) node.append(c instanceof Node ? c : document.createTextNode(c ?? ''));
    return node;
  }
  function fmt(x, digits = 3) {
    if (x === null || x === undefined || Number.isNaN(x)) return '—';
    if (typeof x !== 'number') return String(x);
    if (x !== 0 && (Math.abs(x) >= 1e5 || Math.abs(x) < 1e-3)) return x.toExponential(digits - 1);
    return Number(x.toPrecision(digits)).toString();
  }
  const deg = (rad) => (rad === null || rad === undefined ? null : (rad * 180) / Math.PI);

  async function getJson(path, shape) {
    const response = await fetch(path, { headers: { Accept: 'application/json' } });
    const text = await response.text();
    let body;
    try { body = JSON.parse(text); } catch (e) { throw new Error(`${path}: expected JSON, got HTTP ${response.status}`); }
    if (!response.ok) throw new Error(fromServer('rest/error', body).error || `${path}: HTTP ${response.status}`);
    return fromServer(shape, body);
  }
  function showFatal(message) {
    const box = $('fatal');
    box.textContent = message;
    box.hidden = false;
  }
  function widthOf(container) {
    return Math.max(240, Math.floor(container.getBoundingClientRect().width));
  }

  // ---------------------------------------------------------------- rigs
  function renderRigs(rigs) {
    state.rigs = rigs;
    const body = $('rigs-table').tBodies[0];
    body.replaceChildren();
    if (!rigs.length) body.append(el('tr', {}, el('td', { colspan: 7, class: 'muted' }, 'no rig heard on the bus')));
    for (const r of rigs) {
      const contract = el('span', { class: r.compatible ? 'badge badge-ok' : 'badge badge-bad',
        title: r.compatible ? 'contract compatible' : 'contract version not supported' },
      `v${r.contract_version}${r.compatible ? '' : ' incompatible'}`);
      const stale = r.age_s > 3;
      body.append(el('tr', { class: stale ? 'stale' : '' },
        el('td', { class: 'mono' }, r.rig_id), el('td', {}, r.role), el('td', {}, contract),
        el('td', {}, r.host), el('td', { class: 'num' }, String(r.pid)), el('td', {}, r.state),
        el('td', { class: 'num' }, fmt(r.age_s, 2))));
    }
    // The campaign form offers each rig once, compatible ones first.
    const select = $('campaign-rig');
    const current = select.value;
    const ids = [...new Set(rigs.filter((r) => r.compatible).map((r) => r.rig_id)),
      ...new Set(rigs.filter((r) => !r.compatible).map((r) => r.rig_id))];
    select.replaceChildren(...[...new Set(ids)].map((id) => el('option', { value: id }, id)));
    if (ids.includes(current)) select.value = current;
  }

  function renderStatus(s) {
    const faults = s.fault_flags ? `0x${Number(s.fault_flags).toString(16)}` : 'none';
    const strip = $('rig-status');
    strip.className = 'status-strip' + (s.fault_flags || s.trip_cause ? ' fault' : '');
    strip.replaceChildren(
      el('b', {}, s.rig_id), ` step ${s.step} · t = ${fmt(s.time_s, 4)} s · faults ${faults}` +
      `${s.trip_cause ? ` · trip: ${s.trip_cause}` : ''} · lockstep timeouts ${s.lockstep_timeouts}` +
      ` · retransmits ${s.retransmits}`);
  }

  // ---------------------------------------------------------------- live scope
  // Units of the scope: the frame's units per channel (u on the left axis, e and y on the right).
  const scopeUnitsKey = (units) => `${units.relay_output}|${units.loop_input}|${units.relay_input}|${units.loop_output}`;
  function makeScopePlot(units) {
    const container = $('scope-plot');
    if (state.scopePlot) state.scopePlot.destroy();
    container.replaceChildren();
    state.scopeUnits = scopeUnitsKey(units);
    const left = units.relay_output === units.loop_input ? units.relay_output : `${units.relay_output}, ${units.loop_input}`;
    const right = units.relay_input === units.loop_output ? units.loop_output : `${units.relay_input}, ${units.loop_output}`;
    const opts = {
      width: widthOf(container), height: 260,
      scales: { x: { time: false }, u: {}, y: {} },
      axes: [
        { label: 'time [s]', values: (u, vals) => vals.map((v) => v.toFixed(4)) },
        { scale: 'u', label: `relay output u [${left}]`, size: 56 },
        { scale: 'y', side: 1, label: `relay input e, output y [${right}]`, size: 56, grid: { show: false } },
      ],
      series: [
        { label: 't [s]', value: (u, v) => (v == null ? '—' : v.toFixed(5)) },
        ...SCOPE_CHANNELS.map(([name, label, scale, stroke, width, dash]) =>
          ({ label, scale, stroke, width, dash, value: (u, v) => `${fmt(v, 4)} ${units[name]}` })),
      ],
      legend: { live: true },
      // Drag across the time axis to zoom (uPlot's select); the page sets the scale itself so that
      // the zoom survives the data's updates, and freezes the view (a live trace would scroll out of it).
      cursor: { drag: { x: true, y: false, setScale: false } },
      hooks: {
        setSelect: [(u) => {
          if (u.select.width < 3) return;
          const t0 = u.posToVal(u.select.left, 'x'), t1 = u.posToVal(u.select.left + u.select.width, 'x');
          u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
          zoomScope([t0, t1]);
        }],
        setCursor: [(u) => showScopeReadout(u)],
      },
    };
    state.scopePlot = new uPlot(opts, [[], [], [], [], []], container);
  }
  // The channels in the plot's order: [key, label, scale, colour, width, dash].
  const SCOPE_CHANNELS = [['relay_output', 'relay output', 'u', '#1f5fbf', 1.5], ['loop_input', 'loop input', 'u', '#7aa6e8', 1, [4, 3]],
    ['relay_input', 'relay input', 'y', '#d9730d', 1.5], ['loop_output', 'loop output', 'y', '#2e8b57', 1.5]];

  // The time and each trace's value under the cursor, in the frames' units.
  function showScopeReadout(u) {
    const box = $('scope-readout');
    const i = u.cursor.idx;
    const t = i == null ? null : u.data[0][i];
    if (t == null) { box.textContent = 'cursor: hover the plot, or focus it and use ← →'; return; }
    const s = state.scopeFrozen || state.scope;
    const units = (s && s.units) || UNKNOWN_SCOPE_UNITS;
    box.textContent = `t = ${t.toFixed(6)} s · ` + SCOPE_CHANNELS.map(([name, label], k) =>
      `${label} ${fmt(u.data[k + 1][i], 4)} ${units[name]}`).join(' · ');
  }
  // ← and → move the cursor a sample (Shift: ten) when the plot has the focus.
  function onScopeKey(e) {
    const u = state.scopePlot;
    if (!u || !u.data[0].length || (e.key !== 'ArrowLeft' && e.key !== 'ArrowRight')) return;
    e.preventDefault();
    // Within the samples in view (the zoom's): from its left edge, or its right edge going left.
    const t = u.data[0];
    const lo = Math.max(0, t.findIndex((v) => v >= u.scales.x.min));
    let hi = t.length - 1;
    while (hi > lo && t[hi] > u.scales.x.max) hi--;
    const step = (e.key === 'ArrowLeft' ? -1 : 1) * (e.shiftKey ? 10 : 1);
    const from = u.cursor.idx == null ? (step > 0 ? lo - 1 : hi + 1) : u.cursor.idx;
    const i = Math.max(lo, Math.min(hi, from + step));
    u.setCursor({ left: u.valToPos(t[i], 'x'), top: u.bbox.height / (2 * (window.devicePixelRatio || 1)) });
  }

  // Pause freezes what is drawn; frames keep arriving (and are counted, their lag shown). Resume
  // draws the live trace again, unzoomed.
  function setScopePaused(paused) {
    paused = paused && !!state.scope;  // nothing drawn yet: nothing to hold
    state.scopeFrozen = paused ? snapshotScope(state.scope, state.scopePlot) : null;
    if (!paused) state.scopeZoom = null;
    $('scope-zoom-reset').disabled = !state.scopeZoom;
    state.scopeLive.framesAtPause = state.scopeLive.frames;
    const button = $('scope-pause');
    button.textContent = paused ? 'resume live' : 'pause';
    button.setAttribute('aria-pressed', String(paused));
    drawScope();
  }
  // What the plot shows now (its data are copies of the live arrays: drawScope), with the trace's units.
  function snapshotScope(s, u) {
    const d = u && u.data[0].length ? u.data : [s.t, ...SCOPE_CHANNELS.map(([name]) => s.ch[name])];
    return { rig_id: s.rig_id, loop: s.loop, sampleTime: s.sampleTime, units: { ...s.units }, t: d[0].slice(),
      ch: Object.fromEntries(SCOPE_CHANNELS.map(([name], k) => [name, d[k + 1].slice()])) };
  }
  function zoomScope(range) {
    if (!state.scopeFrozen) setScopePaused(true);
    state.scopeZoom = range ? [Math.min(...range), Math.max(...range)] : null;
    $('scope-zoom-reset').disabled = !state.scopeZoom;
    drawScope();
  }
  // Zoom in by half about the middle of the view (the keyboard's way to the drag-select).
  function zoomScopeIn() {
    const u = state.scopePlot;
    if (!u || u.scales.x.min == null) return;
    const { min, max } = u.scales.x;
    const mid = (min + max) / 2, half = (max - min) / 4;
    zoomScope([mid - half, mid + half]);
  }
  // Also once a second (main): a lag that is no longer news says so.
  function showScopeLag() {
    const l = state.scopeLive;
    const quiet = l.arrivedMs == null ? 0 : Date.now() - l.arrivedMs;
    const lag = l.lagMs == null ? 'lag —' : quiet > 2000 ? `no frame for ${fmt(quiet / 1000, 2)} s (the last lagged ${fmt(l.lagMs, 2)} ms)`
      : `lag ${fmt(l.lagMs, 2)} ms`;
    const since = state.scopeFrozen ? `paused; ${l.frames - l.framesAtPause} frames arrived since · ` : 'live · ';
    $('scope-lag').textContent = `${since}${lag} · ${l.missed} frames missed` + (l.stale ? ` · ${l.stale} stale dropped` : '');
  }

  function onScope(frame) {
    const n = frame.channels.relay_output.length;
    // The frame's lag: this clock minus the server's stamp (docs/web.md, ws/scope).
    state.scopeLive.frames += 1;
    state.scopeLive.arrivedMs = Date.now();
    state.scopeLive.lagMs = state.scopeLive.arrivedMs - frame.t_wall_us / 1000;
    // A frame that comes too late is not queued for drawing: the scope shows now, not a backlog.
    const live = state.scopeLive;
    if (live.staleRun >= SCOPE_STALE_REBASE_FRAMES) live.floorMs = null;
    live.floorMs = live.floorMs == null ? live.lagMs : Math.min(live.floorMs, live.lagMs);
    if (live.lagMs - live.floorMs > SCOPE_STALE_MS) {
      live.stale += 1;
      live.staleRun += 1;
      showScopeLag();
      return;
    }
    live.staleRun = 0;
    let s = state.scope;
    if (!s || s.rig_id !== frame.rig_id || frame.first_step !== s.nextStep || s.loop !== frame.loop) {
      // A new rig or a gap (new experiment, or frames dropped): start a fresh trace.
      s = state.scope = { rig_id: frame.rig_id, loop: frame.loop, t: [], ch: { relay_output: [], loop_input: [], relay_input: [], loop_output: [] }, nextStep: 0 };
    }
    for (let i = 0; i < n; i++) s.t.push((frame.first_step + i) * frame.sample_time_s);
    for (const name of Object.keys(s.ch)) s.ch[name].push(...(frame.channels[name] || new Array(n).fill(null)));
    const extra = s.t.length - SCOPE_WINDOW_SAMPLES;
    if (extra > 0) {
      s.t.splice(0, extra);
      for (const name of Object.keys(s.ch)) s.ch[name].splice(0, extra);
    }
    s.nextStep = frame.first_step + n;
    s.sampleTime = frame.sample_time_s;
    s.units = { ...(frame.units || UNKNOWN_SCOPE_UNITS) };
    if (!state.scopeDirty) {
      state.scopeDirty = true;
      requestAnimationFrame(drawScope);
    }
  }

  function drawScope() {
    state.scopeDirty = false;
    showScopeLag();
    const s = state.scopeFrozen || state.scope;
    if (!s) return;
    const units = s.units || UNKNOWN_SCOPE_UNITS;
    const fresh = !state.scopePlot || state.scopeUnits !== scopeUnitsKey(units);
    if (fresh) makeScopePlot(units);
    // Paused: the frozen data are set once (and after a zoom or a resize), not per frame.
    const drawn = state.scopeDrawn;
    if (state.scopeFrozen && !fresh && drawn && drawn.data === state.scopeFrozen && drawn.zoom === state.scopeZoom) return;
    state.scopeDrawn = { data: state.scopeFrozen, zoom: state.scopeZoom };
    // Copies when live: the plot's data stay what it drew (pause freezes exactly that), while
    // onScope goes on appending to the live arrays.
    const data = [s.t, ...SCOPE_CHANNELS.map(([name]) => s.ch[name])];
    state.scopePlot.setData(state.scopeFrozen ? data : data.map((a) => a.slice()));
    if (state.scopeZoom) state.scopePlot.setScale('x', { min: state.scopeZoom[0], max: state.scopeZoom[1] });
    $('scope-rig').textContent = `— ${s.rig_id}${s.loop ? `, ${s.loop} loop` : ''}`;
    const shown = state.scopeFrozen ? `paused on ${fmt(s.t.length * s.sampleTime * 1e3, 3)} ms ending at t = ${fmt(s.t[s.t.length - 1], 6)} s`
      : `last ${fmt(s.t.length * s.sampleTime * 1e3, 3)} ms`;
    const zoom = state.scopeZoom ? `, zoomed to ${fmt(state.scopeZoom[0], 6)} … ${fmt(state.scopeZoom[1], 6)} s` : '';
    $('scope-caption').textContent = `Sampled at T_s = ${fmt(s.sampleTime * 1e6, 3)} µs; ${shown}${zoom} ` +
      '(seed 1 Fig. 5: the relay switches on the sign of the delayed, filtered error e). Drag across the plot to zoom.';
  }

  // ---------------------------------------------------------------- runs
  function renderRuns(runs) {
    state.runs = runs;
    const body = $('runs-table').tBodies[0];
    body.replaceChildren();
    if (!runs.length) body.append(el('tr', {}, el('td', { colspan: 8, class: 'muted' }, 'no runs stored yet')));
    for (const r of runs) {
      const row = el('tr', { tabindex: 0, 'data-run': r.id },
        // The status (and a running run's stop button) second: in reach at phone width.
        el('td', { class: 'num' }, String(r.id)),
        el('td', {}, el('span', { class: `badge status-${r.status}` }, r.status), r.status === 'running' ? stopButton(r) : ''),
        el('td', { class: 'mono' }, r.campaign_id), el('td', { class: 'mono' }, r.started_utc),
        el('td', { class: 'mono' }, r.rig_id), el('td', {}, r.loop), el('td', {}, r.plant),
        el('td', { class: 'num' }, String(r.points)));
      row.addEventListener('click', () => selectRun(r.id));
      row.addEventListener('keydown', (e) => { if (e.key === 'Enter') selectRun(r.id); });
      if (String(r.id) === String(state.selectedRun)) row.classList.add('selected');
      body.append(row);
    }
  }

  // The stop button beside a running run: POST /api/campaigns/<id>/stop (operators;
  // a cascade's stage stops the whole cascade). The answer goes to the strip above the table.
  function stopButton(run) {
    return el('button', {
      type: 'button', class: 'small stop-run', 'data-campaign': run.campaign_id,
      title: 'stop this campaign: it ends de-energised, with the reason in its run',
      onclick: (e) => { e.stopPropagation(); stopCampaign(run.campaign_id); },
    }, 'stop');
  }
  async function stopCampaign(id) {
    const box = $('runs-message');
    box.hidden = false;
    box.className = 'form-message';
    box.textContent = `Stopping ${id} …`;
    try {
      const response = await fetch(`/api/campaigns/${encodeURIComponent(id)}/stop`, { method: 'POST' });
      const body = await response.json().catch(() => ({}));
      if (!response.ok) {
        box.className = 'form-message error';
        box.textContent = `Stop refused (HTTP ${response.status}): ${fromServer('rest/error', body).error || 'no reason given'}`;
        return;
      }
      const s = fromServer('rest/stop', body);
      box.className = 'form-message ok';
      box.textContent = `Campaign ${s.campaign_id} on ${s.rig_id} ${s.ended ? 'stopped, de-energised' : 'stopping'}: ${s.reason}.`;
      loadRuns().catch(() => {});
    } catch (e) {
      box.className = 'form-message error';
      box.textContent = `Could not reach the server: ${e.message}`;
    }
  }

  async function loadRuns() {
    const { runs } = await getJson('/api/runs', 'rest/runs');
    renderRuns(runs);
    // Open the newest run that has finished (a running one has no plots yet).
    const first = runs.find((r) => r.status === 'finished') || runs[0];
    if (state.selectedRun === null && first) selectRun(first.id);
  }

  async function selectRun(id) {
    state.selectedRun = id;
    for (const row of $('runs-table').tBodies[0].rows) row.classList.toggle('selected', row.dataset.run === String(id));
    try {
      const detail = await getJson(`/api/runs/${encodeURIComponent(id)}`, 'rest/run');
      state.detail = detail;
      renderDetail(detail);
    } catch (e) {
      $('details-title').textContent = `— ${e.message}`;
    }
  }

  // The design drawn in the Bode and step plots: the validated point whose achieved
  // margin is closest to its target (the lead's store may send one design only).
  function designedPoints(points) {
    return points.filter((p) => p.kp !== null && p.kp !== undefined && p.ti);
  }

  function toggleNyquistZoom() {
    state.nyquistZoom = !state.nyquistZoom;
    $('nyquist-zoom').textContent = state.nyquistZoom ? 'show unit circle' : 'zoom to points';
    if (state.detail) drawNyquist(state.detail, runUnits(state.detail));
  }

  function renderDetail(d) {
    const run = d.run;
    const units = runUnits(d);
    $('details-title').textContent = `— run ${run.id}, campaign ${run.campaign_id}, ${run.loop} loop on ${run.rig_id}, ${run.plant} plant`;
    if (state.overlay && String(state.overlay.id) === String(run.id)) state.overlay = null;  // not against itself
    renderOverlayPicker(d);
    drawNyquist(d, units);
    renderNyquistLegend(d);
    renderModel(d.model, run.loop, units);
    loadRegion(d);
    renderDesigns(d, units);
    renderPoints(d.points, units);
    renderSeed2(d.summary ? d.summary.pole_placement : null, units);
  }

  // Seed 2's designs of the run (summary.pole_placement) beside the phase-margin
  // designs: the fitted model's prediction, the true loop's and the rig's step.
  function renderSeed2(designs, units) {
    const list = designs || [];
    $('seed2').hidden = list.length === 0;
    const table = $('seed2-table');
    const head = ['method', 'ζ', 'ωn [rad/s]', `Kp [${units.kp}]`, `Ki [${units.ki}]`, 'φm model [deg]', 'φm achieved [deg]',
      'overshoot model [%]', 'overshoot true [%]', 'overshoot measured [%]', 'rise measured [ms]', 'dominant', 'status'];
    table.tHead.replaceChildren(el('tr', {}, ...head.map((h, i) => el('th', { class: i > 0 && i < head.length - 2 ? 'num' : '' }, h))));
    const body = table.tBodies[0];
    body.replaceChildren();
    for (const s of list) {
      const m = s.model_predicted, v = s.validation;
      const cells = [s.zeta, s.omega_n_rad_s, s.kp, s.ki, m ? m.phase_margin_deg : null, s.achieved_phase_margin_deg,
        m ? m.overshoot_pct : null, s.predicted ? s.predicted.overshoot_pct : null, v ? v.overshoot_pct : null,
        v && v.rise_time_s != null ? v.rise_time_s * 1e3 : null];
      const status = s.failure ? 'no_design' : v ? 'validated' : 'designed';
      // Lambert W: the firmware's PI alone; Smith: with its predictor on the fitted model (s.smith_model).
      const method = s.method === 'smith' ? 'Smith predictor' : 'Lambert W';
      body.append(el('tr', {},
        el('td', {}, method),
        ...cells.map((c) => el('td', { class: 'num' }, fmt(c, 4))),
        el('td', {}, s.dominant == null ? '' : s.dominant ? 'yes' : 'no'),
        el('td', { title: s.failure || '' }, el('span', { class: `badge status-${status}` }, s.failure ? `no design: ${s.failure}` : status))));
    }
  }

  // ---------------------------------------------------------------- Nyquist (own canvas)
  function drawNyquist(d, units) {
    const canvas = $('nyquist-plot');
    const cssWidth = Math.min(widthOf(canvas.parentElement), 720);
    const cssHeight = Math.round(Math.min(420, cssWidth * 0.85));
    const dpr = window.devicePixelRatio || 1;
    canvas.width = cssWidth * dpr;
    canvas.height = cssHeight * dpr;
    canvas.style.width = `${cssWidth}px`;
    canvas.style.height = `${cssHeight}px`;
    const g = canvas.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = '#ffffff';
    g.fillRect(0, 0, cssWidth, cssHeight);

    const pts = d.points || [];
    const polar = (p) => (p ? [p.magnitude * Math.cos(p.phase), p.magnitude * Math.sin(p.phase)] : null);
    // C(jw) P(jw) of each design at its identified point: the design puts it on the unit circle.
    const designedOf = (points) => designedPoints(points).map((p) => {
      const w = p.omega_rad_s;
      const est = p.fourier || p.df;
      const c = [p.kp, -p.kp / (p.ti * w)];               // K_p (1 + 1/(j w T_i))
      const q = polar(est);
      return [c[0] * q[0] - c[1] * q[1], c[0] * q[1] + c[1] * q[0]];
    });
    const designed = designedOf(pts);
    // The run overlaid (another firmware's or tuning's): its estimates and its designs' C·P, hollow.
    const other = state.overlay && state.overlay.detail;
    const otherPts = other ? other.points || [] : [];
    const otherEstimates = otherPts.map((p) => polar(p.fourier || p.df)).filter(Boolean);
    const otherDesigned = other ? designedOf(otherPts) : [];
    // The view: the unit circle with every point, or (zoomed) the identified points alone.
    // The true curve only widens it as far as the points and the circle reach.
    const identified = [...otherEstimates];
    for (const p of pts) for (const k of ['df', 'fourier', 'truth']) if (p[k]) identified.push(polar(p[k]));
    const all = state.nyquistZoom && identified.length ? [...identified]
      : [[-1, 0], [1, 0], [0, -1], [0, 1], ...identified, ...designed, ...otherDesigned];
    const reach = Math.max(...all.map(([x, y]) => Math.hypot(x, y))) * 1.15;
    for (const [x, y] of d.truth_nyquist || []) if (Math.hypot(x, y) <= reach) all.push([x, y]);
    let [xmin, xmax, ymin, ymax] = [Infinity, -Infinity, Infinity, -Infinity];
    for (const [x, y] of all) {
      xmin = Math.min(xmin, x); xmax = Math.max(xmax, x); ymin = Math.min(ymin, y); ymax = Math.max(ymax, y);
    }
    const pad = 0.08 * Math.max(xmax - xmin, ymax - ymin);
    xmin -= pad; xmax += pad; ymin -= pad; ymax += pad;
    const m = { l: 58, r: 12, t: 12, b: 44 };
    const pw = cssWidth - m.l - m.r, ph = cssHeight - m.t - m.b;
    // Equal aspect: one unit of Re is one unit of Im.
    const scale = Math.min(pw / (xmax - xmin), ph / (ymax - ymin));
    const cx = m.l + (pw - scale * (xmax - xmin)) / 2 - scale * xmin;
    const cy = m.t + (ph - scale * (ymax - ymin)) / 2 + scale * ymax;
    const X = (x) => cx + scale * x, Y = (y) => cy - scale * y;
    const vx0 = (m.l - cx) / scale, vx1 = (m.l + pw - cx) / scale;
    const vy0 = (cy - m.t - ph) / scale, vy1 = (cy - m.t) / scale;

    // Grid and ticks.
    // About one tick per 70 px of the narrower side, so that labels never run into each other at phone width.
    const step = niceStep(Math.max(vx1 - vx0, vy1 - vy0) / Math.max(3, Math.min(8, Math.floor(Math.min(pw, ph) / 70))));
    g.font = '11px system-ui, sans-serif';
    g.strokeStyle = '#e6e8eb'; g.fillStyle = '#555'; g.lineWidth = 1;
    g.textAlign = 'center'; g.textBaseline = 'top';
    const ticks = (lo, hi) => {
      const out = [];
      for (let i = Math.ceil(lo / step); i * step <= hi && out.length < 60; i++) out.push(Math.abs(i) < 1e-9 ? 0 : i * step);
      return out;
    };
    for (const x of ticks(vx0, vx1)) {
      g.beginPath(); g.moveTo(X(x), m.t); g.lineTo(X(x), m.t + ph); g.stroke();
      g.fillText(fmt(Number(x.toPrecision(6)), 2), X(x), m.t + ph + 4);
    }
    g.textAlign = 'right'; g.textBaseline = 'middle';
    for (const y of ticks(vy0, vy1)) {
      g.beginPath(); g.moveTo(m.l, Y(y)); g.lineTo(m.l + pw, Y(y)); g.stroke();
      g.fillText(fmt(Number(y.toPrecision(6)), 2), m.l - 4, Y(y));
    }
    g.save();
    g.beginPath(); g.rect(m.l, m.t, pw, ph); g.clip();
    g.strokeStyle = '#9aa0a6';
    g.beginPath(); g.moveTo(X(vx0), Y(0)); g.lineTo(X(vx1), Y(0)); g.moveTo(X(0), Y(vy0)); g.lineTo(X(0), Y(vy1)); g.stroke();
    // Unit circle and the critical point -1.
    g.strokeStyle = '#8c8c8c'; g.setLineDash([5, 4]);
    g.beginPath(); g.arc(X(0), Y(0), scale, 0, 2 * Math.PI); g.stroke(); g.setLineDash([]);
    g.strokeStyle = '#c0392b'; g.lineWidth = 2;
    g.beginPath(); g.moveTo(X(-1) - 6, Y(0) - 6); g.lineTo(X(-1) + 6, Y(0) + 6);
    g.moveTo(X(-1) - 6, Y(0) + 6); g.lineTo(X(-1) + 6, Y(0) - 6); g.stroke();
    g.fillStyle = '#c0392b'; g.textAlign = 'left'; g.textBaseline = 'bottom'; g.fillText('−1', X(-1) + 7, Y(0) - 3);
    // The true curve.
    if (d.truth_nyquist && d.truth_nyquist.length) {
      g.strokeStyle = '#333'; g.lineWidth = 1.5;
      g.beginPath();
      d.truth_nyquist.forEach(([x, y], i) => (i ? g.lineTo(X(x), Y(y)) : g.moveTo(X(x), Y(y))));
      g.stroke();
    }
    // Each point: truth (hollow), DF and Fourier estimates joined to it to show the error.
    for (const p of pts) {
      const t = polar(p.truth), df = polar(p.df), fo = polar(p.fourier);
      if (t) {
        g.strokeStyle = '#bbb'; g.lineWidth = 1;
        for (const e of [df, fo]) if (e) { g.beginPath(); g.moveTo(X(t[0]), Y(t[1])); g.lineTo(X(e[0]), Y(e[1])); g.stroke(); }
      }
      if (df) dot(g, X(df[0]), Y(df[1]), '#d9730d', 'square');
      if (fo) dot(g, X(fo[0]), Y(fo[1]), '#1f5fbf', 'circle');
    }
    for (const [x, y] of designed) dot(g, X(x), Y(y), '#2e8b57', 'diamond');
    if (other) {
      if (other.truth_nyquist && other.truth_nyquist.length) {
        g.strokeStyle = OVERLAY_COLOUR; g.lineWidth = 1.2; g.setLineDash([5, 3]);
        g.beginPath();
        other.truth_nyquist.forEach(([x, y], i) => (i ? g.lineTo(X(x), Y(y)) : g.moveTo(X(x), Y(y))));
        g.stroke(); g.setLineDash([]);
      }
      for (const [x, y] of otherEstimates) ring(g, X(x), Y(y), 'circle');
      for (const [x, y] of otherDesigned) ring(g, X(x), Y(y), 'diamond');
    }
    g.restore();
    // Screen positions for the hover read-out.
    state.nyquistMarks = [];
    for (const p of pts) {
      for (const [k, label] of [['df', 'describing function'], ['fourier', 'Fourier'], ['truth', 'true']]) {
        const xy = polar(p[k]);
        if (xy) state.nyquistMarks.push({ x: X(xy[0]), y: Y(xy[1]), p, label, value: p[k] });
      }
    }
    g.strokeStyle = '#9aa0a6'; g.lineWidth = 1; g.strokeRect(m.l, m.t, pw, ph);
    g.fillStyle = '#222'; g.font = '12px system-ui, sans-serif';
    g.textAlign = 'center'; g.textBaseline = 'bottom';
    g.fillText(`Re P(jω) [${units.plant}]`, m.l + pw / 2, cssHeight - 4);
    g.save(); g.translate(14, m.t + ph / 2); g.rotate(-Math.PI / 2); g.textBaseline = 'middle';
    g.fillText(`Im P(jω) [${units.plant}]`, 0, 0); g.restore();
  }

  function onNyquistHover(event) {
    const tip = $('nyquist-tip');
    const rect = event.target.getBoundingClientRect();
    const mx = event.clientX - rect.left, my = event.clientY - rect.top;
    let best = null, bestD = 9;
    for (const m of state.nyquistMarks || []) {
      const d = Math.hypot(m.x - mx, m.y - my);
      if (d < bestD) { best = m; bestD = d; }
    }
    if (!best) { tip.hidden = true; return; }
    const units = runUnits(state.detail);
    const p = best.p;
    tip.textContent = `#${p.index} ${best.label}: |P| = ${fmt(best.value.magnitude, 4)} ${units.plant}, ` +
      `∠P = ${fmt(deg(best.value.phase), 4)}°, ω = ${fmt(p.omega_rad_s, 4)} rad/s ` +
      `(${fmt(p.omega_rad_s / (2 * Math.PI), 4)} Hz), τ = ${p.delay_samples} samples`;
    tip.style.left = `${Math.min(best.x + 12, rect.width - 260)}px`;
    tip.style.top = `${best.y + 10}px`;
    tip.hidden = false;
  }

  // The overlaid run's marks: hollow, in its own colour.
  const OVERLAY_COLOUR = '#8e44ad';
  function ring(g, x, y, shape) {
    g.strokeStyle = OVERLAY_COLOUR; g.lineWidth = 1.8;
    g.beginPath();
    if (shape === 'diamond') { g.moveTo(x, y - 6); g.lineTo(x + 6, y); g.lineTo(x, y + 6); g.lineTo(x - 6, y); g.closePath(); }
    else g.arc(x, y, 5, 0, 2 * Math.PI);
    g.stroke();
  }

  function dot(g, x, y, color, shape) {
    g.fillStyle = color; g.strokeStyle = '#fff'; g.lineWidth = 1;
    g.beginPath();
    if (shape === 'square') g.rect(x - 4, y - 4, 8, 8);
    else if (shape === 'diamond') { g.moveTo(x, y - 5.5); g.lineTo(x + 5.5, y); g.lineTo(x, y + 5.5); g.lineTo(x - 5.5, y); g.closePath(); }
    else g.arc(x, y, 4.5, 0, 2 * Math.PI);
    g.fill(); g.stroke();
  }

  function niceStep(raw) {
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    const f = raw / p;
    return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
  }

  // ---------------------------------------------------------------- designs: picker, model, the picked one
  // The tuner's fit of the identified points (docs/web.md rest/run `model`), with a
  // current loop's R and L (M = 1/(L s + R)).
  function renderModel(model, loop, units) {
    const line = $('model-line');
    if (!model) {
      line.textContent = 'No fitted model: it needs two identified points at distinct frequencies.';
      return;
    }
    const rl = model.resistance_ohm != null
      ? ` · ${loop} plant 1/(L s + R): R = ${fmt(model.resistance_ohm, 4)} Ω, L = ${fmt(model.inductance_h * 1e3, 4)} mH` : '';
    line.textContent = `Fitted model M(s) = k e^(−Ls)/(s + p): k = ${fmt(model.k, 4)} ${units.plant}·rad/s, ` +
      `p = ${fmt(model.p_rad_s, 4)} rad/s, L = ${fmt(model.dead_time_s * 1e6, 4)} µs ` +
      `(${model.points} points, RMS error ${fmt(100 * model.rms_rel_error, 3)} %)${rl}`;
  }

  // Every design of the run, one row per delay and phase margin; the recommended one
  // marked; a click draws it (GET /api/runs/<id>/designs/<point>/<design>).
  function renderDesigns(d, units) {
    const table = $('designs-table');
    const rec = d.recommendation;
    // Overshoot and rise time as measured by the step test on the rig.
    const head = ['', 'τ [samples]', 'φm target [deg]', `Kp [${units.kp}]`, `Ki [${units.ki}]`, 'φm achieved [deg]',
      'overshoot [%]', 'rise [ms]', 'status'];
    table.tHead.replaceChildren(el('tr', {}, ...head.map((h, i) => el('th', { class: i > 0 && i < head.length - 1 ? 'num' : '' }, h))));
    const body = table.tBodies[0];
    body.replaceChildren();
    let first = null;
    for (const p of d.points) {
      (p.designs || []).forEach((g, k) => {
        const reachable = g.kp != null;
        const recommended = rec.point_index === p.index && rec.design_index === k;
        const v = g.validation;
        const row = el('tr', { class: `${reachable ? '' : 'unreachable'}${recommended ? ' recommended' : ''}`,
          'data-point': p.index, 'data-design': k, tabindex: reachable ? 0 : -1,
          title: recommended ? `recommended: ${rec.reason}` : (g.status || '') },
        el('td', {}, recommended ? '★' : ''), el('td', { class: 'num' }, String(p.delay_samples)),
        el('td', { class: 'num' }, fmt(g.phase_margin_deg, 3)), el('td', { class: 'num' }, fmt(g.kp, 4)),
        el('td', { class: 'num' }, fmt(g.ki, 4)), el('td', { class: 'num' }, fmt(g.achieved_phase_margin_deg, 4)),
        el('td', { class: 'num' }, fmt(v ? v.overshoot_pct : null, 3)),
        el('td', { class: 'num' }, fmt(v && v.rise_time_s != null ? v.rise_time_s * 1e3 : null, 3)),
        el('td', {}, reachable ? (v ? 'validated' : 'designed') : (g.status || 'no design')));
        if (reachable) {
          row.addEventListener('click', () => selectDesign(d, p.index, k));
          row.addEventListener('keydown', (e) => { if (e.key === 'Enter') selectDesign(d, p.index, k); });
          if (!first) first = [p.index, k];
        }
        body.append(row);
      });
    }
    if (!body.rows.length) body.append(el('tr', {}, el('td', { colspan: head.length, class: 'muted' }, 'no design yet')));
    // Keep the pick across reloads of the same run; else the recommended design, else the first.
    const kept = state.pickedDesign && state.pickedDesign.run === d.run.id ? [state.pickedDesign.point, state.pickedDesign.design] : null;
    const pick = kept || (rec.point_index != null ? [rec.point_index, rec.design_index] : first);
    if (pick) selectDesign(d, pick[0], pick[1]);
    else {
      $('design-chosen').hidden = true;
      drawBode(null);
      drawStep(null);
    }
  }

  async function selectDesign(d, point, design) {
    state.pickedDesign = { run: d.run.id, point, design };
    for (const row of $('designs-table').tBodies[0].rows) {
      row.classList.toggle('selected', row.dataset.point === String(point) && row.dataset.design === String(design));
    }
    const base = `/api/runs/${encodeURIComponent(d.run.id)}/designs/${point}/${design}`;
    let view;
    try {
      view = await getJson(base, 'rest/design');
    } catch (e) {
      $('design-chosen').hidden = false;
      $('design-chosen-text').textContent = `Design ${point}/${design}: ${e.message}`;
      return;
    }
    if (state.detail !== d || state.pickedDesign.point !== point || state.pickedDesign.design !== design) return;  // superseded
    const units = runUnits(d);
    const rec = d.recommendation;
    const recommended = rec.point_index === point && rec.design_index === design;
    $('design-chosen').hidden = false;
    $('design-chosen-text').replaceChildren(
      el('div', {}, el('b', {}, recommended ? '★ Recommended design' : 'Picked design'),
        ` — point ${point}, τ = ${view.delay_samples} samples, φm target ${fmt(view.phase_margin_deg, 3)}°` +
        (recommended ? ` (${rec.reason})` : '')),
      el('div', { class: 'gains', id: 'design-gains' },
        `Kp = ${fmt(view.kp, 6)} ${units.kp}   Ki = ${fmt(view.ki, 6)} ${units.ki}   Ts = ${fmt(view.sample_time_s * 1e6, 4)} µs`));
    state.pickedGains = `Kp = ${view.kp} ${units.kp}\nKi = ${view.ki} ${units.ki}\nTs = ${view.sample_time_s} s\n`;
    $('gains-header').href = `${base}/gains?format=c-header`;
    $('gains-json').href = `${base}/gains?format=json`;
    $('copy-message').textContent = '';
    const other = await overlayView(d, point, design);
    if (state.detail !== d || state.pickedDesign.point !== point || state.pickedDesign.design !== design) return;  // superseded
    state.pickedView = view;
    showOverlayLine(d, view, other);
    drawBode(view, other);
    drawStep(view, other);
    drawRegion();
  }

  // ---------------------------------------------------------------- run-versus-run overlay
  // Another run (another firmware's, or another tuning's) drawn over the selected one: its
  // identified points and designs on the Nyquist plane, its design of the same delay and
  // margin (else its recommended one) on the Bode and step plots, its gains on the region.
  function renderOverlayPicker(d) {
    const select = $('overlay-run');
    // Runs of the same loop only: another loop's gains and curves are in other units.
    const others = state.runs.filter((r) => String(r.id) !== String(d.run.id) && r.points > 0 && r.loop === d.run.loop);
    const keep = state.overlay ? String(state.overlay.id) : '';
    select.replaceChildren(el('option', { value: '' }, 'none'),
      ...others.map((r) => el('option', { value: String(r.id) }, `run ${r.id} (${r.campaign_id}, ${r.loop}, ${r.status})`)));
    select.value = others.some((r) => String(r.id) === keep) ? keep : '';
    if (!select.value) state.overlay = null;
    if (!state.overlay) $('overlay-line').textContent = 'pick a run to draw over this one';  // else kept until its design's redraw
  }
  async function pickOverlay() {
    const id = $('overlay-run').value;
    const d = state.detail;
    if (!d) return;
    if (!id) {
      state.overlay = null;
    } else {
      let reply = null, error = null;
      try {
        reply = await getJson(`/api/runs/${encodeURIComponent(id)}`, 'rest/run');
      } catch (e) {
        error = e;
      }
      // A later pick (of this overlay or of the run itself) supersedes this reply.
      if (state.detail !== d || $('overlay-run').value !== id) return;
      state.overlay = reply ? { id: Number(id), detail: reply } : null;
      if (error) $('overlay-line').textContent = `run ${id}: ${error.message}`;
    }
    if (state.detail !== d) return;
    drawNyquist(d, runUnits(d));
    renderNyquistLegend(d);
    drawRegion();
    if (state.pickedDesign && state.pickedDesign.run === d.run.id) selectDesign(d, state.pickedDesign.point, state.pickedDesign.design);
  }
  // The overlaid run's design to compare with point/design of d: the same delay and target margin, else its recommended, else its first.
  function overlayDesignOf(d, point, design) {
    const o = state.overlay && state.overlay.detail;
    if (!o) return null;
    const p = d.points.find((q) => q.index === point);
    const g = p && p.designs ? p.designs[design] : null;
    for (const q of o.points) {
      const k = (q.designs || []).findIndex((h) => h.kp != null && g && q.delay_samples === p.delay_samples && h.phase_margin_deg === g.phase_margin_deg);
      if (k >= 0) return { point: q.index, design: k, match: 'the same τ and φm' };
    }
    const rec = o.recommendation;
    if (rec.point_index != null) return { point: rec.point_index, design: rec.design_index, match: `its recommended design (no design of τ = ${p ? p.delay_samples : '?'}, φm ${g ? fmt(g.phase_margin_deg, 3) : '?'}°)` };
    for (const q of o.points) {
      const k = (q.designs || []).findIndex((h) => h.kp != null);
      if (k >= 0) return { point: q.index, design: k, match: 'its first design' };
    }
    return null;
  }
  async function overlayView(d, point, design) {
    const pick = overlayDesignOf(d, point, design);
    if (!pick) return null;
    const id = state.overlay.id;
    try {
      const view = await getJson(`/api/runs/${encodeURIComponent(id)}/designs/${pick.point}/${pick.design}`, 'rest/design');
      return { id, view, match: pick.match, name: `run ${id}` };
    } catch (e) {
      return { id, view: null, match: `${pick.match}: ${e.message}`, name: `run ${id}` };
    }
  }
  function showOverlayLine(d, view, other) {
    const line = $('overlay-line');
    if (!other) { line.textContent = state.overlay ? `run ${state.overlay.id} has no design to compare` : 'pick a run to draw over this one'; return; }
    const units = runUnits(d);
    const o = other.view;
    if (!o) { line.textContent = `run ${other.id}: ${other.match}`; return; }
    const over = (v) => (v && v.validation ? `${fmt(v.validation.overshoot_pct, 3)} %` : 'not measured');
    line.textContent = `run ${d.run.id} vs run ${other.id} (${other.match}: τ = ${o.delay_samples}, φm ${fmt(o.phase_margin_deg, 3)}°): ` +
      `Kp ${fmt(view.kp, 4)} vs ${fmt(o.kp, 4)} ${units.kp}, Ki ${fmt(view.ki, 4)} vs ${fmt(o.ki, 4)} ${units.ki}, ` +
      `overshoot measured ${over(view)} vs ${over(o)}`;
  }
  function renderNyquistLegend(d) {
    const o = state.overlay;
    $('nyquist-legend-runs').textContent = o ? `filled: run ${d.run.id} · hollow, purple: run ${o.id}` : `run ${d.run.id}`;
  }

  // ---------------------------------------------------------------- the stabilising (K_p, K_i) region
  // GET /api/runs/<id>/region: the PI gains that stabilise the fitted model (D-partition), the
  // run's designs in it, the picked one ringed, and the overlaid run's gains placed on it.
  async function loadRegion(d) {
    state.region = null;
    try {
      const r = await getJson(`/api/runs/${encodeURIComponent(d.run.id)}/region`, 'rest/region');
      if (state.detail !== d) return;
      state.region = { run: d.run.id, reply: r };
    } catch (e) {
      if (state.detail !== d) return;
      state.region = { run: d.run.id, error: e.message };
    }
    drawRegion();
  }
  function toggleRegionZoom() {
    state.regionZoom = !state.regionZoom;
    $('region-zoom').textContent = state.regionZoom ? 'whole region' : 'zoom to designs';
    drawRegion();
  }
  function drawRegion() {
    const d = state.detail;
    const mine = state.region && d && state.region.run === d.run.id ? state.region : null;
    const rr = mine && mine.reply;
    const region = rr && rr.region;
    const units = runUnits(d);
    state.regionMarks = null;
    if (!region) {
      replacePlot('region', $('region-plot'), {}, null);
      // Why there is none: the server's reason, or the request's error.
      $('region-note').textContent = rr ? rr.reason : mine ? mine.error : '';
      return;
    }
    const picked = state.pickedDesign;
    const designs = rr.designs.map((g) => ({ kp: g.kp, ki: g.ki, inside: g.inside, point: g.point_index, design: g.design_index,
      picked: !!picked && picked.run === d.run.id && picked.point === g.point_index && picked.design === g.design_index }));
    const o = state.overlay && state.overlay.detail;
    const otherGains = [];
    if (o) for (const p of o.points) for (const g of p.designs || []) if (g.kp != null) otherGains.push({ kp: g.kp, ki: g.ki });
    const curve = (list) => {
      const sorted = [...list].sort((a, b) => a.kp - b.kp);
      return { x: sorted.map((g) => g.kp), y: sorted.map((g) => g.ki) };
    };
    const data = joined([{ x: region.kp, y: region.ki_max }, curve(designs.filter((g) => g.inside)),
      curve(designs.filter((g) => !g.inside)), curve(designs.filter((g) => g.picked)), curve(otherGains)]);
    // Zoomed: the designs' neighbourhood (they sit low in a set that reaches far up in K_i).
    const near = [...designs, ...otherGains];
    const zoom = state.regionZoom && near.length ? {
      x: [Math.min(region.kp_min, ...near.map((g) => g.kp)), Math.max(...near.map((g) => g.kp)) * 1.3],
      y: [0, Math.max(...near.map((g) => g.ki)) * 1.6] } : null;
    const scatter = (label, stroke, fill, size) => ({ label, stroke, fill, paths: () => null, points: { show: true, size, fill, stroke, width: 2 } });
    const run = `run ${d.run.id}`;
    replacePlot('region', $('region-plot'), {
      height: 240,
      scales: { x: { time: false, ...(zoom ? { range: zoom.x } : {}) }, y: zoom ? { range: zoom.y } : {} },
      axes: [{ label: `K_p [${units.kp}]` }, { label: `K_i [${units.ki}]`, size: 64, values: (_, v) => v.map((y) => fmt(y, 3)) }],
      series: [{ label: `K_p [${units.kp}]` },
        { label: 'stabilising set', stroke: '#2e8b57', fill: 'rgba(46, 139, 87, 0.12)', width: 1.5, spanGaps: true },
        scatter(`${run} designs`, '#1f5fbf', '#1f5fbf', 7),
        scatter(`${run} outside`, '#c0392b', '#ffffff', 8),
        scatter('picked', '#d9730d', 'rgba(0,0,0,0)', 15),
        scatter(o ? `run ${state.overlay.id} gains` : 'other run', OVERLAY_COLOUR, '#ffffff', 8)],
      legend: { live: false },
    }, data);
    const chosen = designs.find((g) => g.picked);
    state.regionMarks = { kp: region.kp, kiMax: region.ki_max, kpMin: region.kp_min, kpMax: region.kp_max,
      picked: chosen ? { kp: chosen.kp, ki: chosen.ki, inside: chosen.inside } : null, designs: designs.length, others: otherGains.length };
    const out = designs.filter((g) => !g.inside).length;
    $('region-note').textContent = `${rr.region.of}. ${fmt(region.kp_min, 4)} < Kp < ${fmt(region.kp_max, 4)} ${units.kp}; ` +
      `${designs.length - out} of ${designs.length} designs inside` + (chosen ? `; picked: Kp ${fmt(chosen.kp, 4)}, Ki ${fmt(chosen.ki, 4)} ${chosen.inside ? 'inside' : 'OUTSIDE'}` : '');
  }

  async function copyGains() {
    const text = state.pickedGains;
    if (!text) return;
    try {
      await navigator.clipboard.writeText(text);
      $('copy-message').textContent = 'copied';
    } catch (e) {
      // Without clipboard permission: select the gains so that Ctrl-C copies them.
      const range = document.createRange();
      range.selectNodeContents($('design-gains'));
      const sel = window.getSelection();
      sel.removeAllRanges();
      sel.addRange(range);
      $('copy-message').textContent = 'selected: press Ctrl-C';
    }
  }

  // ---------------------------------------------------------------- regression trend (rig history)
  // The metrics a trend plots, with their units (rig/accept/history.cpp's, docs/accept.md).
  const HISTORY_METRICS = [['overshoot_pct', 'overshoot [%]'], ['rise_time_s', 'rise time [s]'],
    ['settling_time_s', 'settling time [s]'], ['steady_error', 'steady error [y]'], ['trip_time_s', 'trip time [s]'],
    ['achieved_phase_margin_deg', 'φm achieved [deg]'], ['bandwidth_hz', 'bandwidth [Hz]']];

  async function loadSuites() {
    const { suites } = await getJson('/api/history', 'rest/suites');
    const select = $('history-suite');
    const current = select.value;
    select.replaceChildren(...suites.map((n) => el('option', { value: n }, n)));
    if (!suites.length) return;
    select.value = suites.includes(current) ? current : suites[0];
    await loadHistory(select.value);
  }

  async function loadHistory(suite) {
    const h = await getJson(`/api/history/${encodeURIComponent(suite)}`, 'rest/history');
    const ids = h.firmware_ids.map((f) => f.firmware_id);
    $('history-summary').textContent = `${h.cases.length} cases on ${ids.length} firmware ids (oldest first)`;
    const reg = $('history-regressions');
    reg.className = h.regressions.length ? 'form-message error' : 'form-message ok';
    reg.textContent = h.regressions.length
      ? h.regressions.map((r) => `${r.case}: ${r.from_status} on ${r.from} → ${r.to_status} on ${r.to} (${r.reason})`).join('; ')
      : 'no regression';
    const box = $('history-plots');
    for (const u of state.historyPlots || []) u.destroy();
    state.historyPlots = [];
    box.replaceChildren();
    const x = ids.map((_, i) => i);
    for (const c of h.cases) {
      for (const [metric, label] of HISTORY_METRICS) {
        const results = ids.map((id) => c.by_firmware[id] || null);
        const value = (r) => (r && r.measured && typeof r.measured[metric] === 'number' ? r.measured[metric] : null);
        const all = results.map(value);
        if (all.every((v) => v === null)) continue;
        const failed = results.map((r, i) => (r && r.status !== 'passed' ? all[i] : null));
        const fig = el('div', { class: 'history-plot', 'data-case': c.case, 'data-metric': metric },
          el('h4', {}, `${c.case} · ${label}`));
        box.append(fig);
        const u = new uPlot({
          width: Math.max(200, Math.floor(fig.getBoundingClientRect().width) - 8), height: 130, legend: { show: false },
          scales: { x: { time: false, range: [-0.5, Math.max(0.5, ids.length - 0.5)] } },
          axes: [{ label: 'firmware id', size: 34, splits: () => x, values: (_, v) => v.map((i) => shortId(ids[i])) },
            { label: label.slice(label.lastIndexOf('[')), size: 60, values: (_, v) => v.map((y) => fmt(y, 3)) }],
          series: [{}, { label, stroke: '#1f5fbf', width: 1.5, spanGaps: true, points: { show: true, size: 6 } },
            { label: 'failed', stroke: '#c0392b', paths: () => null, points: { show: true, size: 9, fill: '#c0392b' } }],
        }, [x, all, failed], fig);
        state.historyPlots.push(u);
      }
    }
    if (!box.children.length) box.append(el('p', { class: 'muted' }, 'no numeric metric in this suite\'s results'));
  }
  // A firmware id as an axis label: after its version (relayrig-0.1.0+<commit>...), at most 10 characters.
  const shortId = (id) => {
    const tail = id && id.includes('+') ? id.slice(id.indexOf('+') + 1) : id || '';
    return tail.length > 10 ? `${tail.slice(0, 9)}…` : tail;
  };

  // ---------------------------------------------------------------- Bode and step (uPlot)
  function replacePlot(key, container, opts, data) {
    if (state.plots[key]) state.plots[key].destroy();
    container.replaceChildren();
    state.plots[key] = data ? new uPlot({ width: widthOf(container), ...opts }, data, container) : null;
    if (!data) container.append(el('p', { class: 'muted empty' }, 'not available for this run'));
  }

  // Curves on different grids drawn on one x axis (uPlot.join leaves nulls between them).
  function joined(curves) {
    const present = curves.filter((c) => c && c.x && c.x.length);
    if (!present.length) return null;
    const data = uPlot.join(present.map((c) => [c.x, c.y]));
    // Back into the order asked, a null column for a curve that is absent.
    const out = [data[0]];
    let k = 1;
    for (const c of curves) out.push(c && c.x && c.x.length ? data[k++] : data[0].map(() => null));
    return out;
  }

  // A vertical marker with a label, drawn on a uPlot chart after its series.
  function marker(u, x, label, color, row) {
    if (x == null || !Number.isFinite(x)) return;
    const px = u.valToPos(x, 'x', true);
    const { top, height, left, width } = u.bbox;
    if (px < left || px > left + width) return;
    const g = u.ctx;
    const dpr = window.devicePixelRatio || 1;
    g.save();
    g.strokeStyle = color; g.fillStyle = color; g.lineWidth = dpr; g.setLineDash([4 * dpr, 3 * dpr]);
    g.beginPath(); g.moveTo(px, top); g.lineTo(px, top + height); g.stroke();
    g.setLineDash([]);
    g.font = `${11 * dpr}px system-ui, sans-serif`;
    const w = g.measureText(label).width;
    // Right of the line if it fits, else left of it, never out of the plotting area.
    const beside = px + 4 * dpr + w > left + width ? px - 4 * dpr - w : px + 4 * dpr;
    const tx = Math.max(left + 2 * dpr, Math.min(beside, left + width - w - 2 * dpr));
    g.textBaseline = 'top';
    g.textAlign = 'left';  // uPlot leaves its axes' alignment on the context
    g.fillText(label, tx, top + (4 + 14 * row) * dpr);
    g.restore();
  }

  // The picked design's open loop on the fitted model (what the tuner knows), the true
  // loop overlaid where the store kept it, and the model's margins marked.
  function drawBode(view, other) {
    const mb = view && view.model_bode, tb = view && view.truth_bode;
    const ob = other && other.view && other.view.model_bode;
    const extra = (key) => (other ? [ob && { x: ob.freq_hz, y: ob[key] }] : []);
    const data = joined([mb && { x: mb.freq_hz, y: mb.mag_db }, tb && { x: tb.freq_hz, y: tb.mag_db }, ...extra('mag_db')]);
    const phase = joined([mb && { x: mb.freq_hz, y: mb.phase_deg }, tb && { x: tb.freq_hz, y: tb.phase_deg }, ...extra('phase_deg')]);
    const run = other ? `run ${state.detail.run.id} ` : '';
    const m = view && view.model_margins;
    state.bodeMarks = m ? { pm: m.phase_margin_deg, fc: m.crossover_hz, gm: m.gain_margin_db, fp: m.phase_crossover_hz } : null;
    const x = { time: false, distr: 3 };
    const freqAxis = { label: 'frequency [Hz]' };
    const annotate = (which) => (u) => {
      const a = state.bodeMarks;
      if (!a) return;
      if (which === 'phase') {
        marker(u, a.fc, `φm ${fmt(a.pm, 3)}° at ${fmt(a.fc, 3)} Hz`, '#1f5fbf', 0);
      } else {
        marker(u, a.fc, `crossover ${fmt(a.fc, 3)} Hz`, '#1f5fbf', 0);
        marker(u, a.fp, `GM ${fmt(a.gm, 3)} dB at ${fmt(a.fp, 3)} Hz`, '#c0392b', 1);
      }
    };
    const series = (name) => [{}, { label: `${run}${name} C·M model`, stroke: '#1f5fbf', width: 1.5, spanGaps: true },
      { label: `${run}${name} C·P true`, stroke: '#555', dash: [5, 3], width: 1.2, spanGaps: true },
      ...(other ? [{ label: `${other.name} ${name} C·M model`, stroke: OVERLAY_COLOUR, width: 1.5, spanGaps: true }] : [])];
    // The legend only with an overlay: then it names both runs.
    const legend = { show: !!other, live: false };
    replacePlot('bodeMag', $('bode-mag'), {
      height: 190, scales: { x }, legend, hooks: { draw: [annotate('mag')] },
      axes: [freqAxis, { label: 'magnitude [dB]' }],
      series: [...series('|L|'), { label: '0 dB', stroke: '#999', dash: [4, 4], width: 1 }],
    }, data ? [...data, data[0].map(() => 0)] : null);
    replacePlot('bodePhase', $('bode-phase'), {
      height: 190, scales: { x }, legend, hooks: { draw: [annotate('phase')] },
      axes: [freqAxis, { label: 'phase [deg]' }],
      series: [...series('∠L'), { label: '−180°', stroke: '#c0392b', dash: [4, 4], width: 1 }],
    }, phase ? [...phase, phase[0].map(() => -180)] : null);
    $('bode-caption').textContent = !view ? 'Bode of the picked design'
      : `Bode of L: ${mb ? 'C·M on the fitted model (blue)' : 'no fitted model'}` +
        `${tb ? ', the true C·P (grey, dashed)' : '; no truth kept for this design'}` +
        `${ob ? `; ${other.name}'s C·M on its own model (purple)` : ''}`;
  }

  // The picked design's step: predicted on the model, true where kept, measured on the rig.
  function drawStep(view, other) {
    const ms = view && view.model_step, ts = view && view.truth_step, rs = view && view.measured_step;
    const ov = other && other.view;
    const oms = ov && ov.model_step, ors = ov && ov.measured_step;
    const data = joined([ms && { x: ms.t_s, y: ms.y }, ts && { x: ts.t_s, y: ts.y }, rs && { x: rs.t_s, y: rs.y },
      ...(other ? [oms && { x: oms.t_s, y: oms.y }, ors && { x: ors.t_s, y: ors.y }] : [])]);
    const run = other ? `run ${state.detail.run.id} ` : '';
    const name = other && other.name;
    // The time axis spans what was predicted and measured: the true step may be
    // kept for longer (60 periods of its point), which would squeeze them.
    const ends = [ms, rs, oms, ors].filter((c) => c && c.t_s && c.t_s.length).map((c) => c.t_s[c.t_s.length - 1]);
    const horizon = ends.length ? Math.max(...ends) : null;
    replacePlot('step', $('step-plot'), {
      height: 240,
      scales: { x: { time: false, range: (u, min, max) => [min, horizon != null && horizon > min ? Math.min(max, horizon) : max] } },
      axes: [{ label: 'time [s]' }, { label: 'output / reference y/r [1]' }],
      series: [{ label: 't [s]' },
        { label: `${run}predicted (model)`, stroke: '#1f5fbf', width: 1.5, spanGaps: true },
        { label: `${run}true`, stroke: '#555', dash: [5, 3], width: 1.2, spanGaps: true },
        { label: `${run}measured on the rig`, stroke: '#d9730d', width: 1.5, spanGaps: true },
        ...(other ? [{ label: `${name} predicted (model)`, stroke: OVERLAY_COLOUR, dash: [2, 2], width: 1.2, spanGaps: true },
          { label: `${name} measured on the rig`, stroke: OVERLAY_COLOUR, width: 1.5, spanGaps: true }] : []),
        { label: 'reference', stroke: '#999', dash: [4, 4], width: 1 }],
    }, data ? [...data, data[0].map(() => 1)] : null);
    state.stepSeries = data ? { model: !!ms, truth: !!ts, measured: !!rs } : null;
    $('step-caption').textContent = !view ? 'Closed-loop step of the picked design'
      : `Step: predicted on the model${ts ? ', true' : ''}${rs ? `, measured on the rig (step of ${fmt(rs.step_amplitude, 3)})` : ', not measured'}`;
  }

  // |estimate - truth| / |truth| in the complex plane [%]: the identification error
  // that a real bench cannot see (the truth comes from the simulator).
  function estimateErrorPct(estimate, truth) {
    if (!estimate || !truth || !truth.magnitude) return null;
    const dx = estimate.magnitude * Math.cos(estimate.phase) - truth.magnitude * Math.cos(truth.phase);
    const dy = estimate.magnitude * Math.sin(estimate.phase) - truth.magnitude * Math.sin(truth.phase);
    return (100 * Math.hypot(dx, dy)) / truth.magnitude;
  }

  function renderPoints(points, units) {
    const table = $('points-table');
    const head = ['#', 'τ [samples]', 'φm target [deg]', 'ω [rad/s]', 'period [samples]',
      `|P| DF [${units.plant}]`, '∠P DF [deg]', `|P| Fourier [${units.plant}]`, '∠P Fourier [deg]',
      `|P| true [${units.plant}]`, '∠P true [deg]', 'DF error [%]', 'Fourier error [%]',
      `Kp [${units.kp}]`, 'Ti [ms]', `Ki = Kp/Ti [${units.ki}]`, 'φm achieved [deg]', 'bandwidth [Hz]', 'overshoot [%]', 'status'];
    const ACHIEVED = head.indexOf('φm achieved [deg]');
    table.tHead.replaceChildren(el('tr', {}, ...head.map((h, i) => el('th', { class: i < head.length - 1 ? 'num' : '' }, h))));
    const body = table.tBodies[0];
    body.replaceChildren();
    for (const p of points) {
      const cells = [p.index, p.delay_samples, p.phase_margin_deg, p.omega_rad_s, p.period_samples,
        p.df?.magnitude, deg(p.df?.phase), p.fourier?.magnitude, deg(p.fourier?.phase),
        p.truth?.magnitude, deg(p.truth?.phase), estimateErrorPct(p.df, p.truth), estimateErrorPct(p.fourier, p.truth),
        p.kp, p.ti ? p.ti * 1e3 : null, p.ki,
        p.achieved_phase_margin_deg, p.bandwidth_hz, p.overshoot_pct];
      const missed = p.achieved_phase_margin_deg != null && Math.abs(p.achieved_phase_margin_deg - p.phase_margin_deg) > 2;
      body.append(el('tr', {},
        ...cells.map((c, i) => el('td', { class: 'num' + (i === ACHIEVED && missed ? ' warn' : '') }, fmt(c, 4))),
        el('td', {}, el('span', { class: `badge status-${p.status}` }, p.status))));
    }
  }

  // ---------------------------------------------------------------- campaign form
  function parseList(text, field, integer) {
    const tokens = text.split(/[\s,;]+/).filter(Boolean);
    if (!tokens.length) throw new Error(`${field}: expected a list of numbers, got nothing`);
    return tokens.map((t) => {
      const v = Number(t);
      if (!Number.isFinite(v) || (integer && !Number.isInteger(v))) {
        throw new Error(`${field}: expected ${integer ? 'whole numbers of samples' : 'numbers'}, got '${t}'`);
      }
      return v;
    });
  }

  function updateGridHint() {
    const cascade = $('campaign-loop').value === 'cascade';
    $('speed-stage').hidden = !cascade;
    try {
      const d = parseList($('campaign-delays').value, 'delays_samples', true);
      const m = parseList($('campaign-margins').value, 'phase_margins_deg', false);
      if (!cascade) {
        $('campaign-grid').textContent = `${d.length} delays × ${m.length} margins = ${d.length * m.length} designs`;
        return;
      }
      const sd = parseList($('speed-delays').value, 'speed.delays_samples', true);
      const sm = parseList($('speed-margins').value, 'speed.phase_margins_deg', false);
      $('campaign-grid').textContent = `current d and q: ${d.length} × ${m.length} designs each; speed: ${sd.length} × ${sm.length}`;
    } catch (e) {
      $('campaign-grid').textContent = '';
    }
  }

  // The request the form describes: one loop, or a cascade (docs/cascade.md) whose
  // current stages take the grid above and whose speed stage the fieldset.
  // An optional number field: absent when empty (the back end's default), else its value.
  function optionalNumber(id) {
    const text = $(id).value.trim();
    return text === '' ? undefined : Number(text);
  }

  function campaignRequest() {
    const loop = $('campaign-loop').value;
    const current = {
      delays_samples: parseList($('campaign-delays').value, loop === 'cascade' ? 'current.delays_samples' : 'delays_samples', true),
      phase_margins_deg: parseList($('campaign-margins').value, loop === 'cascade' ? 'current.phase_margins_deg' : 'phase_margins_deg', false),
      relay_amplitude: Number($('campaign-amplitude').value),
      relay_target_amplitude: optionalNumber('campaign-target'),
      record_samples: optionalNumber('campaign-record'),
    };
    // Fields beside the stages apply to every stage (docs/cascade.md).
    const common = {
      rig_id: $('campaign-rig').value,
      loop,
      estimator: $('campaign-estimator').value,
      current_limit_a: optionalNumber('campaign-current-limit'),
      voltage_limit_v: optionalNumber('campaign-voltage-limit'),
    };
    if (loop !== 'cascade') return { ...common, ...current };
    return {
      ...common,
      current,
      speed: {
        delays_samples: parseList($('speed-delays').value, 'speed.delays_samples', true),
        phase_margins_deg: parseList($('speed-margins').value, 'speed.phase_margins_deg', false),
        relay_amplitude: Number($('speed-amplitude').value),
        relay_target_amplitude: optionalNumber('speed-target'),
        speed_rad_s: Number($('speed-omega').value),
        load_connected: $('speed-load').checked,
        record_samples: 700,
        validation_samples: 250,
      },
      select: { rule: 'fastest_within_overshoot', max_overshoot_pct: Number($('cascade-max-overshoot').value) },
    };
  }

  async function submitCampaign(event) {
    event.preventDefault();
    const message = $('campaign-message');
    message.className = 'form-message';
    message.textContent = '';
    let body;
    try {
      body = campaignRequest();
    } catch (e) {
      message.className = 'form-message error';
      message.textContent = e.message;
      return;
    }
    const button = $('campaign-submit');
    button.disabled = true;
    try {
      const response = await fetch('/api/campaigns', {
        method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body),
      });
      const reply = fromServer(response.ok ? 'rest/campaign_accepted' : 'rest/error', await response.json().catch(() => ({})));
      if (!response.ok) {
        message.className = 'form-message error';
        message.textContent = `Refused (HTTP ${response.status}): ${reply.error || 'no reason given'}`;
      } else {
        message.className = 'form-message ok';
        message.textContent = `Campaign ${reply.campaign_id} started on ${body.rig_id}.`;
        trackProgress(reply.campaign_id, body);
        loadRuns().catch(() => {});
      }
    } catch (e) {
      message.className = 'form-message error';
      message.textContent = `Could not reach the server: ${e.message}`;
    } finally {
      button.disabled = false;
    }
  }

  // ---------------------------------------------------------------- campaign progress
  // The campaign this page started, point k of n over its stages (a cascade's are the
  // campaigns <id>-1, -2, -3: current_d, current_q, speed; docs/cascade.md), moved on by
  // its experiment_started and campaign_finished events.
  function trackProgress(id, body) {
    const stages = body.loop !== 'cascade' ? [{ loop: body.loop, n: body.delays_samples.length }]
      : [['current_d', body.current], ['current_q', body.current], ...[].concat(body.speed).map((s) => ['speed', s])]
        .map(([loop, s]) => ({ loop, n: s.delays_samples.length }));
    state.progress = { id, stages, total: stages.reduce((a, s) => a + s.n, 0), started_ms: Date.now() };
    showProgress(0, `${id}: started`);
    // Its first events may have come over /ws before the POST's answer.
    for (const e of recentEvents) onProgressEvent(e);
  }
  const recentEvents = [];  // the last few events, for a campaign whose id the page learns after them
  // Point k of n, the time since the campaign was started from this page, and,
  // while it runs, the time left at the pace of the points done so far.
  function showProgress(done, text, running = true) {
    const p = state.progress;
    $('campaign-progress').hidden = false;
    $('campaign-progress-bar').max = p.total;
    $('campaign-progress-bar').value = done;
    const elapsed_s = (Date.now() - p.started_ms) / 1000;
    const eta = running && done > 0 && done < p.total ? `, about ${fmt((elapsed_s / done) * (p.total - done), 2)} s left` : '';
    $('campaign-progress-text').textContent = `${text} (${fmt(elapsed_s, 3)} s${eta})`;
  }
  function onProgressEvent(e) {
    const p = state.progress;
    if (!p) return;
    const stage = p.stages.length === 1 ? (e.campaign_id === p.id ? 0 : -1)
      : e.campaign_id.startsWith(`${p.id}-`) ? Number(e.campaign_id.slice(p.id.length + 1)) - 1 : -1;
    if (!(stage >= 0 && stage < p.stages.length)) return;
    const before = p.stages.slice(0, stage).reduce((a, s) => a + s.n, 0);
    const where = p.stages.length > 1 ? `, stage ${stage + 1} of ${p.stages.length} (${p.stages[stage].loop})` : '';
    if (e.kind === 'experiment_started' && e.point_index != null) {
      showProgress(before + e.point_index, `${p.id}: point ${before + e.point_index + 1} of ${p.total}${where}`);
    } else if (e.kind === 'campaign_finished') {
      const status = e.payload.status;
      const last = stage === p.stages.length - 1 || status !== 'finished';
      showProgress(status === 'finished' ? before + p.stages[stage].n : $('campaign-progress-bar').value,
        `${p.id}: ${last ? status : `point ${before + p.stages[stage].n} of ${p.total}`}${where}` +
        `${e.payload.error ? `: ${e.payload.error}` : ''}`, !last);
    }
  }

  // ---------------------------------------------------------------- events
  // An event in words, with its units (the raw payload stays one click away).
  function describeEvent(e) {
    const q = e.payload || {};
    const g = (k) => (q[k] != null ? fmt(q[k], 4) : '—');
    switch (e.kind) {
      case 'campaign_started': return `started on ${q.plant || 'the rig'}${q.run_id ? `, run ${q.run_id}` : ''}`;
      case 'experiment_started':
        return `relay test: τ = ${g('delay_samples')} samples, U = ${g('relay_amplitude')}, T_s = ${q.sample_time_s != null ? fmt(q.sample_time_s * 1e6, 4) : '—'} µs`;
      case 'point_identified':
        return `identified: ω = ${g('omega_rad_s')} rad/s${q.fourier ? `, |P| = ${fmt(q.fourier.magnitude, 4)}, ∠P = ${fmt(deg(q.fourier.phase), 4)}°` : ''}${q.status && q.status !== 'identified' ? ` (${q.status})` : ''}`;
      case 'gains_designed': return `designed for φm ${g('phase_margin_deg')}°: K_p = ${g('kp')}, K_i = ${g('ki')}`;
      case 'validation_result':
        return `step on the rig, φm ${g('phase_margin_deg')}°: overshoot ${q.validation ? fmt(q.validation.overshoot_pct, 3) : '—'} %` +
          (q.validation && q.validation.rise_time_s != null ? `, rise ${fmt(q.validation.rise_time_s * 1e3, 3)} ms` : '');
      case 'pole_placement_design': return `${q.method || 'seed 2'}: K_p = ${g('kp')}, K_i = ${g('ki')}${q.failure ? ` (${q.failure})` : ''}`;
      case 'campaign_finished': return `${q.status || 'ended'}${q.error ? `: ${q.error}` : ''}`;
      case 'error': return q.error || 'error';
      default: return '';
    }
  }

  function onEvent(e) {
    recentEvents.push(e);
    if (recentEvents.length > 16) recentEvents.shift();
    onProgressEvent(e);
    const list = $('events');
    if (list.firstElementChild && list.firstElementChild.classList.contains('muted')) list.replaceChildren();
    const payload = e.payload && Object.keys(e.payload).length ? JSON.stringify(e.payload) : '';
    const time = new Date().toISOString().slice(11, 23);
    list.prepend(el('li', { class: `event kind-${e.kind}` },
      el('span', { class: 'mono muted' }, time), ' ', el('b', {}, e.kind), ' ',
      el('span', { class: 'mono' }, `${e.campaign_id}${e.point_index != null ? ` #${e.point_index}` : ''}`), ' ',
      el('span', { class: 'readable' }, describeEvent(e)),
      payload ? el('details', { class: 'payload' }, el('summary', {}, 'data'), el('span', { class: 'mono muted' }, payload))
        : ''));
    while (list.children.length > EVENTS_KEPT) list.lastElementChild.remove();
    if (e.kind === 'campaign_finished' || e.kind === 'campaign_started') loadRuns().catch(() => {});
    // A running run's details follow its campaign: the campaign stores a point before
    // it starts the next delay's experiment, and its last one before it finishes.
    const stored = e.kind === 'experiment_started' || e.kind === 'campaign_finished';
    if (stored && e.run_id !== null && String(state.selectedRun) === String(e.run_id)) selectRun(e.run_id);
  }

  // ---------------------------------------------------------------- WebSocket
  // Broadcast frames carry `seq`: a gap is that many frames the server dropped for this client.
  const BROADCAST_TYPES = new Set(['rigs', 'status', 'scope', 'event']);
  function countSeq(seq) {
    const l = state.scopeLive;
    if (l.lastSeq !== null && seq > l.lastSeq + 1) l.missed += seq - l.lastSeq - 1;
    l.lastSeq = seq;
  }
  let socket = null;
  let retryMs = 500;
  function connect() {
    const badge = $('ws-state');
    socket = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws`);
    socket.onopen = () => {
      badge.textContent = 'live: connected'; badge.className = 'badge badge-ok'; retryMs = 500;
      state.scopeLive.lastSeq = null;  // frames broadcast while disconnected are not a queue's drops
    };
    socket.onclose = () => {
      badge.textContent = 'live: reconnecting'; badge.className = 'badge badge-bad';
      setTimeout(connect, retryMs);
      retryMs = Math.min(retryMs * 2, 8000);
    };
    socket.onmessage = (m) => {
      let frame;
      try { frame = JSON.parse(m.data); } catch (e) { return; }
      if (frame === null || typeof frame !== 'object') return;
      frame = fromServer(`ws/${frame.type}`, frame);
      if (BROADCAST_TYPES.has(frame.type)) countSeq(frame.seq);
      switch (frame.type) {
        case 'hello': $('server-version').textContent = `server ${frame.version}`; break;
        case 'rigs': renderRigs(frame.rigs); break;
        case 'scope': onScope(frame); break;
        case 'status': renderStatus(frame); break;
        case 'event': onEvent(frame); break;
        case 'pong': break;
        case 'error': console.warn('server:', frame.error); break;
        default: break;
      }
    };
  }
  // Keeps proxies and the server's idle timeout from closing a quiet connection.
  setInterval(() => { if (socket && socket.readyState === WebSocket.OPEN) socket.send('{"type":"ping"}'); }, 20000);

  // ---------------------------------------------------------------- accounts, emergency stop
  // docs/web.md, "Accounts and roles": a server started with --tokens answers only
  // a signed-in page; the session is an HttpOnly cookie the page never sees.
  function showSession(session) {
    const signedIn = session.auth === 'tokens' && session.signed_in;
    $('session-state').textContent = session.auth === 'open' ? 'open (loopback)'
      : signedIn ? `${session.role} ${session.token_id}` : 'not signed in';
    $('sign-out').hidden = !signedIn;
  }
  async function signIn(event) {
    event.preventDefault();
    const message = $('sign-in-message');
    const response = await fetch('/api/login', {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ token: $('sign-in-token').value.trim() }),
    });
    const body = await response.json().catch(() => ({}));
    if (!response.ok) { message.textContent = fromServer('rest/error', body).error || `HTTP ${response.status}`; return; }
    $('sign-in-token').value = '';
    $('sign-in').hidden = true;
    showSession(fromServer('rest/session', body));
    start();
  }
  async function signOut() {
    await fetch('/api/logout', { method: 'POST' });
    location.reload();
  }
  async function emergencyStop() {
    const box = $('estop-result');
    const ids = [...new Set(state.rigs.map((r) => r.rig_id))];
    if (ids.length === 0 && $('campaign-rig').value) ids.push($('campaign-rig').value);
    box.hidden = false;
    box.className = 'status-strip fault';
    if (ids.length === 0) { box.textContent = 'Emergency stop: no rig heard on the bus'; return; }
    const lines = await Promise.all(ids.map(async (id) => {
      try {
        const response = await fetch(`/api/rigs/${encodeURIComponent(id)}/disarm`, { method: 'POST' });
        const body = await response.json().catch(() => ({}));
        if (!response.ok) return `${id}: ${fromServer('rest/error', body).error || `HTTP ${response.status}`}`;
        const d = fromServer('rest/disarm', body);
        const ended = d.campaign_id ? `, campaign ${d.campaign_id} ended` : '';
        return d.acknowledged ? `${id}: controller disarmed from step ${d.effective_step}${ended}`
          : `${id}: MODE_DISABLED sent, not acknowledged yet${ended}`;
      } catch (e) { return `${id}: ${e.message}`; }
    }));
    box.textContent = `Emergency stop — ${lines.join('; ')}`;
  }

  // ---------------------------------------------------------------- start
  function redrawAll() {
    if (state.scopePlot) state.scopePlot.setSize({ width: widthOf($('scope-plot')), height: 260 });
    // At once, to the new width: the details' redraw below waits for its design's requests.
    for (const u of Object.values(state.plots)) if (u) u.setSize({ width: widthOf(u.root.parentNode), height: u.height });
    if (state.detail) renderDetail(state.detail);
  }

  async function main() {
    if (typeof uPlot === 'undefined') {
      showFatal('vendor/uPlot.iife.min.js is missing: run `npm ci` in web/ (./rig.sh setup does) and rebuild.');
      return;
    }
    $('campaign-form').addEventListener('submit', submitCampaign);
    $('nyquist-zoom').addEventListener('click', toggleNyquistZoom);
    $('scope-pause').addEventListener('click', () => setScopePaused(!state.scopeFrozen));
    $('scope-zoom-in').addEventListener('click', zoomScopeIn);
    $('scope-zoom-reset').addEventListener('click', () => zoomScope(null));
    $('scope-plot').addEventListener('keydown', onScopeKey);
    setInterval(() => { if (state.scopeLive.frames) showScopeLag(); }, 1000);
    $('copy-gains').addEventListener('click', copyGains);
    $('overlay-run').addEventListener('change', pickOverlay);
    $('region-zoom').addEventListener('click', toggleRegionZoom);
    $('history-suite').addEventListener('change', () => loadHistory($('history-suite').value).catch((e) => showFatal(e.message)));
    $('nyquist-plot').addEventListener('mousemove', onNyquistHover);
    $('nyquist-plot').addEventListener('mouseleave', () => { $('nyquist-tip').hidden = true; });
    $('campaign-delays').addEventListener('input', updateGridHint);
    $('campaign-margins').addEventListener('input', updateGridHint);
    for (const id of ['campaign-loop', 'speed-delays', 'speed-margins']) $(id).addEventListener('input', updateGridHint);
    $('campaign-loop').addEventListener('change', updateGridHint);
    updateGridHint();
    let resizeTimer = null;
    window.addEventListener('resize', () => { clearTimeout(resizeTimer); resizeTimer = setTimeout(redrawAll, 150); });
    $('estop').addEventListener('click', emergencyStop);
    $('sign-in').addEventListener('submit', signIn);
    $('sign-out').addEventListener('click', signOut);
    let session;
    try {
      session = await getJson('/api/session', 'rest/session');
    } catch (e) {
      showFatal(`The server did not answer as expected: ${e.message}`);
      return;
    }
    showSession(session);
    if (session.auth === 'tokens' && !session.signed_in) {
      $('sign-in').hidden = false;
      return;
    }
    start();
  }
  async function start() {
    connect();
    try {
      const health = await getJson('/api/health', 'rest/health');
      $('server-version').textContent = `server ${health.version}`;
      const { rigs } = await getJson('/api/rigs', 'rest/rigs');
      renderRigs(rigs);
      await loadRuns();
      await loadSuites();
    } catch (e) {
      showFatal(`The server did not answer as expected: ${e.message}`);
    }
  }
  // For tests and the browser console: the axis labels of every uPlot chart and
  // where the Nyquist points are drawn (CSS pixels within the canvas).
  window.relayrigDashboard = {
    pickedDesign: () => state.pickedDesign,
    // What the scope shows: its x range and the times of its first and last samples, and the frames received.
    scopeView: () => {
      const u = state.scopePlot;
      if (!u) return null;
      const t = u.data[0];
      return { xMin: u.scales.x.min, xMax: u.scales.x.max, first: t[0], last: t[t.length - 1], samples: t.length,
        paused: !!state.scopeFrozen, framesReceived: state.scopeLive.frames, staleDropped: state.scopeLive.stale };
    },
    // A scope frame as if it came over /ws (the browser test's stale frame).
    feedScope: (frame) => onScope(frame),
    stepSeries: () => state.stepSeries,
    // The overlay: each plot's series labels with the number of values each draws.
    seriesOf: (key) => {
      const u = state.plots[key];
      return u ? u.series.map((x, i) => ({ label: x.label, values: u.data[i].filter((v) => v != null).length })) : null;
    },
    // With the top of the K_i axis as drawn (uPlot sets its scales when it draws).
    regionMarks: () => state.regionMarks && { ...state.regionMarks, kiShown: state.plots.region ? state.plots.region.scales.y.max : null },
    bodeMarks: () => state.bodeMarks,
    nyquistMarks: () => (state.nyquistMarks || []).map((m) => ({ x: m.x, y: m.y, label: m.label })),
    axisLabels: () => Object.fromEntries(Object.entries({ scope: state.scopePlot, ...state.plots })
      .filter(([, u]) => u).map(([k, u]) => [k, u.axes.map((a) => a.label)])),
  };
  main();
})();
