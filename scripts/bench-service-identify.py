#!/usr/bin/env python3
"""An identify job through the service against the same CLI run (issue 14:
at most 1.05x). Pairs run interleaved (CLI, job, CLI, job, ...) so that a
change of machine load hits both sides; the figure is the median of the
per-pair ratios. The job's time is submission to finished (queue, worker
start, drive hashing, artifact storage and the final transaction included).

usage: bench-service-identify.py SINSID DRIVE CONFIG WORK [--pairs N] [--options JSON]
"""
import argparse, json, os, shutil, signal, statistics, subprocess, sys, time
import requests

ap = argparse.ArgumentParser()
ap.add_argument("sinsid"); ap.add_argument("drive"); ap.add_argument("config"); ap.add_argument("work")
ap.add_argument("--pairs", type=int, default=5)
ap.add_argument("--options", default='{"params": "gm", "max-evals": 60, "max-rounds": 1}')
a = ap.parse_args()
opts = json.loads(a.options)
shutil.rmtree(a.work, ignore_errors=True); os.makedirs(a.work)
data = os.path.join(a.work, "data")
tok = subprocess.run([a.sinsid, "serve", "token", "create", "--data", data, "--role", "admin", "--name", "bench"],
                     check=True, capture_output=True, text=True).stdout.strip()
srv = subprocess.Popen([a.sinsid, "serve", "--data", data, "--listen", "127.0.0.1:0", "--workers", "1"],
                       stderr=open(os.path.join(a.work, "serve.log"), "w"))
try:
    for _ in range(200):
        if os.path.exists(os.path.join(data, "serve.json")): break
        time.sleep(0.05)
    url = json.load(open(os.path.join(data, "serve.json")))["url"] + "/v1"
    s = requests.Session(); s.headers["Authorization"] = "Bearer " + tok
    cfg = json.load(open(a.config))
    s.post(url + "/units", json={"serial": "B1", "model": "bench", "factory_calibration": cfg}).raise_for_status()
    with open(a.drive, "rb") as f:
        d = s.post(url + "/drives?serial=B1&kind=car", data=f).json()["id"]
    flags = []
    for k, v in opts.items():
        flags += ["--" + k] + ([] if v is True else [str(v)])
    cli, job, ratio = [], [], []
    for i in range(a.pairs):
        t0 = time.monotonic()
        subprocess.run([a.sinsid, "identify", a.drive, "--config", a.config, "-q", "-o",
                        os.path.join(a.work, f"cli{i}")] + flags, check=True, stderr=subprocess.DEVNULL)
        c = time.monotonic() - t0
        t0 = time.monotonic()
        j = s.post(url + "/jobs", json={"kind": "identify", "unit": "B1", "drives": [d], "options": opts}).json()
        while True:
            j = s.get(url + f"/jobs/{j['id']}").json()
            if j["state"] in ("succeeded", "failed", "cancelled"): break
            time.sleep(0.1)
        w = time.monotonic() - t0
        assert j["state"] == "succeeded", j
        cli.append(c); job.append(w); ratio.append(w / c)
        print(f"pair {i}: cli {c:.3f} s, job {w:.3f} s, ratio {w / c:.3f}", flush=True)
    out = {"pairs": a.pairs, "options": opts, "cli_median_s": statistics.median(cli),
           "job_median_s": statistics.median(job), "ratio_median": statistics.median(ratio),
           "ratio_max": max(ratio), "load_avg_1min": os.getloadavg()[0]}
    print(json.dumps(out, indent=1))
    json.dump(out, open(os.path.join(a.work, "bench-service-identify.json"), "w"), indent=1)
finally:
    srv.send_signal(signal.SIGTERM); srv.wait(timeout=30)
