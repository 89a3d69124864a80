#!/usr/bin/env bash
# The figure of docs/interference.md, in the style of the paper's Fig. 2: one bud across three
# streaming sessions of the `interference` preset, through deploy/gateway.yaml in lockstep with and
# without interference_fit. Top: the field the heading stage would use without a model (raw minus
# the committed calibration's offsets, |.| minus its quiet median), which steps by ~10 uT while
# audio plays. Bottom: the published heading's |error| against the truth, valid samples only, with
# and without the model (without it the bud is INVALID while streaming: no points).
# Usage: scripts/interference-figure.sh [SEED] [OUT.svg]      (default 7, docs/interference-figure.svg)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${EARMAG_BUILD_DIR:-$root/build}/bin/earmag"
seed="${1:-7}"; out="${2:-$root/docs/interference-figure.svg}"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
sed "s#profiles/udp_loopback.xml#$root/deploy/profiles/udp_loopback.xml#" "$root/deploy/gateway.yaml" > "$work/with.yaml"
grep -v "plugin: interference_fit" "$work/with.yaml" > "$work/without.yaml"
"$bin" sim --scenario interference --duration 330 --seed "$seed" --out "$work/in.mcap" -q > /dev/null
for c in with without; do
  "$bin" --log-level error replay "$work/in.mcap" --lockstep --config "$work/$c.yaml" --out "$work/$c.mcap" -q > /dev/null
done
"$bin" echo truth --from "$work/in.mcap" > "$work/truth.jsonl"
"$bin" echo raw/mag --from "$work/in.mcap" > "$work/mag.jsonl"
for c in with without; do
  "$bin" echo heading --from "$work/$c.mcap" > "$work/$c-heading.jsonl"
  "$bin" echo calibration --from "$work/$c.mcap" > "$work/$c-cal.jsonl"
done
python3 - "$work" "$out" <<'PY'
import bisect, json, math, statistics, sys
work, out = sys.argv[1], sys.argv[2]
dev, t_from, t_to = "u0/left", 190.0, 330.0
def lines(name):
    rows = [json.loads(l) for l in open(f"{work}/{name}")]
    # heading carries one HeadingBatch per packet (IDL 4): its headings, in order.
    return [h for r in rows for h in r["headings"]] if rows and "headings" in rows[0] else rows
truth = sorted((int(m["sample_time_ns"]), m["heading_deg"]) for m in lines("truth.jsonl") if m["entity_id"] == dev)
t0 = truth[0][0]
tt = [t for t, _ in truth]
cal = [m for m in lines("with-cal.jsonl") if m["device_id"] == dev and m["state"] == "CALIBRATION_COMMITTED"]
off = (cal[-1]["offset_x_ut"], cal[-1]["offset_y_ut"], cal[-1]["offset_z_ut"])
field, sessions, last = [], [], None
for m in lines("mag.jsonl"):
    if m["device_id"] != dev:
        continue
    for s in m["samples"]:
        t = (int(s["sample_time_ns"]) - t0) / 1e9
        if m["audio_active"] != last:
            sessions.append((t, m["audio_active"]))
            last = m["audio_active"]
        if t_from <= t <= t_to:
            field.append((t, math.dist((s["x_ut"], s["y_ut"], s["z_ut"]), off), m["audio_active"]))
quiet = statistics.median(b for _, b, a in field if not a)
def errors(name):
    pts = []
    for m in lines(name):
        if m["device_id"] != dev or not m["valid"]:
            continue
        t = int(m["sample_time_ns"])
        i = bisect.bisect_left(tt, t)
        if i >= len(tt) or not (t_from <= (t - t0) / 1e9 <= t_to):
            continue
        pts.append(((t - t0) / 1e9, abs((m["heading_deg"] - truth[i][1] + 180) % 360 - 180)))
    return pts[::8]
W, H, L, R = 900, 520, 70, 20
def x(t): return L + (t - t_from) / (t_to - t_from) * (W - L - R)
def panel(y0, h, lo, hi, series, label):
    svg = [f'<text x="{L - 55}" y="{y0 + h / 2}" font-size="12" transform="rotate(-90 {L - 55} {y0 + h / 2})">{label}</text>',
           f'<rect x="{L}" y="{y0}" width="{W - L - R}" height="{h}" fill="none" stroke="#888"/>']
    for v in (lo, (lo + hi) / 2, hi):
        yy = y0 + h - (v - lo) / (hi - lo) * h
        svg.append(f'<text x="{L - 8}" y="{yy + 4}" font-size="11" text-anchor="end">{v:g}</text>')
    for pts, colour, width in series:
        runs, run = [], []
        for p in pts:  # a gap of more than a second (invalid headings) breaks the line
            if run and p[0] - run[-1][0] > 1.0:
                runs.append(run)
                run = []
            run.append(p)
        runs.append(run)
        for r in runs:
            d = " ".join(f"{x(t):.1f},{y0 + h - (min(max(v, lo), hi) - lo) / (hi - lo) * h:.1f}" for t, v in r)
            svg.append(f'<polyline points="{d}" fill="none" stroke="{colour}" stroke-width="{width}"/>')
    return svg
svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif">',
       '<rect width="100%" height="100%" fill="white"/>']
on = None
for t, a in sessions + [(t_to, False)]:
    if a and on is None: on = t
    if not a and on is not None:
        a0, a1 = max(on, t_from), min(t, t_to)
        if a1 > a0:
            svg.append(f'<rect x="{x(a0):.1f}" y="30" width="{x(a1) - x(a0):.1f}" height="{H - 70}" fill="#fde8c8"/>')
        on = None
svg.append(f'<text x="{L}" y="20" font-size="14">{dev}, interference preset: audio on (shaded); the field without a model, and the heading error</text>')
dev_b = [(t, b - quiet) for t, b, _ in field][::4]
span = math.ceil(max(abs(v) for _, v in dev_b))
svg += panel(40, 190, -span, span, [(dev_b, "#555", 1)], "|B| change (µT)")
svg += panel(270, 190, 0, 10, [(errors("without-heading.jsonl"), "#c33", 1.2), (errors("with-heading.jsonl"), "#26a", 1.2)],
             "|error| (deg)")
svg.append(f'<text x="{L + 10}" y="{H - 45}" font-size="12" fill="#26a">with interference_fit (valid samples)</text>')
svg.append(f'<text x="{L + 300}" y="{H - 45}" font-size="12" fill="#c33">without it (INVALID while streaming: no points)</text>')
for t in range(int(t_from), int(t_to) + 1, 20):
    svg.append(f'<text x="{x(t):.1f}" y="{H - 15}" font-size="11" text-anchor="middle">{t} s</text>')
svg.append("</svg>")
open(out, "w").write("\n".join(svg) + "\n")
print(f"wrote {out}")
PY
