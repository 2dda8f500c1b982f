// What the headless-browser tests of tests/web share: their flags, Debian's Chromium
// through npm's playwright-core (no browser download, a fresh profile), the check of
// every key the page reads against docs/web.md, pixel counts of canvases, and the
// ok / not ok lines they print.
import { existsSync, mkdtempSync, rmSync } from 'node:fs';
import { createRequire } from 'node:module';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';

export const SKIP = 77;
export const CHROMIUM = '/usr/bin/chromium';

// --name value pairs of the command line.
export function parseArgs(argv) {
  return Object.fromEntries(argv.reduce((pairs, v, i, all) => {
    if (v.startsWith('--')) pairs.push([v.slice(2), all[i + 1]]);
    return pairs;
  }, []));
}

// playwright-core's chromium from web/node_modules; exits 77 (CTest SKIP) without it, 1 without Chromium.
export function loadChromium(nodeModules) {
  if (!nodeModules || !existsSync(join(nodeModules, 'playwright-core'))) {
    console.log(`SKIP: ${nodeModules}/playwright-core is absent (run npm ci in web/)`);
    process.exit(SKIP);
  }
  if (!existsSync(CHROMIUM)) {
    console.error(`FAIL: ${CHROMIUM} is missing (Debian package chromium; ./rig.sh setup installs it)`);
    process.exit(1);
  }
  const require = createRequire(join(resolve(nodeModules), 'noop.js'));
  return require('playwright-core').chromium;
}

// Headless Chromium with a fresh profile directory (playwright passes it as --user-data-dir);
// close() also removes the profile.
export async function launchBrowser(chromium, viewport) {
  const profile = mkdtempSync(join(tmpdir(), 'relayrig-chromium-'));
  const browser = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    viewport,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
      '--disable-component-update', '--disable-sync', '--no-first-run'],
  });
  const page = browser.pages()[0] || await browser.newPage();
  return {
    browser, page,
    close: async () => {
      await browser.close().catch(() => {});
      rmSync(profile, { recursive: true, force: true });
    },
  };
}

// The shape tables of docs/web.md: { shape: { key path: [type alternatives] } }, from
// the lines after each `<!-- contract: NAME -->` (the C++ reader is
// tests/dashboard/web_contract.hpp; docs/web.md gives the grammar).
export function parseContract(markdown) {
  const shapes = {};
  let name = null, header = null;
  for (const line of markdown.split('\n')) {
    const marker = line.match(/^<!-- contract: (\S+) -->/);
    if (marker) { name = marker[1]; header = null; continue; }
    if (!name) continue;
    if (!line.startsWith('|')) { if (header) name = null; continue; }
    const cells = line.replace(/\\\|/g, '\u0000').split('|').slice(1, -1)
      .map((c) => c.replace(/\u0000/g, '|').replaceAll('`', '').trim());
    if (!header) { header = cells; continue; }
    if (cells[0].startsWith('---') || header.join('|') !== 'key|type|unit|required|meaning') continue;
    (shapes[name] ||= {})[cells[0]] = cells[1].split(' or ').map((t) => t.trim());
  }
  return shapes;
}

// Runs in the page before app.js: window.relayrigCheckReads(shape, value), which
// app.js's fromServer() hands every JSON value from the server to, returns the value
// wrapped in Proxies that record each key the page reads, following the types of the
// table into nested objects, arrays of tables and referenced tables. A key the
// table does not list for that shape is a violation.
export function installReadCheck(shapes) {
  const violations = [];
  const reads = {};
  const isShape = (t) => Object.prototype.hasOwnProperty.call(shapes, t);
  const ignored = new Set(['then', 'toJSON']);  // asked by await and JSON.stringify of any object
  function typed(shape, path, types, value) {
    if (value === null || typeof value !== 'object') return value;
    for (const t of types) {
      if (Array.isArray(value)) {
        if (t.endsWith('[]')) return isShape(t.slice(0, -2)) ? arrayOf(t.slice(0, -2), value) : value;
      } else if (isShape(t)) {
        return objectOf(t, '', value);
      } else if (t === 'object') {
        return objectOf(shape, path, value);
      } else if (t === 'object (open)') {
        return value;
      }
    }
    return value;
  }
  function objectOf(shape, prefix, value) {
    return new Proxy(value, {
      get(target, key, receiver) {
        const v = Reflect.get(target, key, receiver);
        if (typeof key !== 'string' || ignored.has(key)) return v;
        const path = prefix ? `${prefix}.${key}` : key;
        (reads[shape] ||= new Set()).add(path);
        const types = shapes[shape][path];
        if (!types) { violations.push(`${shape}: ${path}`); return v; }
        return typed(shape, path, types, v);
      },
    });
  }
  function arrayOf(shape, value) {
    return new Proxy(value, {
      get(target, key, receiver) {
        const v = Reflect.get(target, key, receiver);
        return typeof key === 'string' && /^\d+$/.test(key) ? typed(shape, '', [shape], v) : v;
      },
    });
  }
  window.relayrigCheckReads = (shape, value) => {
    if (!isShape(shape)) { violations.push(`${shape}: no such table in docs/web.md`); return value; }
    return typed(shape, '', [shape], value);
  };
  window.relayrigContractReads = () => ({
    violations: [...violations],
    reads: Object.fromEntries(Object.entries(reads).map(([k, v]) => [k, [...v].sort()])),
  });
}

// Counts pixels of a canvas that differ from its most common colour.
export async function nonBlankPixels(page, selector) {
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

// Counts pixels of the canvases of `selector` within 40 (per channel) of the colour '#rrggbb'
// (a plot's stroke: anti-aliasing blends its edges, not its centre line).
export async function pixelsOfColour(page, selector, hex) {
  const rgb = [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16));
  return page.$$eval(selector, (canvases, want) => canvases.reduce((sum, c) => {
    const { data } = c.getContext('2d').getImageData(0, 0, c.width, c.height);
    let n = 0;
    for (let i = 0; i < data.length; i += 4) {
      if (data[i + 3] > 200 && Math.abs(data[i] - want[0]) < 40 && Math.abs(data[i + 1] - want[1]) < 40
        && Math.abs(data[i + 2] - want[2]) < 40) n++;
    }
    return sum + n;
  }, 0), rgb);
}

// A named check: prints `ok - name` or `not ok - name` with why, and when; `results` keeps them.
export function checks() {
  const results = [];
  const t0 = Date.now();
  const at = () => `${((Date.now() - t0) / 1000).toFixed(1)} s`;
  async function check(name, body) {
    try {
      await body();
      results.push([name, true]);
      console.log(`ok - ${name} (at ${at()})`);
      return true;
    } catch (e) {
      results.push([name, false]);
      console.log(`not ok - ${name} (at ${at()})\n  ${String(e.message).split('\n').join('\n  ')}`);
      return false;
    }
  }
  const failed = () => results.filter(([, ok]) => !ok).length;
  const summary = () => console.log(`${results.length - failed()} passed, ${failed()} failed`);
  return { check, results, failed, summary };
}
