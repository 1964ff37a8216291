#!/usr/bin/env bash
# The cloud-restart scenario from the shell (docs/reliability.md, "A starved host"): three roles
# on loopback, realtime pacing, 40 000 steps; the cloud is kill -9'ed after KILL_AT seconds and
# restarted from its checkpoint 2.5 s later. Prints the edge's shielded steps and damage events
# and the plant's missed deadlines, longest run of them and bursts.
#   bash scripts/kill_cloud.sh [default|rt] [OUT_DIR]      (rt: the control loop pinned under
#   SCHED_FIFO, as `crl2rt demo --rt`; needs root or CAP_SYS_NICE)
set -euo pipefail
cd "$(dirname "$0")/.."
LAYOUT=${1:-default}
D=${2:-runs/kill-cloud-$LAYOUT}
KILL_AT=${KILL_AT:-2}
mkdir -p "$D"
source .venv/bin/activate
case $LAYOUT in
  default) P=(); E=(); CL=() ;;
  rt) P=(--cpus 1 --rt-priority 50); E=(--cpus 1 --rt-priority 60); CL=(--cpus 0) ;;
  *) echo "layout must be default or rt, got '$LAYOUT'" >&2; exit 2 ;;
esac
ports=$(python -c "from crl2rt.ops.demo import free_ports; print(*free_ports(3))")
read -r PP EP CP <<< "$ports"
COMMON=(--set runner.publish_every=5)
CLOUD=(crl2rt-cloud "${CL[@]}" --bind 127.0.0.1:$CP --edge 127.0.0.1:$EP "${COMMON[@]}"
       --checkpoint "$D/learner.pt" --checkpoint-every-s 0.5)
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
"${CLOUD[@]}" --report "$D/cloud1.json" > "$D/cloud1.log" 2>&1 &
CLOUD_PID=$!
sleep 8
crl2rt-edge "${E[@]}" --bind 127.0.0.1:$EP --plant 127.0.0.1:$PP --cloud 127.0.0.1:$CP "${COMMON[@]}" \
    --pacing realtime --report "$D/edge.json" --log "$D/edge.npz" > "$D/edge.log" 2>&1 &
sleep 4
crl2rt-plant "${P[@]}" --bind 127.0.0.1:$PP --edge 127.0.0.1:$EP --pacing realtime --steps 40000 \
    "${COMMON[@]}" --report "$D/plant.json" > "$D/plant.log" 2>&1 &
PLANT_PID=$!
sleep "$KILL_AT"
kill -9 $CLOUD_PID
sleep 2.5
"${CLOUD[@]}" --resume "$D/learner.pt" --report "$D/cloud2.json" > "$D/cloud2.log" 2>&1 &
wait $PLANT_PID
sleep 3
python - "$D" <<'PY'
import json, sys
d = sys.argv[1]
e, p = json.load(open(f"{d}/edge.json")), json.load(open(f"{d}/plant.json"))
c = e["edge"]["counters"]
print(f"{d}: shielded {c['shielded']}, damage {c['damage']}, plant resets {p['resets']}; "
      f"missed deadlines {p['missed_deadlines']}, longest run {p['longest_miss_run']}, "
      f"runs of 5+ at {[(b['step'], b['steps']) for b in p['miss_bursts']]}")
PY
