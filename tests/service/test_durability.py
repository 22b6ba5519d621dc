#!/usr/bin/env python3
"""Durability of `sinsid serve` under kill -9.

1. A client thread submits small replay jobs (unique idempotency keys; on a
   connection error it retries the same key on the restarted server) while the
   main thread kills the server with SIGKILL at random points (seeded RNG,
   6 rounds) and restarts it on the same data folder. At the end every job
   the client saw accepted (201/200) exists and finishes (succeeded), none is
   missing or duplicated; DIR/sinsid.db passes PRAGMA integrity_check; every
   artifact file is named by the SHA-256 of its content (no half-written one).
2. kill -9 of a running job's worker (job.worker_pid): that job alone fails
   or is retried (attempts incremented, error names SIGKILL), another job
   submitted next to it succeeds.

usage: test_durability.py SINSID SRC_DIR WORK_DIR
"""
import hashlib
import json
import os
import random
import signal
import sqlite3
import sys
import threading
import time
import unittest

import requests

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import service_harness as H  # noqa: E402

SERIAL = "DUR-1"
ROUNDS = 6
SEED = 20261217
SLOW_IDENTIFY = {"params": "gm", "solver": "nlopt:GN_ISRES", "max-evals": 100000000}


class Durability(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.data = H.fresh_dir(os.path.join(H.WORK, "data"))
        cls.drive, _ = H.small_drive()
        cls.srv = H.Server(cls.data, ["--workers", "2"]).start()
        cls.srv.make_tokens()
        s = cls.srv.session("submitter")
        H.create_unit(s, SERIAL, {})
        cls.drive_id = H.upload_drive(s, cls.drive, SERIAL).json()["id"]

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()

    def body(self, key):
        return {"kind": "replay", "unit": SERIAL, "drives": [self.drive_id], "options": {}, "idempotency_key": key}

    def test_1_kill9_server(self):
        t0 = time.monotonic()
        srv = self.srv
        rng = random.Random(SEED)
        accepted = {}        # key -> job id
        statuses = []
        stop = threading.Event()
        errors = []

        def client():
            s = srv.session("submitter")
            n = 0
            while not stop.is_set():
                key = "dur-%d" % n
                while not stop.is_set():
                    try:
                        r = s.post("/v1/jobs", json=self.body(key), timeout=(2, 10))
                    except requests.RequestException:
                        time.sleep(0.05)  # server down: retry the same key
                        continue
                    statuses.append(r.status_code)
                    if r.status_code in (200, 201):
                        jid = r.json()["id"]
                        if key in accepted and accepted[key] != jid:
                            errors.append("key %s: job %s then %s" % (key, accepted[key], jid))
                        accepted[key] = jid
                        break
                    if r.status_code == 429:
                        time.sleep(float(r.headers.get("Retry-After", "1")))
                        continue
                    errors.append("submit %s: %d %s" % (key, r.status_code, r.text[:300]))
                    break
                n += 1
                time.sleep(0.15)  # ~6 jobs/s: the 2 workers keep up

        th = threading.Thread(target=client, daemon=True)
        th.start()
        kills = []
        try:
            for rnd in range(ROUNDS):
                time.sleep(rng.uniform(0.3, 2.5))
                n_before = len(accepted)
                srv.kill9()
                kills.append(n_before)
                time.sleep(rng.uniform(0.0, 0.3))
                srv.start()
        finally:
            time.sleep(1.0)
            stop.set()
            th.join(30)
        self.assertFalse(th.is_alive())
        self.assertEqual(errors, [])
        self.assertTrue(accepted, "no job accepted")
        print("kill -9 rounds: %d, accepted jobs: %d (at the kills: %s), statuses %s"
              % (ROUNDS, len(accepted), kills, sorted(set(statuses))))
        # Every accepted job exists and finishes.
        rd = srv.session("reader")
        ids = set(accepted.values())
        self.assertEqual(len(ids), len(accepted), "two keys share a job id")
        deadline = time.monotonic() + 90
        pending = set(ids)
        final = {}
        while pending and time.monotonic() < deadline:
            for jid in sorted(pending):
                r = rd.get("/v1/jobs/%d" % jid)
                self.assertEqual(r.status_code, 200, "accepted job %d: %d %s" % (jid, r.status_code, r.text[:300]))
                j = r.json()
                if j["state"] in H.FINISHED:
                    final[jid] = j
                    pending.discard(jid)
            if pending:
                time.sleep(0.3)
        for jid in pending:
            j = rd.get("/v1/jobs/%d" % jid).json()
            self.assertIn(j["state"], ("queued", "running"), j)
        print("finished %d, still queued/running %d after the wait" % (len(final), len(pending)))
        bad = [j for j in final.values() if j["state"] != "succeeded"]
        self.assertEqual(bad, [], "accepted jobs that did not succeed: %s" % [(j["id"], j["state"], j["attempts"], j["error"]) for j in bad])
        listed = {j["id"] for j in H.expect(rd.get("/v1/jobs", params={"unit": SERIAL}), 200).json()["jobs"]}
        self.assertFalse(ids - listed, "accepted jobs missing from GET /v1/jobs: %s" % sorted(ids - listed))
        # Idempotency keys survived the restarts.
        s = srv.session("submitter")
        for key in sorted(accepted)[:20]:
            r = H.expect(s.post("/v1/jobs", json=self.body(key)), 200)
            self.assertEqual(r.json()["id"], accepted[key])
        self.assertEqual(srv.log.server_errors, [])
        srv.stop()
        self.check_store()
        srv.start()
        print("kill -9 of the server: %.1f s" % (time.monotonic() - t0))

    def check_store(self):
        db = sqlite3.connect(os.path.join(self.data, "sinsid.db"))
        try:
            self.assertEqual(db.execute("PRAGMA integrity_check").fetchall(), [("ok",)])
            self.assertEqual(db.execute("PRAGMA foreign_key_check").fetchall(), [])
        finally:
            db.close()
        root = os.path.join(self.data, "artifacts")
        n = 0
        odd = []
        for dirpath, _dirs, files in os.walk(root):
            for fn in files:
                p = os.path.join(dirpath, fn)
                rel = os.path.relpath(p, root)
                parts = rel.split(os.sep)
                if len(parts) == 2 and H.SHA_RE.match(parts[1]):
                    with open(p, "rb") as f:
                        got = hashlib.sha256(f.read()).hexdigest()
                    self.assertEqual(got, parts[1], "artifact %s holds other content (half-written?)" % rel)
                    self.assertEqual(parts[0], parts[1][:2], rel)
                    n += 1
                else:
                    odd.append(rel)
        self.assertGreater(n, 0)
        # Temporary files of interrupted writes are not artifacts (not served);
        # they are listed, not failed.
        print("store: integrity ok, %d artifacts verified, other files: %s" % (n, odd[:10]))

    def test_2_kill9_worker(self):
        t0 = time.monotonic()
        srv = self.srv
        s = srv.session("submitter")
        rd = srv.session("reader")
        slow = H.submit(s, {"kind": "identify", "unit": SERIAL, "drives": [self.drive_id], "options": SLOW_IDENTIFY},
                        codes=(201,))
        deadline = time.monotonic() + 60
        while True:
            j = H.expect(rd.get("/v1/jobs/%d" % slow["id"]), 200).json()
            if j["state"] == "running" and j["worker_pid"]:
                break
            self.assertLess(time.monotonic(), deadline, "slow job never ran: %s" % j)
            time.sleep(0.1)
        attempts0 = j["attempts"]
        time.sleep(1.0)
        os.kill(j["worker_pid"], signal.SIGKILL)
        other = H.submit(s, {"kind": "replay", "unit": SERIAL, "drives": [self.drive_id], "options": {}}, codes=(201,))
        # The killed job: failed, or queued/running again with attempts + 1.
        deadline = time.monotonic() + 60
        while True:
            k = H.expect(rd.get("/v1/jobs/%d" % slow["id"]), 200).json()
            if k["state"] == "failed" or k["attempts"] > attempts0 or (
                    k["state"] == "queued" and k["error"]):
                break
            self.assertLess(time.monotonic(), deadline, "killed worker not noticed: %s" % k)
            time.sleep(0.1)
        self.assertIn("SIGKILL", k["error"], k)
        if k["state"] == "failed":
            self.assertEqual(k["attempts"], k["max_attempts"], k)
        else:
            self.assertIn(k["state"], ("queued", "running"), k)
            if k["state"] == "running":
                self.assertGreater(k["attempts"], attempts0, k)
                self.assertNotEqual(k["worker_pid"], j["worker_pid"], k)
        o = H.wait_job(rd, other["id"], timeout=60)
        self.assertEqual(o["state"], "succeeded", o)
        print("worker kill: job %d -> %s attempts %d/%d error %r; other job %s"
              % (k["id"], k["state"], k["attempts"], k["max_attempts"], k["error"], o["state"]))
        # Clean up: cancel the slow job if it is still going; it ends cancelled.
        if k["state"] in ("queued", "running"):
            H.expect(s.post("/v1/jobs/%d/cancel" % slow["id"]), 200, 409)
            c = H.wait_job(rd, slow["id"], timeout=60)
            self.assertIn(c["state"], ("cancelled", "failed"), c)
        self.assertEqual(srv.log.server_errors, [])
        print("kill -9 of a worker: %.1f s" % (time.monotonic() - t0))


if __name__ == "__main__":
    H.main()
