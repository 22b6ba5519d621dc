#!/usr/bin/env bash
# The main job on the shipped demo drive: set up (dependencies, build), make the
# demo drive from datasets/demo/scenario.json (deterministic, hash-checked),
# then replay it the way the paper's tuning experiment does, with the correct
# and with the mis-tuned Gauss-Markov model, 180 s GNSS outages every 400 s.
# Outputs go to results/demo/ (this script's own folder; it is replaced on
# every run).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh release
sinsid=build/release/tools/sinsid
bash scripts/demo-drive.sh "$sinsid"

out=results/demo
mkdir -p "$out"
"$sinsid" info datasets/cache/demo.sdrv --json > "$out/drive-info.json"
for tuning in correct mistuned; do
  cfg=datasets/demo/replay-config.json
  [ "$tuning" = mistuned ] && cfg=datasets/demo/replay-config-mistuned.json
  "$sinsid" replay datasets/cache/demo.sdrv --config "$cfg" --truth datasets/cache/demo.truth \
    --outage-every 400:180 -o "$out/replay-$tuning" --force
done
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
print("\nDemo drive: paper's tuning experiment (outage dS = circular error at outage end, vs truth)")
for t in ("correct", "mistuned"):
    s = json.load(open(f"{out}/replay-{t}/summary.json"))
    m = s["metrics"]
    print(f"  {t:9s} tau_g/tau_a = {'720/960' if t == 'correct' else '3000/120'} s: "
          f"dS rms {m['truth_outage_ds_rms_m']:.1f} m, max {m['truth_outage_ds_max_m']:.1f} m, "
          f"aided horizontal rms {m['truth_horizontal_rms_m']:.2f} m, "
          f"rejected {s['filter']['updates_rejected']}, gate recoveries {s['filter']['gate_recoveries']}")
a = json.load(open(f"{out}/replay-correct/summary.json"))["alignment"]
print(f"  alignment errors vs truth: heading {a['truth_heading_error_arcmin']:.2f} arcmin, "
      f"pitch {a['truth_pitch_error_arcsec']:.1f} arcsec, roll {a['truth_roll_error_arcsec']:.1f} arcsec")
print(f"results in {out}/")
PY
