#!/usr/bin/env python3
"""Authorization matrix of `sinsid serve`.

Every route printed by `sinsid serve routes` (concrete ids substituted) x
{no token, bad token, malformed header, revoked token, reader, submitter,
approver, admin}: 401 (code unauthorized) without a valid token, 403 (code
forbidden) when the role is below the route's role (x-sinsid-role of
schemas/openapi.json), otherwise neither 401 nor 403. GET /v1/health needs no
token. No response is a 500.

usage: test_auth_matrix.py SINSID SRC_DIR WORK_DIR
"""
import json
import os
import re
import shutil
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import service_harness as H  # noqa: E402

RANK = {"none": -1, "reader": 0, "submitter": 1, "approver": 2, "admin": 3}
SERIAL = "AUTH-1"


class AuthMatrix(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.work = H.WORK
        cls.data = H.fresh_dir(os.path.join(cls.work, "data"))
        cls.imp = H.fresh_dir(os.path.join(cls.work, "import"))
        cls.drive, _ = H.small_drive()
        shutil.copy(cls.drive, os.path.join(cls.imp, "small.sdrv"))
        cls.srv = H.Server(cls.data, ["--import-root", cls.imp]).start()
        cls.srv.make_tokens()
        cls.srv.token("reader", "to-revoke")
        # revoked while the server runs
        cls.revoked = cls.srv.token("admin", "revoked-admin")
        cls.srv.revoke("revoked-admin")
        listing = [json.loads(l) for l in H.run(["serve", "token", "list", "--data", cls.data]).stdout.splitlines() if l.strip()]
        cls.token_list = listing
        with open(os.path.join(H.SRC, "schemas/openapi.json")) as f:
            cls.doc = json.load(f)
        adm = cls.srv.session("admin")
        H.create_unit(adm, SERIAL, {})
        cls.drive_id = H.upload_drive(adm, cls.drive, SERIAL).json()["id"]
        # An identify job: proposed calibration version 1, artifacts.
        j = H.submit(adm, {"kind": "identify", "unit": SERIAL, "drives": [cls.drive_id], "options": H.FAST_IDENTIFY})
        cls.job = H.wait_job(adm, j["id"], timeout=120)
        assert cls.job["state"] == "succeeded", cls.job
        cls.sha = cls.job["artifacts"]["calibration.json"]
        cls.counter = 0

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()

    def test_token_list(self):
        names = {t["name"]: t for t in self.token_list}
        self.assertEqual(len(self.token_list), 6, "`sinsid serve token list --data DIR` printed %r" % self.token_list)
        for r in H.ROLES:
            self.assertEqual(names["t-" + r]["role"], r)
            self.assertFalse(names["t-" + r]["revoked"])
            self.assertRegex(names["t-" + r]["created_utc"], H.TS_RE)
            self.assertEqual(set(names["t-" + r]), {"name", "role", "created_utc", "revoked"})
        self.assertTrue(names["revoked-admin"]["revoked"])
        for t in self.token_list:  # the list never shows a token
            for tok in self.srv.tokens.values():
                self.assertNotIn(tok, json.dumps(t))

    def route_role(self, method, path):
        op = self.doc["paths"].get(path, {}).get(method.lower())
        return op["x-sinsid-role"] if op else None

    def concrete(self, method, path):
        """(url path, kwargs) of a request that is well-formed for an allowed role."""
        self.__class__.counter += 1
        n = self.counter
        p = path.replace("{serial}", SERIAL).replace("{version}", "1").replace("{sha256}", self.sha)
        if p.startswith("/v1/drives/{id}"):
            p = p.replace("{id}", self.drive_id)
        p = p.replace("{id}", str(self.job["id"]))
        kw = {}
        if (method, path) == ("POST", "/v1/units"):
            kw["json"] = {"serial": "AUTH-U%d" % n, "model": "m", "factory_calibration": {}}
        elif (method, path) == ("POST", "/v1/drives"):
            kw["params"] = {"serial": SERIAL, "kind": "car", "filename": "small.sdrv"}
            with open(self.drive, "rb") as f:
                kw["data"] = f.read()
            kw["headers"] = {"Content-Type": "application/octet-stream"}
        elif (method, path) == ("POST", "/v1/drives/register"):
            kw["json"] = {"path": "small.sdrv", "serial": SERIAL, "kind": "car"}
        elif (method, path) == ("POST", "/v1/jobs"):
            kw["json"] = {"kind": "replay", "unit": SERIAL, "drives": [self.drive_id], "options": {},
                          "idempotency_key": "auth-%d" % n}
        elif method == "POST" and path.endswith(("/approve", "/reject")):
            kw["json"] = {"comment": "auth matrix"}
        elif path.endswith("/events"):
            kw["stream"] = True
        return p, kw

    def call(self, session, method, path):
        p, kw = self.concrete(method, path)
        r = session.request(method, p, timeout=(5, 30), **kw)
        status = r.status_code
        code = None
        if status in (401, 403):
            try:
                code = r.json()["error"]["code"]
            except ValueError:
                code = "<not json: %r>" % r.text[:100]
        r.close()
        return status, code, r

    def test_matrix(self):
        printed = H.served_routes()
        routes = [(m, p) for m, p, _ in printed]
        self.assertTrue(routes)
        self.assertIn(("GET", "/v1/health"), routes)
        srv = self.srv
        clients = {
            "no token": srv.session(),
            "bad token": srv.session(token="not-a-token-" + "x" * 40),
            "revoked token": srv.session(token=self.revoked),
            "reader": srv.session("reader"),
            "submitter": srv.session("submitter"),
            "approver": srv.session("approver"),
            "admin": srv.session("admin"),
        }
        malformed = srv.session()
        malformed.headers["Authorization"] = "Basic " + srv.tokens["admin"]
        clients["malformed header"] = malformed
        empty_bearer = srv.session()
        empty_bearer.headers["Authorization"] = "Bearer "
        clients["empty bearer"] = empty_bearer
        # approve/reject change state: order them last and reject before approve.
        def order(rt):
            m, p = rt
            return (p.endswith("/approve"), p.endswith("/reject"), m != "GET", p)
        routes.sort(key=order)
        failures = []
        cases = 0
        for m, p, role in printed:  # the role `serve routes` prints is the documented one
            doc_role = self.route_role(m, p)
            if role is not None and doc_role is not None and role != doc_role:
                failures.append("%s %s: serve routes says role %s, openapi.json %s" % (m, p, role, doc_role))
        for method, path in routes:
            need = self.route_role(method, path)
            if need is None:
                failures.append("%s %s: not in schemas/openapi.json (no x-sinsid-role)" % (method, path))
                continue
            for who, sess in clients.items():
                if path.endswith(("/approve", "/reject")) and who in ("approver", "admin"):
                    continue  # checked below on fresh proposals
                cases += 1
                status, code, r = self.call(sess, method, path)
                if need == "none":
                    want = "allowed"
                elif who in ("no token", "bad token", "revoked token", "malformed header", "empty bearer"):
                    want = 401
                elif RANK[who] < RANK[need]:
                    want = 403
                else:
                    want = "allowed"
                ok = (status not in (401, 403)) if want == "allowed" else (status == want)
                if want == 401 and ok and code != "unauthorized":
                    ok = False
                if want == 403 and ok and code != "forbidden":
                    ok = False
                if status >= 500:
                    ok = False
                if not ok:
                    failures.append("%s %s as %s: %d %s (want %s)" % (method, path, who, status, code or r.text[:200], want))
        # approve/reject as approver and admin: allowed (200, or 409 when no longer proposed)
        for who in ("approver", "admin"):
            for method, path in routes:
                if not path.endswith(("/approve", "/reject")):
                    continue
                cases += 1
                status, code, r = self.call(clients[who], method, path)
                if status in (401, 403) or status >= 500:
                    failures.append("%s %s as %s: %d %s (want allowed)" % (method, path, who, status, code))
        print("auth matrix: %d routes, %d requests" % (len(routes), cases))
        self.assertEqual(failures, [], "\n" + "\n".join(failures))
        self.assertEqual(srv.log.server_errors, [])

    def test_health_without_token(self):
        r = self.srv.session().get("/v1/health")
        self.assertEqual(r.status_code, 200)
        h = r.json()
        self.assertEqual(h["status"], "ok")
        self.assertIsInstance(h["schema_version"], int)
        self.assertIsInstance(h["version"], str)

    def test_audit_records_actor(self):
        adm = self.srv.session("admin")
        H.create_unit(self.srv.session("submitter"), "AUTH-AUDIT", {})
        audit = H.expect(adm.get("/v1/audit"), 200).json()["audit"]
        mine = [a for a in audit if "AUTH-AUDIT" in a["target"]]
        self.assertTrue(mine, audit[-5:])
        self.assertEqual(mine[-1]["token_name"], "t-submitter")
        self.assertEqual(mine[-1]["role"], "submitter")
        self.assertIn("127.0.0.1", mine[-1]["address"])
        self.assertRegex(mine[-1]["time_utc"], H.TS_RE)


if __name__ == "__main__":
    H.main()
