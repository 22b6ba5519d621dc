#!/usr/bin/env python3
"""Benchmark of `sinsid serve`: API latency and queue overhead.

usage: scripts/bench-service.py SINSID SRC_DIR WORK_DIR [--threads 32] [--seconds 10] [--workers 2]

Starts the server on WORK_DIR/bench-data (ephemeral port), registers a unit
and the small test drive, then runs N client threads (each its own
Session) for a fixed time, each alternating POST /v1/jobs (a cheap replay
job, unique idempotency key) and GET /v1/jobs/{id}. Reports latency p50/p99
of both, requests per second, and the queue overhead per job: worker start
(job.started_utc, ms precision) minus submission (job.created_utc), over the
jobs that have started when the clients stop (plus up to 30 s of drain).
Prints a table and writes WORK_DIR/bench-service.json.
"""
import argparse
import json
import os
import statistics
import sys
import threading
import time

import requests

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "service"))
import service_harness as H  # noqa: E402


def pct(xs, q):
    if not xs:
        return None
    xs = sorted(xs)
    k = (len(xs) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def ms(x):
    return None if x is None else round(1000.0 * x, 3)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sinsid")
    ap.add_argument("src")
    ap.add_argument("work")
    ap.add_argument("--threads", type=int, default=32)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    H.SINSID, H.SRC, H.WORK = (os.path.abspath(x) for x in (a.sinsid, a.src, a.work))
    os.makedirs(H.WORK, exist_ok=True)
    drive, _ = H.small_drive()
    srv = H.Server(H.fresh_dir(os.path.join(H.WORK, "bench-data")),
                   ["--workers", str(a.workers), "--queue-limit", "1000000"]).start()
    try:
        srv.make_tokens()
        s = srv.session("submitter")
        H.create_unit(s, "BENCH-1", {})
        did = H.upload_drive(s, drive, "BENCH-1").json()["id"]
        lat = {"submit": [], "get": []}
        ids = []
        errors = []
        conn_errors = []
        lock = threading.Lock()
        stop_at = [0.0]
        barrier = threading.Barrier(a.threads + 1)

        def client(t):
            ss = srv.session("submitter")
            mine_submit, mine_get, mine_ids = [], [], []
            n = 0
            barrier.wait()
            while time.monotonic() < stop_at[0]:
                body = {"kind": "replay", "unit": "BENCH-1", "drives": [did], "options": {},
                        "idempotency_key": "bench-%d-%d" % (t, n)}
                n += 1
                t0 = time.perf_counter()
                try:
                    r = ss.post("/v1/jobs", json=body)
                except requests.ConnectionError as e:
                    with lock:
                        conn_errors.append("POST %s" % str(e)[:100])
                    continue
                mine_submit.append(time.perf_counter() - t0)
                if r.status_code != 201:
                    with lock:
                        errors.append("POST %d %s" % (r.status_code, r.text[:200]))
                    continue
                jid = r.json()["id"]
                mine_ids.append(jid)
                t0 = time.perf_counter()
                try:
                    r = ss.get("/v1/jobs/%d" % jid)
                except requests.ConnectionError as e:
                    with lock:
                        conn_errors.append("GET %s" % str(e)[:100])
                    continue
                mine_get.append(time.perf_counter() - t0)
                if r.status_code != 200:
                    with lock:
                        errors.append("GET %d %s" % (r.status_code, r.text[:200]))
            with lock:
                lat["submit"] += mine_submit
                lat["get"] += mine_get
                ids.extend(mine_ids)

        threads = [threading.Thread(target=client, args=(t,)) for t in range(a.threads)]
        for th in threads:
            th.start()
        stop_at[0] = time.monotonic() + a.seconds
        t_start = time.monotonic()
        barrier.wait()
        for th in threads:
            th.join()
        wall = time.monotonic() - t_start
        n_req = len(lat["submit"]) + len(lat["get"])
        # Queue wait under load: started_utc - created_utc of the jobs that
        # started within 5 s after the clients stopped.
        rd = srv.session("reader")
        time.sleep(5)
        idset = set(ids)
        jobs = H.expect(rd.get("/v1/jobs", params={"unit": "BENCH-1"}), 200).json()["jobs"]
        overhead = sorted(H.parse_ts(j["started_utc"]) - H.parse_ts(j["created_utc"])
                          for j in jobs if j["id"] in idset and j.get("started_utc"))
        # Drain: cancel what is still queued, wait for the running ones.
        for j in H.expect(rd.get("/v1/jobs", params={"unit": "BENCH-1", "state": "queued"}), 200).json()["jobs"]:
            s.post("/v1/jobs/%d/cancel" % j["id"])
        deadline = time.monotonic() + 120
        while H.expect(rd.get("/v1/jobs", params={"state": "running"}), 200).json()["jobs"]:
            if time.monotonic() > deadline:
                break
            time.sleep(0.2)
        # Dispatch overhead on an idle queue: one job at a time.
        idle = []
        for _ in range(10):
            j = H.submit(s, {"kind": "replay", "unit": "BENCH-1", "drives": [did], "options": {}})
            j = H.wait_job(rd, j["id"], timeout=60)
            idle.append(H.parse_ts(j["started_utc"]) - H.parse_ts(j["created_utc"]))
        res = {
            "threads": a.threads, "seconds": round(wall, 3), "workers": a.workers,
            "requests": n_req, "requests_per_s": round(n_req / wall, 1), "errors": len(errors),
            "connection_errors": len(conn_errors),
            "submit": {"n": len(lat["submit"]), "p50_ms": ms(pct(lat["submit"], 0.5)), "p99_ms": ms(pct(lat["submit"], 0.99)),
                       "mean_ms": ms(statistics.mean(lat["submit"])) if lat["submit"] else None},
            "get_job": {"n": len(lat["get"]), "p50_ms": ms(pct(lat["get"], 0.5)), "p99_ms": ms(pct(lat["get"], 0.99)),
                        "mean_ms": ms(statistics.mean(lat["get"])) if lat["get"] else None},
            "queue_under_load": {"jobs": len(ids), "started": len(overhead), "p50_ms": ms(pct(overhead, 0.5)),
                                 "p99_ms": ms(pct(overhead, 0.99))},
            "queue_idle": {"jobs": len(idle), "p50_ms": ms(pct(idle, 0.5)), "max_ms": ms(max(idle) if idle else None)},
            "server_errors": len(srv.log.server_errors),
        }
        print("sinsid serve bench: %d threads, %.1f s, %d workers" % (a.threads, wall, a.workers))
        print("%-28s %8s %10s %10s" % ("", "n", "p50 ms", "p99 ms"))
        print("%-28s %8d %10s %10s" % ("POST /v1/jobs", res["submit"]["n"], res["submit"]["p50_ms"], res["submit"]["p99_ms"]))
        print("%-28s %8d %10s %10s" % ("GET /v1/jobs/{id}", res["get_job"]["n"], res["get_job"]["p50_ms"], res["get_job"]["p99_ms"]))
        print("%-28s %8d %10s %10s" % ("queue wait (under load)", len(overhead), res["queue_under_load"]["p50_ms"], res["queue_under_load"]["p99_ms"]))
        print("%-28s %8d %10s %10s" % ("queue overhead (idle)", len(idle), res["queue_idle"]["p50_ms"], res["queue_idle"]["max_ms"]))
        for e in conn_errors[:3]:
            print("  connection error:", e)
        print("requests/s: %.1f, errors: %d, connection resets: %d, 5xx: %d"
              % (res["requests_per_s"], len(errors), len(conn_errors), res["server_errors"]))
        if errors:
            print("first errors:", errors[:5])
        out = os.path.join(H.WORK, "bench-service.json")
        with open(out, "w") as f:
            json.dump(res, f, indent=1)
        print("->", out)
    finally:
        srv.stop()
        H._kill_groups()


if __name__ == "__main__":
    main()
