#!/usr/bin/env bash
# The discovery-server profile (deploy/profiles/discovery_client.xml): a Fast
# DDS discovery server (fast-discovery-server, Debian package fastdds-tools),
# the gateway (deploy/gateway.yaml), three simulated users and a reader of
# heading/fused, every participant a client of the server. Asserts that valid
# fused headings arrive and that the host lost nothing.
# Usage: discovery_server_test.sh EARMAG_BINARY SOURCE_DIR DOMAIN_ID
set -euo pipefail
bin="$1"; src="$2"; domain="$3"
work="$(mktemp -d "${TMPDIR:-/tmp}/earmag-ds-XXXXXX")"
server=""; host=""; sim=""
cleanup() {
  for p in $sim $host $server; do kill "$p" 2> /dev/null || true; done
  wait 2> /dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# Below the RTPS ports of every domain (7400 + 250 * domain ...): one per test domain.
port=$(( 7399 - domain ))
sed "s|<port>11811</port>|<port>$port</port>|" "$src/deploy/profiles/discovery_client.xml" > "$work/client.xml"
grep -q "<port>$port</port>" "$work/client.xml" || fail "the profile names no server port to replace"
sed "s|profile_file: profiles/udp_loopback.xml|profile_file: $work/client.xml|" "$src/deploy/gateway.yaml" > "$work/gateway.yaml"

fast-discovery-server -i 0 -l 127.0.0.1 -p "$port" > "$work/server.log" 2>&1 &
server=$!
sleep 1
kill -0 "$server" 2> /dev/null || fail "the discovery server did not start: $(cat "$work/server.log")"
"$bin" --log-level warn run --config "$work/gateway.yaml" --domain "$domain" > "$work/host.log" 2>&1 &
host=$!
"$bin" sim --live --users 3 --scenario large-angles --duration 120 --rate 10 --domain "$domain" \
  --profile "$work/client.xml" --wait-for 1 -q > "$work/sim.log" 2>&1 &
sim=$!
# One line per FusedHeadingBatch (about 4 fused headings each).
"$bin" echo heading/fused --domain "$domain" --profile "$work/client.xml" -n 1500 --timeout 60 \
  > "$work/fused.jsonl" 2> "$work/echo.log" || fail "fewer than 1500 fused batches through the server: $(tail -2 "$work/echo.log")"
wait "$sim" || fail "the simulator failed: $(tail -3 "$work/sim.log")"
sim=""
valid=$(grep -c '"valid":true' "$work/fused.jsonl" || true)
[ "$valid" -gt 0 ] || fail "no valid fused heading among $(wc -l < "$work/fused.jsonl")"
kill -TERM "$host"; wait "$host" || fail "the host did not stop cleanly: $(tail -5 "$work/host.log")"
host=""
grep -q "data was lost" "$work/host.log" && fail "the host lost data: $(grep -A8 'data was lost' "$work/host.log")"
echo "discovery_server_test: server on 127.0.0.1:$port; $(wc -l < "$work/fused.jsonl") fused batches read, $valid with a valid heading; the host lost nothing"
