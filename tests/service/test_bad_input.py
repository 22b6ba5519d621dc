#!/usr/bin/env python3
"""Bad-input corpus of `sinsid serve`: every case asserts the status
(400/404/409/413/422) and the error body {"error": {"code", "message",
"field"}}, with `field` naming the offending field where there is one.
Malformed JSON, wrong types, unknown and missing fields, huge arrays,
non-UTF-8 strings, path traversal (serial, tag, filename, register path,
URL paths), bad serial pattern, unknown ids, duplicate serial, idempotency
key reuse with another body, bodies over --max-body-mb, garbage and truncated
.sdrv uploads, bad `since`, unknown job kind and option keys, a drive of
another unit, approving/rejecting a non-proposed version, cancelling a
finished job. Afterwards the server still answers /v1/health and no
response was a 500.

usage: test_bad_input.py SINSID SRC_DIR WORK_DIR
"""
import json
import os
import random
import shutil
import sys
import unittest

import requests

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import service_harness as H  # noqa: E402

U1, U2 = "BAD-U1", "BAD-U2"
Z64 = "0" * 64
JSON = {"Content-Type": "application/json"}
OCTET = {"Content-Type": "application/octet-stream"}


def other_drive(work):
    """A second small drive with other content (scenario seed 6)."""
    d = os.path.join(work, "drives", "small-seed6.sdrv")
    if not os.path.exists(d):
        with open(os.path.join(H.SRC, "tests/replay/data/small-scenario.json")) as f:
            sc = json.load(f)
        sc["seed"] = 6
        p = os.path.join(work, "drives", "small-seed6.json")
        with open(p, "w") as f:
            json.dump(sc, f)
        H.run(["simulate", p, "-o", d])
    return d


class BadInput(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        w = H.WORK
        cls.data = H.fresh_dir(os.path.join(w, "data"))
        cls.imp = H.fresh_dir(os.path.join(w, "import"))
        cls.drive, _ = H.small_drive()
        cls.drive2 = other_drive(w)
        shutil.copy(cls.drive, os.path.join(cls.imp, "small.sdrv"))
        cls.srv = H.Server(cls.data, ["--import-root", cls.imp]).start()
        cls.srv.make_tokens()
        cls.s = cls.srv.session("admin")
        s = cls.s
        H.create_unit(s, U1, {})
        H.create_unit(s, U2, {})
        cls.d1 = H.upload_drive(s, cls.drive, U1).json()["id"]
        cls.d2 = H.upload_drive(s, cls.drive2, U2).json()["id"]
        j = H.submit(s, {"kind": "replay", "unit": U1, "drives": [cls.d1], "options": {}})
        cls.finished_job = H.wait_job(s, j["id"], timeout=120)
        j = H.submit(s, {"kind": "identify", "unit": U1, "drives": [cls.d1], "options": H.FAST_IDENTIFY})
        cls.ident = H.wait_job(s, j["id"], timeout=120)
        assert cls.ident["state"] == "succeeded" and cls.ident["calibration_version"] == 1, cls.ident
        H.expect(s.post("/v1/units/%s/calibrations/1/reject" % U1, json={"comment": "for the corpus"}), 200)
        H.submit(s, {"kind": "replay", "unit": U1, "drives": [cls.d1], "options": {}, "priority": 1,
                     "idempotency_key": "bad-idem"}, codes=(201,))
        cls.artifact = cls.ident["artifacts"]["calibration.json"]
        with open(cls.drive, "rb") as f:
            cls.drive_bytes = f.read()
        cls.cases = 0

    @classmethod
    def tearDownClass(cls):
        print("bad-input corpus: %d cases" % cls.cases)
        cls.srv.stop()

    # one case: request with the admin session (or raw), check status + error shape
    def case(self, name, method, path, status, field=None, code=None, raw=False, **kw):
        self.__class__.cases += 1
        with self.subTest(name):
            if raw:
                r = H.raw_request(self.srv, method, path, body=kw.get("data"), headers=kw.get("headers"),
                                  token=self.srv.tokens["admin"])
            else:
                r = self.s.request(method, path, **kw)
            H.check_error(self, r, status, field=field, code=code)
            return r

    def unit_body(self, **kw):
        b = {"serial": "BAD-NEW", "model": "m", "factory_calibration": {}}
        b.update(kw)
        return b

    def test_a_units(self):
        c = self.case
        c("units: malformed JSON", "POST", "/v1/units", 400, data=b'{"serial": ', headers=JSON)
        c("units: empty body", "POST", "/v1/units", 400, data=b"", headers=JSON)
        c("units: body is an array", "POST", "/v1/units", 400, json=[1, 2])
        c("units: body is a string", "POST", "/v1/units", 400, json="x")
        c("units: trailing garbage", "POST", "/v1/units", 400, data=b'{"serial":"BAD-T","model":"m","factory_calibration":{}} xx', headers=JSON)
        c("units: serial is a number", "POST", "/v1/units", 400, "serial", json=self.unit_body(serial=17))
        c("units: serial missing", "POST", "/v1/units", 400, "serial", json={"model": "m", "factory_calibration": {}})
        c("units: unknown field", "POST", "/v1/units", 400, "colour", json=self.unit_body(colour="red"))
        c("units: model is a number", "POST", "/v1/units", 400, "model", json=self.unit_body(model=5))
        for bad in ("../x", "a/b", "..", "/etc/passwd", "%2e%2e", "", "x" * 65, "-abc", ".hidden", "a b", "a\u0000b", "a\\b",
                    "\u00e9t\u00e9"):
            c("units: serial %r" % bad[:20], "POST", "/v1/units", 400, "serial", json=self.unit_body(serial=bad))
        c("units: serial not UTF-8", "POST", "/v1/units", 400, ("serial", ""),
          data=b'{"serial":"BAD-\xff\xfe","model":"m","factory_calibration":{}}', headers=JSON)
        c("units: model not UTF-8", "POST", "/v1/units", 400, ("model", ""),
          data=b'{"serial":"BAD-UTF","model":"\xc3\x28","factory_calibration":{}}', headers=JSON)
        c("units: factory_calibration is a string", "POST", "/v1/units", 400, "factory_calibration",
          json=self.unit_body(factory_calibration="cal.json"))
        c("units: factory_calibration unknown key", "POST", "/v1/units", 400, "factory_calibration",
          json=self.unit_body(factory_calibration={"no_such_key": 1}))
        c("units: factory_calibration wrong type inside", "POST", "/v1/units", 400, "factory_calibration",
          json=self.unit_body(factory_calibration={"calibration": {"gyro": {"scale_factor_ppm": "big"}}}))
        c("units: nested 10000 deep", "POST", "/v1/units", 400, data=b"[" * 10000 + b"]" * 10000, headers=JSON)
        c("units: model 5000 characters", "POST", "/v1/units", 400, "model", json=self.unit_body(model="m" * 5000))
        c("units: duplicate serial", "POST", "/v1/units", 409, "serial", json=self.unit_body(serial=U1))
        c("units: unknown serial", "GET", "/v1/units/NO-SUCH-UNIT", 404, "serial")
        c("units: unknown unit calibrations", "GET", "/v1/units/NO-SUCH-UNIT/calibrations", 404, "serial")
        c("units: unknown unit calibration", "GET", "/v1/units/NO-SUCH-UNIT/calibration", 404, "serial")
        c("units: unknown version", "GET", "/v1/units/%s/calibrations/99" % U1, 404, "version")
        c("units: version not a number", "GET", "/v1/units/%s/calibrations/abc" % U1, (400, 404))
        c("units: negative version", "GET", "/v1/units/%s/calibrations/-1" % U1, (400, 404))
        c("units: raw ../ in path", "GET", "/v1/units/../../etc/passwd", (400, 404), raw=True)
        c("units: raw %2e%2e in path", "GET", "/v1/units/%2e%2e", (400, 404), raw=True)
        c("units: raw %2e%2e%2f in path", "GET", "/v1/units/%2e%2e%2f%2e%2e%2fsinsid.db", (400, 404), raw=True)

    def upload(self, name, params, status, field=None, body=None, raw_query=None):
        if raw_query is not None:
            return self.case(name, "POST", "/v1/drives?" + raw_query, status, field, raw=True,
                             data=body if body is not None else self.drive_bytes, headers=OCTET)
        return self.case(name, "POST", "/v1/drives", status, field, params=params,
                         data=body if body is not None else self.drive_bytes, headers=OCTET)

    def test_b_drives(self):
        up = self.upload
        up("drives: serial missing", {"kind": "car"}, 400, "serial")
        up("drives: unknown serial", {"serial": "NO-SUCH-UNIT"}, 404, "serial")
        up("drives: serial ../x", {"serial": "../x"}, 400, "serial")
        up("drives: kind boat", {"serial": U1, "kind": "boat"}, 400, "kind")
        up("drives: date 2026-13-45", {"serial": U1, "date": "2026-13-45"}, 400, "date")
        up("drives: date yesterday", {"serial": U1, "date": "yesterday"}, 400, "date")
        for bad in ("../x.sdrv", "a/b.sdrv", "/abs.sdrv", "..", "."):
            up("drives: filename %r" % bad, {"serial": U1, "filename": bad}, 400, "filename")
        up("drives: filename %2e%2e%2fx (raw)", None, 400, "filename", raw_query="serial=%s&filename=%%2e%%2e%%2fx.sdrv" % U1)
        up("drives: filename not UTF-8 (raw)", None, 400, "filename", raw_query="serial=%s&filename=%%ff%%fe.sdrv" % U1)
        up("drives: filename 200 characters", {"serial": U1, "filename": "f" * 200 + ".sdrv"}, 400, "filename")
        up("drives: 1001 tags", {"serial": U1, "tags": ",".join("t%d" % i for i in range(1001))}, 400, "tags")
        up("drives: tag ../x", {"serial": U1, "tags": "ok,../x"}, 400, "tags")
        up("drives: tag a/b", {"serial": U1, "tags": "a/b"}, 400, "tags")
        rng = random.Random(20261217)
        garbage = bytes(rng.randrange(256) for _ in range(4096))
        r = up("drives: garbage body", {"serial": U1, "filename": "garbage.sdrv"}, 400, None, body=garbage)
        self.assertNotIn("internal", r.json()["error"]["message"].lower())
        up("drives: truncated .sdrv", {"serial": U1, "filename": "half.sdrv"}, 400, None,
           body=self.drive_bytes[:len(self.drive_bytes) // 2])
        up("drives: header only", {"serial": U1, "filename": "head.sdrv"}, 400, None, body=self.drive_bytes[:64])
        up("drives: empty body", {"serial": U1, "filename": "empty.sdrv"}, 400, None, body=b"")
        c = self.case
        c("drives: unknown id", "GET", "/v1/drives/" + Z64, 404, "id")
        c("drives: id not hex", "GET", "/v1/drives/not-a-sha", (400, 404))
        c("drives: list kind boat", "GET", "/v1/drives", 400, "kind", params={"kind": "boat"})
        c("drives: raw ..%2f in id", "GET", "/v1/drives/..%2f..%2fsinsid.db", (400, 404), raw=True)

    def register(self, name, body, status, field=None):
        return self.case(name, "POST", "/v1/drives/register", status, field, json=body)

    def test_c_register(self):
        rg = self.register
        for bad in ("../x.sdrv", "/etc/passwd", "a/../../x.sdrv", "..", os.path.join(self.imp, "small.sdrv")):
            rg("register: path %r" % bad[-30:], {"path": bad, "serial": U1}, 400, "path")
        rg("register: nonexistent path", {"path": "nope.sdrv", "serial": U1}, (400, 404), "path")
        rg("register: %2e%2e literal", {"path": "%2e%2e/x.sdrv", "serial": U1}, (400, 404), "path")
        rg("register: path missing", {"serial": U1}, 400, "path")
        rg("register: path is a number", {"path": 5, "serial": U1}, 400, "path")
        rg("register: unknown format", {"path": "small.sdrv", "serial": U1, "format": "bogus"}, 400, "format")
        rg("register: mapping ../m.json", {"path": "small.sdrv", "serial": U1, "format": "csv", "mapping": "../m.json"}, 400, "mapping")
        rg("register: unknown field", {"path": "small.sdrv", "serial": U1, "bogus": 1}, 400, "bogus")
        rg("register: serial a/b", {"path": "small.sdrv", "serial": "a/b"}, 400, "serial")
        rg("register: tags not an array", {"path": "small.sdrv", "serial": U1, "tags": "a,b"}, 400, "tags")
        rg("register: tag ../x", {"path": "small.sdrv", "serial": U1, "tags": ["../x"]}, 400, "tags")

    def job(self, **kw):
        b = {"kind": "replay", "unit": U1, "drives": [self.d1], "options": {}}
        b.update(kw)
        return b

    def test_d_jobs(self):
        c = self.case
        P = "/v1/jobs"
        c("jobs: malformed JSON", "POST", P, 400, data=b'{"kind": "replay",', headers=JSON)
        c("jobs: unknown kind", "POST", P, 400, "kind", json=self.job(kind="explode"))
        c("jobs: kind is a number", "POST", P, 400, "kind", json=self.job(kind=3))
        b = self.job(); del b["kind"]
        c("jobs: kind missing", "POST", P, 400, "kind", json=b)
        b = self.job(); del b["unit"]
        c("jobs: unit missing", "POST", P, 400, "unit", json=b)
        c("jobs: unknown unit", "POST", P, 404, "unit", json=self.job(unit="NO-SUCH-UNIT"))
        c("jobs: unit ../x", "POST", P, 400, "unit", json=self.job(unit="../x"))
        c("jobs: drives is a string", "POST", P, 400, "drives", json=self.job(drives=self.d1))
        c("jobs: drives empty", "POST", P, 400, "drives", json=self.job(drives=[]))
        c("jobs: drive id a number", "POST", P, 400, "drives", json=self.job(drives=[123]))
        c("jobs: drive id not hex", "POST", P, 400, "drives", json=self.job(drives=["../../x"]))
        c("jobs: unknown drive", "POST", P, 404, "drives", json=self.job(drives=[Z64]))
        c("jobs: drive of another unit", "POST", P, (400, 409, 422), "drives", json=self.job(drives=[self.d2]))
        c("jobs: unknown holdout", "POST", P, 404, "holdout", json=self.job(kind="identify", options=H.FAST_IDENTIFY, holdout=[Z64]))
        c("jobs: 100000 drives", "POST", P, (400, 404, 413, 422), ("drives", ""), json=self.job(drives=[Z64] * 100000))
        c("jobs: unknown option key", "POST", P, 400, "max-evalz", json=self.job(kind="identify", options={"max-evalz": 5}))
        c("jobs: option wrong type", "POST", P, 400, "max-evals", json=self.job(kind="identify", options={"max-evals": "many"}))
        c("jobs: option negative", "POST", P, 400, "max-evals", json=self.job(kind="identify", options={"max-evals": -5}))
        c("jobs: identify option on replay", "POST", P, 400, "params", json=self.job(options={"params": "gm"}))
        c("jobs: bad outage-every", "POST", P, 400, "outage-every", json=self.job(options={"outage-every": "abc"}))
        c("jobs: unknown parameter name", "POST", P, (400, 422), "params",
          json=self.job(kind="identify", options={"params": "gyro.q.drift_tau_s"}))
        c("jobs: options not an object", "POST", P, 400, "options", json=self.job(options=["a"]))
        c("jobs: unknown field", "POST", P, 400, "bogus", json=self.job(bogus=True))
        c("jobs: priority out of range", "POST", P, 400, "priority", json=self.job(priority=10 ** 6))
        c("jobs: drive listed twice", "POST", P, 400, "drives", json=self.job(kind="identify", options=H.FAST_IDENTIFY, drives=[self.d1, self.d1]))
        c("jobs: holdout = fitted drive", "POST", P, 400, "holdout", json=self.job(kind="identify", options=H.FAST_IDENTIFY, holdout=[self.d1]))
        c("jobs: body 10000 deep", "POST", P, 400, data=b'{"kind":' + b"[" * 10000 + b"]" * 10000 + b"}", headers=JSON)
        c("jobs: priority a string", "POST", P, 400, "priority", json=self.job(priority="high"))
        c("jobs: idempotency_key a number", "POST", P, 400, "idempotency_key", json=self.job(idempotency_key=5))
        c("jobs: idempotency_key not UTF-8", "POST", P, 400, ("idempotency_key", ""),
          data=('{"kind":"replay","unit":"%s","drives":["%s"],"options":{},"idempotency_key":"k' % (U1, self.d1)).encode()
          + b'\xff"}', headers=JSON)
        c("jobs: idempotency key reused with another body", "POST", P, 422, code="idempotency_mismatch",
          json=self.job(priority=2, idempotency_key="bad-idem"))
        jid = self.finished_job["id"]
        c("jobs: unknown id", "GET", "/v1/jobs/999999", 404, "id")
        c("jobs: id not a number", "GET", "/v1/jobs/abc", (400, 404))
        c("jobs: id overflow", "GET", "/v1/jobs/99999999999999999999999999", (400, 404))
        c("jobs: negative id", "GET", "/v1/jobs/-1", (400, 404))
        c("jobs: list state exploded", "GET", P, 400, "state", params={"state": "exploded"})
        c("jobs: list kind explode", "GET", P, 400, "kind", params={"kind": "explode"})
        c("jobs: cancel finished", "POST", "/v1/jobs/%d/cancel" % jid, 409)
        c("jobs: cancel unknown", "POST", "/v1/jobs/999999/cancel", 404, "id")
        c("jobs: events unknown", "GET", "/v1/jobs/999999/events", 404, "id")

    def test_e_calibrations(self):
        c = self.case
        base = "/v1/units/%s/calibrations" % U1
        c("cal: approve factory version 0", "POST", base + "/0/approve", 409, json={})
        c("cal: approve unknown version", "POST", base + "/99/approve", 404, "version", json={})
        c("cal: approve rejected version", "POST", base + "/1/approve", 409, json={})
        c("cal: reject rejected version", "POST", base + "/1/reject", 409, json={})
        c("cal: approve unknown unit", "POST", "/v1/units/NO-SUCH-UNIT/calibrations/1/approve", 404, "serial", json={})
        c("cal: approve malformed body", "POST", base + "/1/approve", 400, data=b"{", headers=JSON)
        c("cal: approve unknown body field", "POST", base + "/1/approve", 400, "bogus", json={"bogus": 1})
        c("cal: approve comment a number", "POST", base + "/1/approve", 400, "comment", json={"comment": 5})

    def test_f_qa_artifacts(self):
        c = self.case
        c("qa: since yesterday", "GET", "/v1/qa/export", 400, "since", params={"since": "yesterday"})
        c("qa: since month 13", "GET", "/v1/qa/export", 400, "since", params={"since": "2026-13-01T00:00:00Z"})
        c("qa: since with garbage", "GET", "/v1/qa/export", 400, "since", params={"since": "2026-12-17T00:00:00Zjunk"})
        c("artifacts: unknown sha", "GET", "/v1/artifacts/" + Z64, 404, "sha256")
        c("artifacts: not hex", "GET", "/v1/artifacts/xyz", (400, 404))
        r = c("artifacts: raw ../ to the database", "GET", "/v1/artifacts/../../sinsid.db", (400, 404), raw=True)
        self.assertNotIn(b"SQLite format", r.content)
        r = c("artifacts: raw ..%2f to the database", "GET", "/v1/artifacts/..%2f..%2fsinsid.db", (400, 404), raw=True)
        self.assertNotIn(b"SQLite format", r.content)
        c("artifacts: sha prefix", "GET", "/v1/artifacts/" + self.artifact[:2], (400, 404))

    def test_f2_routes(self):
        c = self.case
        c("routes: unknown route", "GET", "/v1/nope", 404)
        c("routes: unknown version prefix", "GET", "/v2/units", 404)
        c("routes: wrong method", "DELETE", "/v1/units/" + U1, (404, 405))
        c("routes: PUT on jobs", "PUT", "/v1/jobs", (404, 405), json={})

    def test_g_body_limit(self):
        srv = H.Server(H.fresh_dir(os.path.join(H.WORK, "data-limit")), ["--max-body-mb", "1"]).start()
        try:
            srv.make_tokens()
            s = srv.session("admin")
            H.create_unit(s, U1, {})
            big = b"\0" * (2 * 1024 * 1024 + 17)
            for name, kw in (
                    ("limit: 2 MB drive upload", dict(method="POST", url="/v1/drives", params={"serial": U1}, data=big, headers=OCTET)),
                    ("limit: 2 MB unit body", dict(method="POST", url="/v1/units", data=json.dumps(self.unit_body(model="m" * (2 << 20))).encode(), headers=JSON)),
                    ("limit: 2 MB job body", dict(method="POST", url="/v1/jobs", data=json.dumps(self.job(drives=[Z64] * 33000)).encode(), headers=JSON))):
                self.__class__.cases += 1
                with self.subTest(name):
                    try:
                        r = s.request(**kw)
                    except requests.ConnectionError as e:  # the server may close the connection after the 413
                        self.fail("%s: connection error instead of 413: %s" % (name, e))
                    H.check_error(self, r, 413)
            self.assertEqual(s.get("/v1/health").status_code, 200)
            self.assertEqual(srv.log.server_errors, [])
        finally:
            srv.stop()

    def test_z_still_alive(self):
        self.assertTrue(self.srv.alive(), "server exited:\n" + self.srv.tail())
        r = self.srv.session().get("/v1/health")
        self.assertEqual(r.status_code, 200)
        self.assertEqual(self.srv.log.server_errors, [], self.srv.log.server_errors)
        print("requests sent: %d" % self.srv.log.count)


if __name__ == "__main__":
    H.main()
