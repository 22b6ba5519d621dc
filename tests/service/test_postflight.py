#!/usr/bin/env python3
"""Post-flight flow of `sinsid serve` end to end, on the demo drive.

register unit (factory calibration = datasets/demo/replay-config.json) ->
upload the drive (raw body; twice: same id, 201 then 200) -> identify job ->
SSE progress ... end -> succeeded -> proposed calibration version 1 with
per-parameter factory/previous/value/sigma/updated/reason/delta -> artifact
(ETag, 304) bit-identical to `sinsid identify` with the same options ->
approve -> GET calibration loads in `sinsid replay --config` -> QA export
(schema, approval; `sinsid qa-export` prints the same) -> a second proposal
is rejected and changes nothing.

The demo drive (45 min at 1 kHz, 222 MB) takes ~3.5 s to simulate and the
identify below (--params gm --max-evals 12) ~9 s through the CLI on the
2-core CI machine, so the flow runs on it as the issue asks (well under the
60 s budget per identify; it runs twice in the service and once in the CLI).

usage: test_postflight.py SINSID SRC_DIR WORK_DIR
"""
import json
import os
import re
import subprocess
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import service_harness as H  # noqa: E402

SERIAL = "SINS500-0042"
OPTIONS = {"params": "gm", "max-evals": 12}
CLI_FLAGS = ["--params", "gm", "--max-evals", "12"]  # the same options as flags, same order
SECOND_OPTIONS = dict(H.FAST_IDENTIFY)


def drive_info(path):
    out = H.run(["info", path]).stdout
    n = int(re.search(r"^imu\s+(\d+) records", out, re.M).group(1))
    span = float(re.search(r"^time span .*\(([0-9.]+) s\)", out, re.M).group(1))
    return n, span


class Postflight(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.work = H.WORK
        ddir = os.path.join(cls.work, "drives")
        os.makedirs(ddir, exist_ok=True)
        cls.drive = os.path.join(ddir, "demo.sdrv")
        with open(os.path.join(H.SRC, "datasets/demo/demo.sha256")) as f:
            want = f.read().split()[0]
        if not os.path.exists(cls.drive) or H.sha256_file(cls.drive) != want:
            H.run(["simulate", os.path.join(H.SRC, "datasets/demo/scenario.json"), "-o", cls.drive, "--force"])
        cls.drive_sha = H.sha256_file(cls.drive)
        cls.factory = H.demo_config()
        cls.factory_file = os.path.join(cls.work, "factory.json")
        with open(cls.factory_file, "w") as f:
            json.dump(cls.factory, f, indent=1)
        cls.data = H.fresh_dir(os.path.join(cls.work, "data"))
        cls.srv = H.Server(cls.data, ["--max-body-mb", "1024"]).start()
        cls.srv.make_tokens()
        cls.sub = cls.srv.session("submitter")
        cls.rd = cls.srv.session("reader")
        cls.ap = cls.srv.session("approver")
        cls.registry = H.schema_registry()

    @classmethod
    def tearDownClass(cls):
        rc = cls.srv.stop()
        print("server exit code after SIGTERM:", rc)

    def test_flow(self):
        t0 = time.monotonic()
        s, rd, ap = self.sub, self.rd, self.ap
        # Unit -------------------------------------------------------------
        u = H.create_unit(s, SERIAL, self.factory)
        self.assertEqual(u["serial"], SERIAL)
        self.assertEqual(u["current_version"], 0)
        self.assertEqual(u["factory_calibration"], self.factory)
        self.assertRegex(u["created_utc"], H.TS_RE)
        self.assertEqual(H.expect(rd.get("/v1/units/" + SERIAL), 200).json(), u)
        cal0 = H.expect(rd.get("/v1/units/%s/calibrations/0" % SERIAL), 200).json()
        self.assertEqual(cal0["state"], "factory")
        self.assertEqual(H.expect(rd.get("/v1/units/%s/calibration" % SERIAL), 200).json(), cal0["config"])

        # Drive upload, twice ------------------------------------------------
        r1 = H.upload_drive(s, self.drive, SERIAL, kind="car", date="2026-12-17", tags="demo,urban",
                            expect_codes=(201,))
        d = r1.json()
        self.assertEqual(d["id"], self.drive_sha)
        self.assertEqual(d["sha256"], self.drive_sha)
        self.assertEqual(d["serial"], SERIAL)
        self.assertEqual(d["kind"], "car")
        self.assertEqual(d["date"], "2026-12-17")
        self.assertEqual(d["tags"], ["demo", "urban"])
        self.assertEqual(d["filename"], "demo.sdrv")
        self.assertEqual(d["size_bytes"], os.path.getsize(self.drive))
        n, span = drive_info(self.drive)
        self.assertEqual(d["imu_samples"], n)
        self.assertAlmostEqual(d["duration_s"], span, delta=0.01)
        r2 = H.upload_drive(s, self.drive, SERIAL, kind="car", date="2026-12-17", tags="demo,urban",
                            expect_codes=(200,))
        self.assertEqual(r2.json()["id"], d["id"])
        self.assertEqual(H.expect(rd.get("/v1/drives/" + d["id"]), 200).json()["id"], d["id"])
        listed = H.expect(rd.get("/v1/drives", params={"serial": SERIAL}), 200).json()["drives"]
        self.assertEqual([x["id"] for x in listed], [d["id"]])
        print("unit + 2 uploads: %.1f s" % (time.monotonic() - t0))

        # Identify job + SSE ---------------------------------------------------
        job = H.submit(s, {"kind": "identify", "unit": SERIAL, "drives": [d["id"]], "options": OPTIONS,
                           "idempotency_key": "postflight-1"}, codes=(201,))
        self.assertIn(job["state"], ("queued", "running"))
        self.assertEqual(job["options"], OPTIONS)
        self.assertEqual(job["drives"], [d["id"]])
        self.assertRegex(job["created_utc"], H.TS_RE)
        events = []
        with rd.get("/v1/jobs/%d/events" % job["id"], stream=True, timeout=(5, 300)) as ev:
            H.expect(ev, 200)
            self.assertTrue(ev.headers.get("Content-Type", "").startswith("text/event-stream"), ev.headers)
            for name, data in H.sse_events(ev):
                events.append((name, json.loads(data) if data else None))
                if name == "end":
                    break
        names = [e[0] for e in events]
        self.assertGreaterEqual(names.count("progress"), 1, names)
        self.assertEqual(names[-1], "end", names)
        self.assertTrue(all(n in ("progress", "end") for n in names), names)
        for name, data in events[:-1]:
            self.assertEqual(data["id"], job["id"])
        running = [e[1] for e in events if e[1] and e[1]["state"] == "running"]
        self.assertTrue(running, "no progress event of the running job: %s" % names)
        self.assertTrue(any(e["progress"].get("evaluations") for e in running if e["progress"]),
                        "no progress event with evaluations > 0: %s" % [e["progress"] for e in running])
        print("SSE: %d events (%s ... %s)" % (len(events), names[0], names[-1]))
        job = H.wait_job(rd, job["id"], timeout=300)
        self.assertEqual(job["state"], "succeeded", job)
        self.assertEqual(job["error"], "")
        self.assertEqual(job["attempts"], 1)
        self.assertIsNone(job["worker_pid"])
        self.assertEqual(job["calibration_version"], 1)
        for k in ("created_utc", "started_utc", "finished_utc"):
            self.assertRegex(job[k], H.TS_RE)
        self.assertLessEqual(H.parse_ts(job["created_utc"]), H.parse_ts(job["started_utc"]))
        self.assertLessEqual(H.parse_ts(job["started_utc"]), H.parse_ts(job["finished_utc"]))
        if events[-1][1] is not None:
            self.assertIn(events[-1][1]["state"], H.FINISHED)
        for a in ("calibration.json", "qa.json"):
            self.assertIn(a, job["artifacts"])
            self.assertRegex(job["artifacts"][a], H.SHA_RE)
        print("identify job: %.1f s after submission"
              % (H.parse_ts(job["finished_utc"]) - H.parse_ts(job["created_utc"])))

        # Artifacts: bytes, ETag, 304 -------------------------------------------
        sha = job["artifacts"]["calibration.json"]
        ra = H.expect(rd.get("/v1/artifacts/" + sha), 200)
        cal_bytes = ra.content
        import hashlib
        self.assertEqual(hashlib.sha256(cal_bytes).hexdigest(), sha)
        self.assertEqual(ra.headers.get("ETag"), '"%s"' % sha)
        r304 = rd.get("/v1/artifacts/" + sha, headers={"If-None-Match": '"%s"' % sha})
        self.assertEqual(r304.status_code, 304, r304.text[:300])
        self.assertEqual(r304.content, b"")
        r200 = rd.get("/v1/artifacts/" + sha, headers={"If-None-Match": '"%s"' % ("0" * 64)})
        self.assertEqual(r200.status_code, 200)
        qa = json.loads(H.expect(rd.get("/v1/artifacts/" + job["artifacts"]["qa.json"]), 200).content)
        H.validator_for_ref("sinsid/identify-qa.schema.json", self.registry).validate(qa)
        cal = json.loads(cal_bytes)
        H.validator_for_ref("sinsid/identify-calibration.schema.json", self.registry).validate(cal)

        # Bit identity with the CLI ------------------------------------------------
        out = os.path.join(self.work, "cli_identify")
        H.fresh_dir(out)
        os.rmdir(out)
        H.run(["identify", self.drive, "--config", self.factory_file] + CLI_FLAGS + ["-q", "-o", out])
        with open(os.path.join(out, "calibration.json"), "rb") as f:
            cli_bytes = f.read()
        self.assertTrue(cli_bytes == cal_bytes,
                        "service calibration.json (%s) != `sinsid identify` calibration.json (%s)"
                        % (sha, hashlib.sha256(cli_bytes).hexdigest()))

        # Proposed version 1 ----------------------------------------------------
        v1 = H.expect(rd.get("/v1/units/%s/calibrations/1" % SERIAL), 200).json()
        self.assertEqual(v1["state"], "proposed")
        self.assertEqual(v1["version"], 1)
        self.assertEqual(v1["unit"], SERIAL)
        self.assertEqual(v1["job_id"], job["id"])
        self.assertEqual(v1["config"], cal)
        self.assertIsInstance(v1["qa"]["pass"], bool)
        qa_params = {p["name"]: p for p in qa["parameters"]}
        self.assertEqual([p["name"] for p in v1["parameters"]], [p["name"] for p in qa["parameters"]])
        for p in v1["parameters"]:
            for k in ("name", "unit", "factory", "previous", "value", "sigma", "updated", "reason", "delta"):
                self.assertIn(k, p)
            q = qa_params[p["name"]]
            self.assertEqual(p["factory"], q["factory"], p)
            self.assertEqual(p["previous"], q["factory"], p)  # version 1 starts from the factory calibration
            self.assertEqual(p["value"], q["value"], p)
            self.assertEqual(p["sigma"], q["sigma"], p)
            self.assertEqual(p["updated"], q["updated"], p)
            self.assertEqual(p["unit"], q["unit"], p)
            self.assertAlmostEqual(p["delta"], p["value"] - p["previous"], delta=1e-9 * max(1.0, abs(p["value"])))
            if not p["updated"]:
                self.assertTrue(p["reason"], p)
        lst = H.expect(rd.get("/v1/units/%s/calibrations" % SERIAL), 200).json()["calibrations"]
        self.assertEqual([c["version"] for c in lst], [0, 1])
        # Not approved yet: the factory calibration is in force.
        self.assertEqual(H.expect(rd.get("/v1/units/%s/calibration" % SERIAL), 200).json(), cal0["config"])

        # Approve ----------------------------------------------------------------
        self.assertTrue(v1["qa"]["pass"], "QA verdict of the demo identification fails: %s" % v1["qa"])
        comment = "postflight 2026-12-17: approved after review"
        a = H.expect(ap.post("/v1/units/%s/calibrations/1/approve" % SERIAL, json={"comment": comment}), 200).json()
        self.assertEqual(a["state"], "approved")
        self.assertEqual(a["comment"], comment)
        self.assertEqual(a["decided_by"], "t-approver")
        self.assertRegex(a["decided_utc"], H.TS_RE)
        self.assertEqual(H.expect(rd.get("/v1/units/" + SERIAL), 200).json()["current_version"], 1)
        current = H.expect(rd.get("/v1/units/%s/calibration" % SERIAL), 200).json()
        self.assertEqual(current, cal)
        cfg = os.path.join(self.work, "approved.json")
        with open(cfg, "w") as f:
            json.dump(current, f)
        H.run(["replay", self.drive, "--config", cfg, "-o", os.path.join(self.work, "replay_approved"), "--force"])

        # QA export ----------------------------------------------------------------
        qv = H.validator_for_ref("sinsid/qa-export.schema.json", self.registry)
        rq = H.expect(rd.get("/v1/qa/export"), 200)
        self.assertTrue(rq.headers.get("Content-Type", "").startswith("application/x-ndjson"), rq.headers)
        lines = [l for l in rq.text.split("\n") if l]
        self.assertEqual(len(lines), 1, lines)
        rec = json.loads(lines[0])
        qv.validate(rec)
        self.assertEqual(rec["job_id"], job["id"])
        self.assertEqual(rec["unit"], SERIAL)
        self.assertEqual(rec["state"], "succeeded")
        self.assertEqual(rec["finished_utc"], job["finished_utc"])
        self.assertEqual(rec["drives"], [{"id": d["id"], "sha256": d["sha256"], "filename": "demo.sdrv"}])
        self.assertEqual(rec["holdout"], [])
        self.assertEqual(rec["options"], OPTIONS)
        self.assertEqual(rec["config_sha256"], qa["config_sha256"])
        self.assertEqual(rec["tool"], qa["tool"])
        self.assertEqual(rec["parameters"], qa["parameters"])
        self.assertEqual(rec["metrics"]["before"], qa["metrics"]["before"])
        self.assertEqual(rec["metrics"]["after"], qa["metrics"]["after"])
        self.assertEqual(rec["verdicts"]["pass"], v1["qa"]["pass"])
        self.assertEqual(rec["verdicts"]["reasons"], v1["qa"]["reasons"])
        self.assertEqual(rec["calibration"]["version"], 1)
        self.assertEqual(rec["calibration"]["state"], "approved")
        self.assertEqual(rec["calibration"]["decided_by"], "t-approver")
        self.assertEqual(rec["calibration"]["comment"], comment)
        self.assertEqual(rec["calibration"]["decided_utc"], a["decided_utc"])
        self.assertEqual(rec["artifacts"], job["artifacts"])
        cli = H.run(["qa-export", "--data", self.data]).stdout
        self.assertEqual([l for l in cli.split("\n") if l], lines, "sinsid qa-export differs from GET /v1/qa/export")
        since = job["finished_utc"]
        self.assertEqual([l for l in H.expect(rd.get("/v1/qa/export", params={"since": since}), 200).text.split("\n") if l], lines)
        self.assertEqual(H.expect(rd.get("/v1/qa/export", params={"since": "2999-01-01T00:00:00Z"}), 200).text.strip(), "")
        cli2 = H.run(["qa-export", "--data", self.data, "--since", "2999-01-01T00:00:00Z"]).stdout
        self.assertEqual(cli2.strip(), "")
        cli3 = H.run(["qa-export", "--data", self.data, "--since", since]).stdout
        self.assertEqual([l for l in cli3.split("\n") if l], lines)

        # A second proposal, rejected -------------------------------------------------
        job2 = H.submit(s, {"kind": "identify", "unit": SERIAL, "drives": [d["id"]], "options": SECOND_OPTIONS},
                        codes=(201,))
        job2 = H.wait_job(rd, job2["id"], timeout=300)
        self.assertEqual(job2["state"], "succeeded", job2)
        self.assertEqual(job2["calibration_version"], 2)
        v2 = H.expect(rd.get("/v1/units/%s/calibrations/2" % SERIAL), 200).json()
        self.assertEqual(v2["state"], "proposed")
        v1_values = {p["name"]: p["value"] for p in qa["parameters"]}
        cal_gyro = cal["calibration"]["gyro"]
        for p in v2["parameters"]:
            # version 2 started from the approved version 1 (not from the factory)
            # (equal up to the ppm <-> internal unit round trip of the config)
            if p["name"] == "gyro.z.scale_factor_ppm":
                self.assertAlmostEqual(p["previous"], cal_gyro["scale_factor_ppm"][2], delta=1e-9 * abs(p["previous"]) + 1e-12, msg=p)
            if p["name"] in v1_values:
                self.assertAlmostEqual(p["previous"], v1_values[p["name"]], delta=1e-9 * abs(p["previous"]) + 1e-12, msg=p)
        rj = H.expect(ap.post("/v1/units/%s/calibrations/2/reject" % SERIAL, json={"comment": "not needed"}), 200).json()
        self.assertEqual(rj["state"], "rejected")
        self.assertEqual(rj["comment"], "not needed")
        self.assertEqual(rj["decided_by"], "t-approver")
        r = ap.post("/v1/units/%s/calibrations/2/approve" % SERIAL, json={})
        H.check_error(self, r, 409)
        r = ap.post("/v1/units/%s/calibrations/2/reject" % SERIAL, json={})
        H.check_error(self, r, 409)
        self.assertEqual(H.expect(rd.get("/v1/units/" + SERIAL), 200).json()["current_version"], 1)
        self.assertEqual(H.expect(rd.get("/v1/units/%s/calibration" % SERIAL), 200).json(), cal)
        self.assertEqual(H.expect(rd.get("/v1/units/%s/calibrations/1" % SERIAL), 200).json()["state"], "approved")
        lines2 = [json.loads(l) for l in H.expect(rd.get("/v1/qa/export"), 200).text.split("\n") if l]
        self.assertEqual([x["job_id"] for x in lines2], [job["id"], job2["id"]])
        for x in lines2:
            qv.validate(x)
        self.assertEqual(lines2[1]["calibration"]["state"], "rejected")
        self.assertEqual(lines2[1]["calibration"]["comment"], "not needed")
        self.assertEqual(self.srv.log.server_errors, [])
        print("postflight flow: %.1f s" % (time.monotonic() - t0))


if __name__ == "__main__":
    H.main()
