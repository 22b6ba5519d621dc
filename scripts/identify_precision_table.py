#!/usr/bin/env python3
"""Verdict table of scripts/validate-identify-precision.sh (issue #4, section 5).

    scripts/identify_precision_table.py OUT_DIR

Reads OUT_DIR/truth-parameters.json, OUT_DIR/wall_s.txt and OUT_DIR/{auto,ceres,nlopt}/qa.json
(whichever runs exist) and prints one Markdown table per run. Exit status 1 if any
criterion fails.

Criteria
- Gauss-Markov parameters: tau within 25 %, sigma within 15 % of truth (always).
- Scale factors (30 ppm) and misalignments (10 arcsec), "where the trajectories excite
  them". A parameter counts as excited when its posterior sigma is at most half its
  tolerance, so that an efficient estimator lands within the tolerance with 95 %
  probability: it must then be within the tolerance. An updated parameter with a larger
  sigma (weakly excited: updated because the data at least halve its prior sigma)
  must be consistent with truth within 3 sigma, the
  honesty criterion. Held parameters are listed with the reason.
- Misalignments are compared in sinsid's body-frame convention: a common rotation of
  both triads is not determined by any drive (the alignment absorbs it), so the body
  frame is fixed by the accelerometer triad (accel x_y, x_z, y_z = 0, not identified;
  docs/identification.md section 1). The truth is rotated into that frame to first
  order: K' = K (I + [theta x]) with theta = (K_a(y,z), -K_a(x,z), K_a(x,y)).
"""
import json
import os
import sys


def tolerance(name, t):
    if name.endswith("_tau_s"):
        return 0.25 * t, "25 %"
    if "sigma" in name:
        return 0.15 * t, "15 %"
    if "scale_factor" in name:
        return 30.0, "30 ppm"
    return 10.0, "10 arcsec"


def determined_truth(qa, truth):
    """truth in the accelerometer body-frame convention (misalignments; others unchanged)."""
    a = lambda k: truth.get(f"accel.{k}_arcsec", 0.0)
    th = [a("y.misalignment_z"), -a("x.misalignment_z"), a("x.misalignment_y")]
    W = {("x", "y"): -th[2], ("x", "z"): th[1], ("y", "x"): th[2], ("y", "z"): -th[0], ("z", "x"): -th[1],
         ("z", "y"): th[0]}
    out = []
    for p in qa["parameters"]:
        n = p["name"]
        t = truth[n]
        parts = n.split(".")
        if "misalignment" in n:
            t += W[(parts[1], parts[2].split("_")[1])]
        out.append(t)
    return out


def main(out):
    truth = json.load(open(os.path.join(out, "truth-parameters.json")))
    wall_path = os.path.join(out, "wall_s.txt")
    wall = dict(l.split() for l in open(wall_path)) if os.path.exists(wall_path) else {}
    fails = 0
    for run in ("auto", "ceres", "nlopt"):
        path = os.path.join(out, run, "qa.json")
        if not os.path.exists(path):
            continue
        qa = json.load(open(path))
        st = ", ".join(f"{s['stage']} {s['solver']}:{s['algorithm']} {s['iterations']} it {s['evaluations']} ev "
                       f"({s['termination']})" for s in qa["solver"]["stages"])
        print(f"\n### {run}: {wall.get(run, '?')} s, {qa['solver']['evaluations']} replays, rank "
              f"{qa['posterior']['rank']} of {qa['posterior']['parameters']}; {st}")
        print("| parameter | truth | determined part of truth | estimate +- sigma | error | error/sigma | tolerance "
              "| updated | verdict |")
        print("|---|---|---|---|---|---|---|---|---|")
        t_det = determined_truth(qa, truth)
        for p, td in zip(qa["parameters"], t_det):
            name, t, s = p["name"], truth[p["name"]], p["sigma"]
            tl, tls = tolerance(name, t)
            e = p["estimate"] - td
            deterministic = "scale_factor" in name or "misalignment" in name
            if not p["updated"]:
                verdict = "held (" + ("rank deficient" if s is None else f"sigma {s:.3g} > hold") + ")"
            elif not deterministic or s <= 0.5 * tl:
                ok = abs(e) <= tl
                verdict = ("within" if ok else "**outside**") + ("" if not deterministic else " (excited)")
                fails += 0 if ok else 1
            else:
                ok = abs(e) <= 3.0 * s
                verdict = ("consistent" if ok else "**inconsistent**") + " (weakly excited: sigma > tolerance/2)"
                fails += 0 if ok else 1
            ss = "inf" if s is None else f"{s:.3g}"
            z = "" if s is None else f"{e / s:+.2f}"
            tds = f"{td:.4g}" if abs(td - t) > 1e-9 * max(1.0, abs(t)) else "="
            print(f"| {name} | {t:g} | {tds} | {p['estimate']:.4g} +- {ss} | {e:+.3g} | {z} | {tls} | "
                  f"{'yes' if p['updated'] else 'no'} | {verdict} |")
        for b, a in zip(qa["metrics"]["before"], qa["metrics"]["after"]):
            print(f"  {os.path.basename(b['drive'])}: truth outage dS RMS {b['truth_outage_ds_rms_m']:.2f} -> "
                  f"{a['truth_outage_ds_rms_m']:.2f} m, normalized innovation RMS "
                  f"{b['normalized_innovation_rms']:.3f} -> {a['normalized_innovation_rms']:.3f}")
    print(f"\ncriteria failed: {fails}")
    return 1 if fails else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1]))
