#!/usr/bin/env python3
"""`sinsid serve --launcher 'mpirun -n 3 ...'`: identify and fleet jobs run on
MPI ranks (every rank runs `sinsid serve worker`, rank 0 the job), with the
same bytes as the plain CLI.

- identify job through the launcher: calibration.json and trace.csv
  byte-identical to `sinsid identify` with the same options; the worker log
  shows the 3 ranks and their traffic.
- fleet job (two units) through the launcher: each unit's calibration.json
  and trace.csv byte-identical to `sinsid identify` of that unit; one
  proposed version per unit.
- cancel of a launched job is cooperative: the job ends cancelled with its
  best point so far among the artifacts, no proposal.
- a rank that stops answering: the job fails within --mpi-timeout with a
  message naming the rank, outputs kept as artifacts, no proposal, and the
  server goes on.

usage: test_launcher.py SINSID SRC_DIR WORK_DIR   (SINSID_TEST_MPIRUN = mpirun)
"""
import json
import os
import re
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import service_harness as H  # noqa: E402

OPTIONS = dict(H.FAST_IDENTIFY, threads=1)
FLAGS = ["--params", OPTIONS["params"], "--max-evals", "12", "--max-iterations", "3", "--max-rounds", "1",
         "--threads", "1"]
SLOW = {"params": "gm", "solver": "nlopt:GN_ISRES", "max-evals": 100000000, "threads": 1}


def mpirun():
    return os.environ.get("SINSID_TEST_MPIRUN", "mpirun")


def drives(work):
    """Two short simulated drives (seeds 5 and 11 of the small scenario)."""
    with open(os.path.join(H.SRC, "tests/replay/data/small-scenario.json")) as f:
        scen = json.load(f)
    out = []
    for i, seed in enumerate((5, 11)):
        d = os.path.join(work, "d%d.sdrv" % i)
        if not os.path.exists(d):
            scen["seed"] = seed
            sp = os.path.join(work, "scenario%d.json" % i)
            with open(sp, "w") as f:
                json.dump(scen, f)
            H.run(["simulate", sp, "-o", d])
        out.append(d)
    return out


class Launcher(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.work = H.WORK
        cls.d = drives(cls.work)
        cls.factory = os.path.join(cls.work, "factory.json")
        with open(cls.factory, "w") as f:
            f.write("{}")
        # The CLI's answers, one process.
        cls.cli = {}
        for i, d in enumerate(cls.d):
            out = H.fresh_dir(os.path.join(cls.work, "cli%d" % i))
            H.run(["identify", d, "--config", cls.factory, "-o", out, "--force", "-q"] + FLAGS)
            cls.cli[i] = out
        cls.data = H.fresh_dir(os.path.join(cls.work, "data"))
        launcher = "%s -n 3 --oversubscribe" % mpirun()
        cls.srv = H.Server(cls.data, ["--workers", "1", "--launcher", launcher]).start()
        cls.srv.make_tokens()
        cls.s = cls.srv.session("submitter")
        cls.job_schema = H.validator_for_ref("sinsid/openapi.json#/components/schemas/Job")
        cls.submit_schema = H.validator_for_ref("sinsid/openapi.json#/components/schemas/JobSubmit")
        cls.ids = []
        for i, serial in enumerate(("IMU-A", "IMU-B")):
            H.create_unit(cls.s, serial, {})
            cls.ids.append(H.upload_drive(cls.s, cls.d[i], serial).json()["id"])

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()

    def artifact(self, sha):
        return H.expect(self.s.get("/v1/artifacts/" + sha), 200).content

    def same_as_cli(self, job, i, prefix=""):
        for f in ("calibration.json", "trace.csv"):
            with open(os.path.join(self.cli[i], f), "rb") as fh:
                want = fh.read()
            self.assertEqual(self.artifact(job["artifacts"][prefix + f]), want, prefix + f)

    def worker_log(self, job_id):
        with open(os.path.join(self.data, "jobs", str(job_id), "worker.log"), errors="replace") as f:
            return f.read()

    def test_1_identify_and_fleet_jobs_run_on_the_ranks_bit_identically(self):
        t0 = time.monotonic()
        job = H.submit(self.s, {"kind": "identify", "unit": "IMU-A", "drives": [self.ids[0]], "options": OPTIONS})
        job = H.wait_job(self.s, job["id"], timeout=240)
        self.assertEqual(job["state"], "succeeded", job)
        self.assertEqual(job["calibration_version"], 1)
        self.same_as_cli(job, 0)
        log = self.worker_log(job["id"])
        self.assertIn("mpi: 3 ranks", log, log[-2000:])
        remote = re.search(r"drive tasks \((\d+) on other ranks\)", log)
        self.assertTrue(remote and int(remote.group(1)) > 0, log[-2000:])  # the other ranks did replays
        print("identify job through the launcher: %.1f s" % (time.monotonic() - t0))

        # Fleet jobs, spread both ways: auto (rank 0 dispatches the units to
        # two 1-rank groups) and every rank on each unit (ranks-per-unit 3).
        fleets = []
        for version, (extra, mode) in enumerate((({}, "rank 0 dispatches; 2 groups of 1 rank(s)"),
                                                 ({"ranks-per-unit": 3}, "3 ranks on each unit")), start=2):
            t0 = time.monotonic()
            body = {"kind": "fleet", "options": dict(OPTIONS, **extra),
                    "units": [{"unit": "IMU-A", "drives": [self.ids[0]]}, {"unit": "IMU-B", "drives": [self.ids[1]]}]}
            self.submit_schema.validate(body)  # the OpenAPI document describes fleet submissions
            self.assertFalse(self.submit_schema.is_valid(dict(body, unit="IMU-A")))
            fleet = H.submit(self.s, body)
            self.assertIsNone(fleet["unit"])
            self.job_schema.validate(fleet)
            fleet = H.wait_job(self.s, fleet["id"], timeout=300)
            self.job_schema.validate(fleet)
            self.assertEqual(fleet["state"], "succeeded", fleet)
            got = {u["unit"]: u for u in fleet["units"]}
            self.assertEqual(got["IMU-A"]["status"], "ok", got)
            self.assertEqual(got["IMU-A"]["calibration_version"], version)  # after the identify job's version 1
            self.assertEqual(got["IMU-B"]["calibration_version"], version - 1)
            self.same_as_cli(fleet, 0, "units/IMU-A/")
            self.same_as_cli(fleet, 1, "units/IMU-B/")
            summary = json.loads(self.artifact(fleet["artifacts"]["fleet-summary.json"]))
            self.assertEqual(sorted(u["name"] for u in summary["units"]), ["IMU-A", "IMU-B"])
            log = self.worker_log(fleet["id"])
            self.assertIn("fleet: " + mode, log, log[-2000:])
            for serial in ("IMU-A", "IMU-B"):
                cals = H.expect(self.s.get("/v1/units/%s/calibrations" % serial), 200).json()
                mine = [c for c in cals["calibrations"] if c.get("job_id") == fleet["id"]]
                self.assertEqual(len(mine), 1, cals)
                self.assertEqual(mine[0]["state"], "proposed")
            fleets.append(fleet["id"])
            print("fleet job (2 units, %s) through the launcher: %.1f s" % (mode, time.monotonic() - t0))
        jobs = H.expect(self.s.get("/v1/jobs", params={"unit": "IMU-B"}), 200).json()["jobs"]
        self.assertEqual(sorted(j["id"] for j in jobs), sorted(fleets))

    def test_2_cancel_of_a_launched_job_keeps_its_best_point(self):
        job = H.submit(self.s, {"kind": "identify", "unit": "IMU-B", "drives": [self.ids[1]], "options": SLOW})
        deadline = time.monotonic() + 120
        while True:
            j = H.expect(self.s.get("/v1/jobs/%d" % job["id"]), 200).json()
            if j["state"] == "running" and (j["progress"].get("evaluations") or 0) > 20:
                break
            self.assertLess(time.monotonic(), deadline, j)
            time.sleep(0.1)
        t0 = time.monotonic()
        H.expect(self.s.post("/v1/jobs/%d/cancel" % job["id"]), 200)
        j = H.wait_job(self.s, job["id"], timeout=60)
        print("cancel of a launched job took %.2f s" % (time.monotonic() - t0))
        self.assertEqual(j["state"], "cancelled", j)
        self.assertIsNone(j["calibration_version"])
        qa = json.loads(self.artifact(j["artifacts"]["qa.json"]))
        self.assertTrue(qa["solver"]["interrupted"], qa["solver"])
        self.assertIn("calibration.json", j["artifacts"])

    def test_3_a_rank_that_stops_answering_fails_the_job_cleanly(self):
        data = H.fresh_dir(os.path.join(self.work, "data-hang"))
        launcher = ("%s -n 2 --oversubscribe -x SINSID_MPI_DEBUG_HANG_RANK -x SINSID_MPI_DEBUG_AFTER_BATCHES"
                    % mpirun())
        srv = H.Server(data, ["--workers", "1", "--launcher", launcher, "--mpi-timeout", "2"],
                       env={"SINSID_MPI_DEBUG_HANG_RANK": "1", "SINSID_MPI_DEBUG_AFTER_BATCHES": "3"}).start()
        try:
            srv.make_tokens()
            s = srv.session("submitter")
            H.create_unit(s, "IMU-H", {})
            # Two drives: each evaluation has a task for rank 1.
            d = [H.upload_drive(s, x, "IMU-H").json()["id"] for x in self.d]
            t0 = time.monotonic()
            job = H.submit(s, {"kind": "identify", "unit": "IMU-H", "drives": d, "options": SLOW})
            j = H.wait_job(s, job["id"], timeout=120)
            print("hung rank: job %s after %.1f s: %s" % (j["state"], time.monotonic() - t0, j["error"]))
            self.assertEqual(j["state"], "failed", j)
            self.assertIn("MPI rank 1 did not answer within 2 s", j["error"])
            self.assertIn("best point so far", j["error"])
            self.assertIsNone(j["calibration_version"])
            self.assertIn("calibration.json", j["artifacts"])
            cals = H.expect(s.get("/v1/units/IMU-H/calibrations"), 200).json()["calibrations"]
            self.assertEqual([c["state"] for c in cals], ["factory"])
            # The server goes on: the next job (no hang: a replay) runs.
            r = H.submit(s, {"kind": "replay", "unit": "IMU-H", "drives": [d[0]]})
            self.assertEqual(H.wait_job(s, r["id"], timeout=60)["state"], "succeeded")
            deadline = time.monotonic() + 20
            while H.worker_pids(data) and time.monotonic() < deadline:
                time.sleep(0.1)
            self.assertEqual(H.worker_pids(data), [], "launched ranks left behind")
        finally:
            srv.stop()


if __name__ == "__main__":
    H.main()
