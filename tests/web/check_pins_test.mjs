// web/check_pins.cjs, which ./rig.sh setup runs before `npm ci`: it refuses a Node.js
// outside a pinned package's engines.node with a message naming both versions, reads
// npm's range grammar as npm does, and finds a node_modules that differs from the lock.
//
//   node check_pins_test.mjs --script web/check_pins.cjs
//
// Exit 0 pass, 1 fail.
import { spawnSync } from 'node:child_process';
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import assert from 'node:assert/strict';

const script = resolve(process.argv[process.argv.indexOf('--script') + 1]);
const { satisfies } = createRequire(import.meta.url)(script);
const node = process.versions.node;
const [major] = node.split('.').map(Number);
const dir = mkdtempSync(join(tmpdir(), 'relayrig-check-pins-'));

function run(...args) {
  const r = spawnSync(process.execPath, [script, ...args], { encoding: 'utf8', timeout: 30_000 });
  return { status: r.status, out: r.stdout.trim(), err: r.stderr.trim() };
}

// A lock like web/package-lock.json (lockfileVersion 3) with one pinned package.
function lock(name, version, engines) {
  const file = join(dir, `${name}-${version}.json`);
  const entry = { version, dev: true, ...(engines ? { engines: { node: engines } } : {}) };
  writeFileSync(file, JSON.stringify({
    name: 'fixture', lockfileVersion: 3, packages: { '': { name: 'fixture' }, [`node_modules/${name}`]: entry },
  }));
  return file;
}

const results = [];
function check(name, body) {
  try {
    body();
    results.push(true);
    console.log(`ok - ${name}`);
  } catch (e) {
    results.push(false);
    console.log(`not ok - ${name}\n  ${String(e.message).split('\n').join('\n  ')}`);
  }
}

check('a Node.js below a pin\'s engines.node is refused, naming the Node found and the range needed', () => {
  const r = run('engines', '--lock', lock('playwright-core', '9.9.9', `>=${major + 1}`));
  assert.equal(r.status, 1);
  assert.match(r.err, new RegExp(`Node\\.js ${node.replaceAll('.', '\\.')} \\(`));
  assert.match(r.err, new RegExp(`playwright-core 9\\.9\\.9 needs Node\\.js >=${major + 1}`));
});

check('a Node.js inside every pin\'s engines.node passes, and a pin without engines is not judged', () => {
  assert.equal(run('engines', '--lock', lock('playwright-core', '1.0.0', `>=${major}`)).status, 0);
  assert.equal(run('engines', '--lock', lock('uplot', '1.0.0', undefined)).status, 0);
});

check('a range outside the grammar it reads is refused rather than passed', () => {
  const r = run('engines', '--lock', lock('odd', '1.0.0', 'latest'));
  assert.equal(r.status, 1);
  assert.match(r.err, /odd 1\.0\.0 gives engines\.node "latest", which this check cannot read/);
});

check('ranges are read as npm reads them (>=, <, ^, ~, x, hyphen, ||)', () => {
  const cases = [
    ['18.20.4', '>=18', 'true'], ['18.20.4', '>=20', 'false'], ['18.20.4', '>=18.20.5', 'false'],
    ['18.20.4', '^18.0.0', 'true'], ['20.0.0', '^18.0.0', 'false'], ['0.2.5', '^0.2.3', 'true'],
    ['0.3.0', '^0.2.3', 'false'], ['18.20.4', '~18.20', 'true'], ['18.21.0', '~18.20', 'false'],
    ['18.20.4', '18.x', 'true'], ['19.0.0', '18.x', 'false'], ['18.20.4', '14 - 18', 'true'],
    ['19.0.0', '14 - 18', 'false'], ['18.20.4', '< 18', 'false'], ['18.20.4', '^16 || ^18', 'true'],
    ['18.20.4', '^20 || ^22', 'false'], ['18.20.4', '>= 16 <19', 'true'], ['18.20.4', '*', 'true'],
    ['18.20.4', '>18', 'false'], ['19.0.0', '>18', 'true'], ['18.20.4', 'latest', 'unreadable'],
  ];
  for (const [version, range, expected] of cases) {
    const got = satisfies(version, range);
    assert.equal(got === undefined ? 'unreadable' : String(got), expected, `${version} against "${range}"`);
  }
});

check('a node_modules with another version than the lock, or without the package, differs', () => {
  const modules = join(dir, 'node_modules');
  mkdirSync(join(modules, 'uplot'), { recursive: true });
  writeFileSync(join(modules, 'uplot', 'package.json'), JSON.stringify({ name: 'uplot', version: '1.6.32' }));
  assert.equal(run('installed', '--lock', lock('uplot', '1.6.32'), '--node-modules', modules).status, 0);
  const other = run('installed', '--lock', lock('uplot', '1.6.31'), '--node-modules', modules);
  assert.equal(other.status, 1);
  assert.match(other.err, /uplot 1\.6\.32 \(the lock pins 1\.6\.31\)/);
  assert.match(run('installed', '--lock', lock('gone', '1.0.0'), '--node-modules', modules).err,
    /gone absent \(the lock pins 1\.0\.0\)/);
});

check('bad arguments exit 2 with what was expected', () => {
  const r = run('engine');
  assert.equal(r.status, 2);
  assert.match(r.err, /expected "engines" or "installed", got "engine"/);
  assert.equal(run('engines', '--lock', join(dir, 'missing.json')).status, 2);
});

rmSync(dir, { recursive: true, force: true });
const failed = results.filter((ok) => !ok).length;
console.log(`${results.length - failed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
