// Checks the machine's Node.js and web/node_modules against web/package-lock.json,
// for ./rig.sh setup (so that a Node too old for a pinned package is named there,
// not found later by a failing browser test):
//
//   node check_pins.cjs engines   [--lock FILE]                    exit 1: this Node is outside a pin's engines.node
//   node check_pins.cjs installed [--lock FILE] [--node-modules DIR]  exit 1: node_modules differs from the lock
//
// Exit 2 for bad arguments or a lock it cannot read. require() gives satisfies(version,
// range) for the test (tests/web/check_pins_test.mjs). Written in the oldest syntax
// (CommonJS, no ?. or ??) so that an old Node still runs it and gets the message.
'use strict';
const fs = require('fs');
const path = require('path');

function fail(code, message) {
  process.stderr.write(message + '\n');
  process.exit(code);
}

// "1.2.3" -> [1, 2, 3]; missing parts of "18" or "18.x" are null (a wildcard).
function parseVersion(text) {
  const m = /^v?(\d+|[xX*])(?:\.(\d+|[xX*]))?(?:\.(\d+|[xX*]))?(?:[-+].*)?$/.exec(text);
  if (!m) return undefined;
  return [m[1], m[2], m[3]].map(function (p) { return p === undefined || /[xX*]/.test(p) ? null : Number(p); });
}

function compare(a, b) {
  for (let i = 0; i < 3; ++i) if (a[i] !== b[i]) return a[i] < b[i] ? -1 : 1;
  return 0;
}

// One comparator of npm's range grammar (">=18", "^18.0.0", "~20.1", "18.x", "*")
// as a list of [operator, full version] bounds that must all hold.
function bounds(comparator) {
  const m = /^(>=|<=|>|<|=|\^|~)?\s*(.*)$/.exec(comparator);
  const op = m[1] || '=';
  const v = parseVersion(m[2]);
  if (!v) return undefined;
  if (v[0] === null) return [];  // "*" or "x": any version
  const floor = v.map(function (p) { return p === null ? 0 : p; });
  const known = v.indexOf(null) < 0 ? 3 : v.indexOf(null);
  // The exclusive upper bound of a partial version ("18" -> <19.0.0, "18.2" -> <18.3.0).
  const next = function (depth) {
    const up = floor.slice(0, depth).concat([0, 0, 0]).slice(0, 3);
    up[depth - 1] += 1;
    return up;
  };
  switch (op) {
    case '>=': return [['>=', floor]];
    case '>': return known === 3 ? [['>', floor]] : [['>=', next(known)]];
    case '<': return [['<', floor]];
    case '<=': return known === 3 ? [['<=', floor]] : [['<', next(known)]];
    case '=': return known === 3 ? [['=', floor]] : [['>=', floor], ['<', next(known)]];
    case '~': return [['>=', floor], ['<', next(Math.min(Math.max(known, 1), 2))]];
    case '^': {
      const first = floor[0] !== 0 || known === 1 ? 1 : floor[1] !== 0 || known === 2 ? 2 : 3;
      return [['>=', floor], ['<', next(first)]];
    }
  }
  return undefined;
}

function holds(bound, version) {
  const c = compare(version, bound[1]);
  return { '>=': c >= 0, '>': c > 0, '<': c < 0, '<=': c <= 0, '=': c === 0 }[bound[0]];
}

// Whether `version` satisfies the range (alternatives by "||", comparators by
// spaces, "A - B" hyphen ranges); undefined if the range is not in that grammar.
function satisfies(version, range) {
  const v = parseVersion(version);
  let understood = true;
  const ok = range.split('||').some(function (alternative) {
    const text = alternative.trim().replace(/^(\S+)\s+-\s+(\S+)$/, '>=$1 <=$2').replace(/(>=|<=|>|<|=|\^|~)\s+/g, '$1');
    const all = [];
    for (const comparator of text === '' ? ['*'] : text.split(/\s+/)) {
      const b = bounds(comparator);
      if (!b) { understood = false; return false; }
      all.push.apply(all, b);
    }
    return all.every(function (b) { return holds(b, v); });
  });
  return understood ? ok : undefined;
}

function readLock(file) {
  try {
    return JSON.parse(fs.readFileSync(file, 'utf8'));
  } catch (e) {
    fail(2, 'check_pins: ' + file + ': cannot read the lock (' + e.message + ')');
  }
}

// The locked packages as [name, entry]: "node_modules/a/node_modules/b" is b.
function pinned(lock) {
  return Object.keys(lock.packages || {}).filter(function (key) { return key !== ''; }).map(function (key) {
    return [key.slice(key.lastIndexOf('node_modules/') + 'node_modules/'.length), key, lock.packages[key]];
  });
}

function checkEngines(lockFile) {
  const lock = readLock(lockFile);
  const node = process.versions.node;
  const problems = [];
  for (const [name, , entry] of pinned(lock)) {
    const range = entry.engines && entry.engines.node;
    if (!range) continue;
    const ok = satisfies(node, range);
    if (ok === undefined) {
      problems.push(name + ' ' + entry.version + ' gives engines.node "' + range + '", which this check cannot read');
    } else if (!ok) {
      problems.push(name + ' ' + entry.version + ' needs Node.js ' + range);
    }
  }
  if (problems.length > 0) {
    fail(1, 'Node.js ' + node + ' (' + process.execPath + ') does not run what ' + lockFile + ' pins: ' +
      problems.join('; ') + '. Put such a Node.js first on PATH, or pin a version whose engines.node accepts ' +
      node + ' (npm view PACKAGE@VERSION engines).');
  }
}

function checkInstalled(lockFile, nodeModules) {
  const lock = readLock(lockFile);
  const base = path.dirname(path.resolve(nodeModules));
  const differs = [];
  for (const [name, key, entry] of pinned(lock)) {
    let installed;
    try {
      installed = JSON.parse(fs.readFileSync(path.join(base, key, 'package.json'), 'utf8')).version;
    } catch (e) {
      installed = 'absent';
    }
    if (installed !== entry.version) differs.push(name + ' ' + installed + ' (the lock pins ' + entry.version + ')');
  }
  if (differs.length > 0) {
    fail(1, 'check_pins: ' + nodeModules + ' differs from ' + lockFile + ': ' + differs.join('; '));
  }
}

module.exports = { satisfies: satisfies };

function main(argv) {
  const option = function (name, fallback) {
    const i = argv.indexOf(name);
    if (i < 0) return fallback;
    if (i + 1 >= argv.length) fail(2, 'check_pins: ' + name + ': expected a path after it');
    return argv[i + 1];
  };
  const lockFile = option('--lock', path.join(__dirname, 'package-lock.json'));
  const nodeModules = option('--node-modules', path.join(__dirname, 'node_modules'));
  if (argv[0] === 'engines') checkEngines(lockFile);
  else if (argv[0] === 'installed') checkInstalled(lockFile, nodeModules);
  else fail(2, 'check_pins: expected "engines" or "installed", got "' + argv.join(' ') + '"');
}

if (require.main === module) main(process.argv.slice(2));
