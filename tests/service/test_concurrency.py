#!/usr/bin/env python3
"""Concurrent submissions to `sinsid serve`.

32 threads x 50 requests (alternating POST /v1/jobs and GET /v1/jobs/{id};
each thread its own Session). Most idempotency keys are unique; some are
deliberately shared by several threads, always with the same body. Then:
one job per distinct key (exactly one 201 per key, the other submissions of
the key 200 with the same id), no duplicate, no lost job (GET /v1/jobs lists
exactly them), no 5xx. Cheap replay jobs, one worker: the point is the API.

usage: test_concurrency.py SINSID SRC_DIR WORK_DIR
"""
import collections
import os
import random
import sys
import threading
import time
import unittest

import requests

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import service_harness as H  # noqa: E402

SERIAL = "CONC-1"
THREADS = 32
REQUESTS = 50
SHARED_KEYS = 24
SEED = 7


class Concurrency(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.data = H.fresh_dir(os.path.join(H.WORK, "data"))
        cls.drive, _ = H.small_drive()
        cls.srv = H.Server(cls.data, ["--workers", "1", "--queue-limit", "100000"]).start()
        cls.srv.make_tokens()
        s = cls.srv.session("submitter")
        H.create_unit(s, SERIAL, {})
        cls.drive_id = H.upload_drive(s, cls.drive, SERIAL).json()["id"]

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()

    def body(self, key):
        # The body is a function of the key: a shared key always comes with the same body.
        return {"kind": "replay", "unit": SERIAL, "drives": [self.drive_id], "options": {},
                "priority": sum(map(ord, key)) % 3, "idempotency_key": key}

    def test_concurrent_submit_poll(self):
        t0 = time.monotonic()
        lock = threading.Lock()
        by_key = collections.defaultdict(list)     # key -> [(status, id)]
        problems = []
        polls = [0]
        barrier = threading.Barrier(THREADS)

        resets = []

        def call(s, method, path, **kw):
            """A request; a connection error is retried (same body, same key) and counted."""
            for attempt in range(5):
                try:
                    return s.request(method, path, **kw)
                except requests.ConnectionError as e:
                    with lock:
                        resets.append("%s %s: %s" % (method, path, str(e)[:120]))
                    time.sleep(0.05 * (attempt + 1))
            return s.request(method, path, **kw)

        def worker(t):
            try:
                work(t)
            except Exception as e:  # noqa: BLE001 (recorded, fails the test)
                with lock:
                    problems.append("thread %d: %r" % (t, e))

        def work(t):
            rng = random.Random(SEED * 1000 + t)
            s = self.srv.session("submitter")
            mine = []
            barrier.wait()
            for i in range(REQUESTS):
                if i % 2 == 0:
                    key = ("shared-%d" % rng.randrange(SHARED_KEYS)) if rng.random() < 0.3 else "t%d-%d" % (t, i)
                    for _attempt in range(50):
                        r = call(s, "POST", "/v1/jobs", json=self.body(key))
                        if r.status_code != 429:
                            break
                        time.sleep(float(r.headers.get("Retry-After", "1")))
                    if r.status_code not in (200, 201):
                        with lock:
                            problems.append("POST %s: %d %s" % (key, r.status_code, r.text[:300]))
                        continue
                    j = r.json()
                    with lock:
                        by_key[key].append((r.status_code, j["id"]))
                    mine.append(j["id"])
                else:
                    if not mine:
                        continue
                    jid = rng.choice(mine)
                    r = call(s, "GET", "/v1/jobs/%d" % jid)
                    with lock:
                        polls[0] += 1
                        if r.status_code != 200 or r.json().get("id") != jid:
                            problems.append("GET job %d: %d %s" % (jid, r.status_code, r.text[:300]))

        threads = [threading.Thread(target=worker, args=(t,)) for t in range(THREADS)]
        for th in threads:
            th.start()
        for th in threads:
            th.join(120)
        self.assertFalse(any(th.is_alive() for th in threads), "client threads hung")
        wall = time.monotonic() - t0
        self.assertEqual(problems, [], "\n".join(problems[:30]))
        if resets:
            print("connection errors (retried with the same key): %d, e.g. %s" % (len(resets), resets[:3]))
        submissions = sum(len(v) for v in by_key.values())
        ids_per_key = {k: {i for _, i in v} for k, v in by_key.items()}
        multi = {k: v for k, v in ids_per_key.items() if len(v) != 1}
        self.assertEqual(multi, {}, "keys with several jobs")
        created = {k: sum(1 for st, _ in v if st == 201) for k, v in by_key.items()}
        self.assertEqual({k: n for k, n in created.items() if n != 1}, {}, "keys not created exactly once (201)")
        all_ids = [next(iter(v)) for v in ids_per_key.values()]
        self.assertEqual(len(set(all_ids)), len(by_key), "two keys share a job")
        listed = H.expect(self.srv.session("reader").get("/v1/jobs", params={"unit": SERIAL}), 200).json()["jobs"]
        listed_ids = [j["id"] for j in listed]
        self.assertEqual(len(listed_ids), len(set(listed_ids)), "GET /v1/jobs lists a job twice")
        self.assertEqual(set(listed_ids), set(all_ids), "lost or extra jobs")
        created_ts = [j["created_utc"] for j in listed]
        self.assertEqual(created_ts, sorted(created_ts, reverse=True), "GET /v1/jobs not newest first")
        self.assertEqual(self.srv.log.server_errors, [])
        repeated = sum(1 for v in by_key.values() if len(v) > 1)
        print("%d threads x %d requests: %d submissions, %d distinct keys (%d repeated), %d polls, %.1f s, %.0f req/s"
              % (THREADS, REQUESTS, submissions, len(by_key), repeated, polls[0], wall, (submissions + polls[0]) / wall))
        self.assertLess(wall, 60)
        self.assertEqual(resets, [], "the server reset %d connections (see above)" % len(resets))


if __name__ == "__main__":
    H.main()
