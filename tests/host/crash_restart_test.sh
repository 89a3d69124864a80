#!/usr/bin/env bash
# kill -9 of the gateway at five points of a live run, each followed by a
# restart (issue 15, item 8): the host (deploy/gateway.yaml, its fitters'
# state_dir in a scratch directory) fed over DDS by `earmag sim --live`
# (2 users, 300 s at 5x), with `earmag record` of calibration and
# calibration/reference beside it. Asserts, per device and kill:
#  - every reference accepted on the wire more than a second before the kill
#    is in the fitter's state file as the kill left it (none lost);
#  - a calibration in force before the kill is republished after the
#    restart (same offsets, never an older version, usable), or superseded by
#    a refit from at least the references it had;
#  - over the whole recording versions never go back, and a version seen
#    twice is the same calibration (a restart re-offering it).
# Usage: crash_restart_test.sh EARMAG_BINARY SOURCE_DIR DOMAIN_ID
set -euo pipefail
bin="$1"; src="$2"; domain="$3"
work="$(mktemp -d "${TMPDIR:-/tmp}/earmag-crash-XXXXXX")"
host=""; sim=""; rec=""
cleanup() {
  for p in $host $sim $rec; do kill -9 "$p" 2> /dev/null || true; done
  wait 2> /dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

sed -e "s|profile_file: profiles/|profile_file: $src/deploy/profiles/|" "$src/deploy/gateway.yaml" > "$work/gateway.yaml"
python3 - "$work/gateway.yaml" "$work/state" <<'PY'
import sys
path, state = sys.argv[1:]
text = open(path).read()
for stage in ("offset_fit", "interference_fit"):
    old = f"  - plugin: {stage}\n"
    assert old in text, stage
    text = text.replace(old, f"{old}    params: {{ state_dir: {state}/{stage} }}\n", 1)
open(path, "w").write(text)
PY

start_host() {
  "$bin" --log-level warn run --config "$work/gateway.yaml" --domain "$domain" >> "$work/host.log" 2>&1 &
  host=$!
}
now_ns() { date +%s%N; }

"$bin" record --out "$work/rec.mcap" --topics calibration,calibration/reference --domain "$domain" -q \
  > "$work/rec.log" 2>&1 &
rec=$!
start_host
sleep 2
"$bin" sim --live --users 2 --scenario large-angles --duration 300 --rate 5 --domain "$domain" -q \
  > "$work/sim.log" 2>&1 &
sim=$!
: > "$work/kills.txt"
t0=$(date +%s)
for at in 6 12 20 30 42; do
  while [ $(( $(date +%s) - t0 )) -lt "$at" ]; do sleep 0.2; done
  kill -0 "$sim" 2> /dev/null || fail "the simulator ended before the kill at ${at} s"
  kill -9 "$host"; wait "$host" 2> /dev/null || true
  echo "$(now_ns)" >> "$work/kills.txt"
  cp -r "$work/state" "$work/state.kill$(wc -l < "$work/kills.txt")" 2> /dev/null || mkdir -p "$work/state.kill$(wc -l < "$work/kills.txt")"
  start_host
done
wait "$sim" || fail "the simulator failed: $(tail -3 "$work/sim.log")"
sleep 2
kill -TERM "$host"; wait "$host" || fail "the host did not stop cleanly: $(tail -5 "$work/host.log")"
host=""
kill -INT "$rec"; wait "$rec" || fail "the recorder failed: $(tail -3 "$work/rec.log")"
rec=""
"$bin" echo calibration --from "$work/rec.mcap" --log-time > "$work/calibrations.jsonl"
"$bin" echo calibration/reference --from "$work/rec.mcap" > "$work/references.jsonl"
python3 - "$work" <<'PY'
import glob, json, os, sys
work = sys.argv[1]
kills = [int(l) for l in open(f"{work}/kills.txt")]
cals = [json.loads(l) for l in open(f"{work}/calibrations.jsonl")]
refs = [json.loads(l) for l in open(f"{work}/references.jsonl")]
cals.sort(key=lambda c: int(c["log_time_ns"]))  # when the recorder got it (a republished one keeps its receive time)
devices = sorted({c["device_id"] for c in cals})
problems = []
assert len(devices) == 4, f"calibrations for {devices}, wanted 4 buds"

def offsets(c): return (c["offset_x_ut"], c["offset_y_ut"], c["offset_z_ut"])

# Versions never go back; a repeated version is the same calibration.
for dev in devices:
    seen = {}
    last = 0
    for c in (c for c in cals if c["device_id"] == dev):
        v = c["version"]
        if v < last: problems.append(f"{dev}: version {v} after {last}")
        if v in seen and (offsets(seen[v]) != offsets(c) or seen[v]["state"] != c["state"]):
            problems.append(f"{dev}: version {v} published as two different calibrations")
        seen[v] = c; last = max(last, v)

def stored_refs(k, dev):
    name = dev.replace("/", "%2F") + ".json"
    path = f"{work}/state.kill{k}/offset_fit/{name}"
    if not os.path.exists(path): return None
    j = json.load(open(path))
    return {int(r["sample_time_ns"]) for r in j.get("extra", {}).get("references", [])}

checked_refs = checked_cals = 0
for k, kill in enumerate(kills, start=1):
    for dev in devices:
        accepted = {int(r["sample_time_ns"]) for r in refs if r["device_id"] == dev and r["accepted"]
                    and int(r["receive_time_ns"]) < kill - 1_000_000_000}
        stored = stored_refs(k, dev)
        if accepted and stored is None: problems.append(f"kill {k}: {dev} has {len(accepted)} accepted references and no state file")
        elif accepted:
            missing = accepted - stored
            if missing: problems.append(f"kill {k}: {dev}: {len(missing)} of {len(accepted)} accepted references not in its state file")
            checked_refs += len(accepted)
        before = [c for c in cals if c["device_id"] == dev and int(c["log_time_ns"]) < kill]
        after = [c for c in cals if c["device_id"] == dev and int(c["log_time_ns"]) > kill]
        if not before or not before[-1]["usable"]: continue
        if not after: problems.append(f"kill {k}: {dev}: nothing republished"); continue
        b, a = before[-1], after[0]
        # Republished: the same offsets (a committed one as the restored prior, or
        # the same sample re-offered), usable, never an older version. Or, when a
        # reference committed a refit before the recorder matched the new host
        # (keep-last-1 durability hands a late joiner the newest only), a newer
        # usable calibration fitted from at least the references held before.
        republished = offsets(a) == offsets(b) and a["version"] >= b["version"]
        refitted = a["version"] > b["version"] and a["reference_count"] >= b["reference_count"]
        if not a["usable"] or not (republished or refitted):
            problems.append(f"kill {k}: {dev}: v{b['version']} {b['state']} {offsets(b)} before, "
                            f"first after v{a['version']} {a['state']} usable={a['usable']} {offsets(a)}")
        if int(a["log_time_ns"]) - kill > 3_000_000_000:
            problems.append(f"kill {k}: {dev}: republished {(int(a['log_time_ns']) - kill) / 1e9:.1f} s after the kill")
        checked_cals += 1
for p in problems: print("FAIL:", p)
print(f"crash_restart: 5 kills, {len(devices)} buds, {checked_refs} accepted references and "
      f"{checked_cals} calibrations in force checked across kills, {len(cals)} calibrations recorded")
sys.exit(1 if problems or checked_cals < 10 else 0)
PY
