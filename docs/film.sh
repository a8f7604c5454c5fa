#!/usr/bin/env bash
# Films docs/studio-*.png from the real window under Xvfb: the studio runs its
# autopilot on the simulated subject B and a screenshot is taken as each step's
# file appears in the session folder. Needs Xvfb, xwd and ImageMagick's convert
# (apt-get install xvfb x11-apps imagemagick).
set -euo pipefail
cd "$(dirname "$0")/.."
# FILM=igtl films only docs/studio-igtl.png; BIN=path uses a binary already built.
# The 3D view is drawn by wgpu: under Xvfb, Mesa's llvmpipe (software) renders it.
if [ -z "${BIN:-}" ]; then
    cargo build --release -p phalanx-studio
    BIN=target/release/phalanx-studio
fi
OUT=$(mktemp -d)/session
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
Xvfb :99 -screen 0 1400x860x24 >/dev/null 2>&1 &
XVFB=$!
trap 'kill $XVFB 2>/dev/null || true' EXIT
sleep 1
shot() { DISPLAY=:99 xwd -root -silent | convert xwd:- "docs/studio-$1.png"; echo "docs/studio-$1.png"; }
waitfor() { for _ in $(seq 1 600); do [ -e "$1" ] && return 0; sleep 0.2; done; echo "timed out: $1" >&2; return 1; }

# The trial step streaming over OpenIGTLink (--igtl 18945, not the default
# 18944, so that the port field is seen to show the port in use) to one client
# that reads and discards.
igtl() {
    DISPLAY=:99 $BIN --autopilot --subject B --seed 7 --igtl 18945 --out "$OUT-igtl" >/dev/null 2>&1 &
    local pid=$!
    sleep 3
    python3 -c '
import socket, time
s = socket.create_connection(("127.0.0.1", 18945))
end = time.time() + 600
while time.time() < end and s.recv(65536):
    pass
' &
    local client=$!
    waitfor "$OUT-igtl/model.json"
    for _ in $(seq 1 300); do ls "$OUT-igtl"/trials/*.partial >/dev/null 2>&1 && break; sleep 0.2; done
    sleep 3; shot igtl
    kill $pid $client 2>/dev/null || true
}
if [ "${FILM:-all}" = igtl ]; then igtl; exit 0; fi

# The whole hand (--digits): its setup with the digit choice and the station
# plan; then thumb, index and middle under the autopilot at 4x real time (one
# pass on the simulated 16-station unit): the thumb's pass, the hand model's
# report per digit, a six-receiver trial with the shaded hand.
hand() {
    DISPLAY=:99 timeout 12 $BIN --digits all --subject H --out "$OUT-hand-setup" >/dev/null 2>&1 &
    local setup=$!
    sleep 9; shot hand-setup; wait $setup || true
    DISPLAY=:99 $BIN --autopilot --digits thumb,index,middle --speed 4 --subject H --seed 5 --out "$OUT-hand" >/dev/null 2>&1 &
    local pid=$!
    waitfor "$OUT-hand/thumb/grasp.csv.partial"; sleep 3; shot hand-thumb
    waitfor "$OUT-hand/model.json"; sleep 1; shot hand-report
    waitfor "$OUT-hand/trials/six_receiver.csv"; sleep 1; shot hand-trial
    kill $pid 2>/dev/null || true
    wait $pid 2>/dev/null || true
}
if [ "${FILM:-all}" = hand ]; then hand; exit 0; fi

# The setup step, as a user first sees it: no --out, so the session folder is
# the default one under the (here, a fresh) home's per-user data folder.
SETUP_HOME=$(mktemp -d)
DISPLAY=:99 HOME="$SETUP_HOME" XDG_DATA_HOME= timeout 12 $BIN --subject A >/dev/null 2>&1 &
SETUP=$!
sleep 9; shot setup; wait $SETUP || true

DISPLAY=:99 $BIN --autopilot --subject B --seed 7 --out "$OUT" >/dev/null 2>&1 &
PID=$!
waitfor "$OUT/stylus_pivot.csv.partial"; sleep 3; shot pivot
waitfor "$OUT/landmarks.csv.partial"; sleep 4; shot landmarks
waitfor "$OUT/grasp.csv.partial"; sleep 9; shot grasp
waitfor "$OUT/model.json"
for _ in $(seq 1 300); do ls "$OUT"/trials/*.partial >/dev/null 2>&1 && break; sleep 0.2; done
sleep 3; shot trial
kill $PID
wait $PID 2>/dev/null || true

# A trial with the joint centres and axes shown (--joints, the view's checkbox).
DISPLAY=:99 $BIN --autopilot --joints --subject B --seed 7 --out "$OUT-joints" >/dev/null 2>&1 &
PID=$!
waitfor "$OUT-joints/model.json"
for _ in $(seq 1 300); do ls "$OUT-joints"/trials/*.partial >/dev/null 2>&1 && break; sleep 0.2; done
sleep 4; shot joints
kill $PID
wait $PID 2>/dev/null || true
igtl
hand
