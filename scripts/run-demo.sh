#!/usr/bin/env bash
# The main job on the shipped demo drive: set up (dependencies, build), make the
# demo drive from datasets/demo/scenario.json (deterministic, hash-checked),
# then the paper's tuning experiment: replays with the correct and with the
# mis-tuned Gauss-Markov model (180 s GNSS outages every 400 s), identification
# of the Gauss-Markov model from the mis-tuned start (sinsid identify), a
# replay with the identified calibration; every run writes its HTML report (--report).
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
    --outage-every 400:180 -o "$out/replay-$tuning" --force --report
done
# Identification from the mis-tuned model: the four shared GM parameters by
# the innovation likelihood (NLopt), posterior from the Fisher information.
"$sinsid" identify datasets/cache/demo.sdrv --config datasets/demo/replay-config-mistuned.json \
  --truth datasets/cache/demo.truth --params gm --max-evals 60 --max-rounds 1 -q -o "$out/identify" --force --report
"$sinsid" replay datasets/cache/demo.sdrv --config "$out/identify/calibration.json" --truth datasets/cache/demo.truth \
  --outage-every 400:180 -o "$out/replay-identified" --force --report
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
print("\nDemo drive: paper's tuning experiment (outage dS = circular error at outage end, vs truth)")
q = json.load(open(f"{out}/identify/qa.json"))
taus = {p["name"]: p for p in q["parameters"]}
g, a = taus["gyro.all.drift_tau_s"], taus["accel.all.bias_tau_s"]
label = {"correct": "720/960", "mistuned": "3000/120",
         "identified": f"{g['value']:.0f}/{a['value']:.0f}"}
for t in ("correct", "mistuned", "identified"):
    s = json.load(open(f"{out}/replay-{t}/summary.json"))
    m = s["metrics"]
    print(f"  {t:10s} tau_g/tau_a = {label[t]:>9s} s: "
          f"dS rms {m['truth_outage_ds_rms_m']:.1f} m, max {m['truth_outage_ds_max_m']:.1f} m, "
          f"aided horizontal rms {m['truth_horizontal_rms_m']:.2f} m, "
          f"rejected {s['filter']['updates_rejected']}, gate recoveries {s['filter']['gate_recoveries']}")
a = json.load(open(f"{out}/replay-correct/summary.json"))["alignment"]
print(f"  alignment ({a['method']}) errors vs truth, with the alignment's own 1-sigma: "
      f"heading {a['truth_heading_error_arcmin']:.2f} +- {a['heading_sigma_deg'] * 60:.1f} arcmin, "
      f"pitch {a['truth_pitch_error_arcsec']:.1f} +- {a['pitch_sigma_deg'] * 3600:.1f} arcsec, "
      f"roll {a['truth_roll_error_arcsec']:.1f} +- {a['roll_sigma_deg'] * 3600:.1f} arcsec")
print("  identified (from the mis-tuned start; held = not observable on this drive, factory value kept):")
for p in q["parameters"]:
    sig = "inf" if p["sigma"] is None else f"{p['sigma']:.3g}"
    print(f"    {p['name']:32s} {p['factory']:9.3f} -> {p['estimate']:9.3f} +- {sig:>8s} {p['unit']:6s} "
          f"{'updated' if p['updated'] else 'held'}")
print(f"results in {out}/ (report.html in each run folder)")
PY
