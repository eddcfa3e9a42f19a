#!/usr/bin/env bash
# Contract test: schemathesis against api/openapi.yaml and a live `claydem serve` (a release
# build on a loopback port, a temporary database, a token), bounded in time; fails on any
# failure it finds. The server computes one job at a time on one thread with small limits, and
# the real DEM jobs schemathesis submits are kept short (.ci/schemathesis_hooks.py, which also
# gives schemathesis the server's limits), so they cannot swamp the machine and the queue
# drains during the run; it still answers 503 when full, and the server is killed at the end.
#
#   .ci/schemathesis.sh                      # SCHEMATHESIS_SEED, SCHEMATHESIS_EXAMPLES override
set -euo pipefail
cd "$(dirname "$0")/.."

version=4.32.5
venv=${SCHEMATHESIS_VENV:-target/schemathesis-venv}
if ! "$venv/bin/schemathesis" --version 2>/dev/null | grep -q "$version"; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet "schemathesis==$version"
fi
cargo build --release --bin claydem

work=$(mktemp -d)
server=
cleanup() {
  if [ -n "$server" ]; then kill "$server" 2>/dev/null || true; wait "$server" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

token=$(od -An -N16 -tx1 /dev/urandom | tr -d ' \n')
# The server's limits; .ci/schemathesis_hooks.py reads the same variables to add them to the
# schema schemathesis tests against. 13 stages is the default loading programme, which a
# prediction always runs: with fewer, every prediction would be refused; likewise 50 000 steps
# per stage, the spec's default budget a prediction runs with (the DEM jobs themselves are
# capped far lower by the hooks).
export CLAYDEM_MAX_PARTICLES=20 CLAYDEM_MAX_STAGES=13 CLAYDEM_MAX_STEPS_PER_STAGE=50000
export CLAYDEM_QUEUE_CAPACITY=8
CLAYDEM_TOKEN=$token RUST_LOG=warn target/release/claydem serve --addr 127.0.0.1:0 \
  --db "$work/claydem.db" --workers 1 --job-threads 1 --queue-capacity "$CLAYDEM_QUEUE_CAPACITY" \
  --max-particles "$CLAYDEM_MAX_PARTICLES" --max-stages "$CLAYDEM_MAX_STAGES" \
  --max-steps-per-stage "$CLAYDEM_MAX_STEPS_PER_STAGE" 2>"$work/server.log" &
server=$!
url=
for _ in $(seq 100); do
  url=$(sed -n 's/^claydem listening on //p' "$work/server.log")
  [ -n "$url" ] && break
  kill -0 "$server" 2>/dev/null || { cat "$work/server.log"; exit 1; }
  sleep 0.1
done
[ -n "$url" ] || { echo "the server did not start" >&2; cat "$work/server.log"; exit 1; }
echo "schemathesis $version against $url"
# The hooks queue a job of their own to cancel (.ci/schemathesis_hooks.py).
export CLAYDEM_URL=$url CLAYDEM_TOKEN=$token

status=0
timeout 170 "$venv/bin/schemathesis" --config-file .ci/schemathesis.toml run api/openapi.yaml \
  --url "$url" --header "Authorization: Bearer $token" --workers 1 \
  --max-examples "${SCHEMATHESIS_EXAMPLES:-25}" --seed "${SCHEMATHESIS_SEED:-1}" \
  --no-color --output-truncate false || status=$?
if [ "$status" -ne 0 ]; then
  [ "$status" -eq 124 ] && echo "schemathesis did not finish within 170 s" >&2
  echo "--- server log ---" >&2
  tail -n 50 "$work/server.log" >&2
fi
kill -0 "$server" 2>/dev/null || { echo "the server died during the run" >&2; status=1; }
exit "$status"
