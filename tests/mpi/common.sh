# Shared by the tests of this folder: two short simulated drives.
make_drives() {  # make_drives SINSID SRC WORK
  python3 - "$2/tests/replay/data/small-scenario.json" "$3" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
for i, seed in enumerate([5, 11]):
    s["seed"] = seed
    json.dump(s, open(f"{sys.argv[2]}/scenario{i}.json", "w"))
PY
  for i in 0 1; do "$1" simulate "$3/scenario$i.json" -o "$3/d$i.sdrv" --truth "$3/d$i.truth" 2>/dev/null; done
}
# same_outputs A B: calibration.json and trace.csv byte for byte, qa.json but its run block.
same_outputs() {
  cmp "$1/calibration.json" "$2/calibration.json"
  cmp "$1/trace.csv" "$2/trace.csv"
  python3 -c "import json,sys; a,b=(json.load(open(p)) for p in sys.argv[1:3]); a['run']=b['run']={}; sys.exit(a!=b)" \
    "$1/qa.json" "$2/qa.json" || { echo "qa.json differs: $1 $2"; return 1; }
}
