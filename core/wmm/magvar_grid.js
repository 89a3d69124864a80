#!/usr/bin/env node
// Prints the npm package magvar's WMM2025 field on a fixed grid as JSON, for
// core/wmm/wmm_magvar_test.cpp to compare earmag::wmm against an independent
// implementation.
//
// Usage: node magvar_grid.js <path to the installed magvar package directory>
//
// Output (stdout): {"magvar_version": "...", "points": [{"lat", "lon",
// "alt_km", "year", "declination", "inclination", "x", "y", "z", "h", "f"}]}
// with magvar's own rounding (angles to 0.01 deg, intensities to 0.1 nT).
//
// The grid is deterministic so that a failure can be reproduced point by
// point: it mixes a latitude x longitude lattice that includes both poles,
// points a few metres from them and both sides of the date line, with a
// pseudo-random scatter from a fixed-seed generator. Altitudes span 0-10 km
// and dates 2025.0-2029.99.
'use strict';

const fs = require('fs');
const path = require('path');

if (process.argv.length !== 3) {
  process.stderr.write('usage: node magvar_grid.js <magvar package dir>\n');
  process.exit(2);
}
const packageDir = path.resolve(process.argv[2]);
const { magneticField } = require(packageDir);
const version = JSON.parse(fs.readFileSync(path.join(packageDir, 'package.json'), 'utf8')).version;

const latitudes = [-90, -89.9999, -89.5, -85, -75, -60, -45, -30, -15, 0,
                   15, 30, 45, 60, 75, 85, 89.5, 89.9999, 90];
const longitudes = [-180, -179.999, -150, -120, -90, -60, -30, 0,
                    30, 60, 90, 120, 150, 179.999, 180];
const altitudesKm = [0, 0.25, 1, 2.5, 5, 10];
const years = [2025.0, 2025.37, 2026.0, 2026.5, 2027.25, 2027.8, 2028.5, 2029.0, 2029.5, 2029.99];

const inputs = [];
let i = 0;
for (const lat of latitudes) {
  for (const lon of longitudes) {
    // Step through altitudes and dates at different strides so that every
    // latitude band sees a spread of both.
    inputs.push([lat, lon, altitudesKm[i % altitudesKm.length], years[(7 * i) % years.length]]);
    i += 1;
  }
}

// Fixed-seed linear congruential generator (Numerical Recipes constants):
// the same scatter on every run and every Node version.
let state = 20250101;
const uniform = () => {
  state = (Math.imul(state, 1664525) + 1013904223) >>> 0;
  return state / 4294967296;
};
for (let k = 0; k < 60; k += 1) {
  const lat = -90 + 180 * uniform();
  const lon = -180 + 360 * uniform();
  const alt = 10 * uniform();
  const year = 2025 + 4.99 * uniform();
  inputs.push([lat, lon, alt, year]);
}

const points = inputs.map(([lat, lon, altKm, year]) => {
  const f = magneticField(lat, lon, altKm, year);
  return {
    lat, lon, alt_km: altKm, year,
    declination: f.declination, inclination: f.inclination,
    x: f.x, y: f.y, z: f.z, h: f.h, f: f.f
  };
});

process.stdout.write(JSON.stringify({ magvar_version: version, points }) + '\n');
