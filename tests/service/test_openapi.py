#!/usr/bin/env python3
"""schemas/openapi.json against `sinsid serve`.

- the document: openapi 3.1.x, every operation has responses, a role
  (x-sinsid-role) and an operationId; every $ref resolves (file refs to the
  sibling schemas through a registry of schemas/*.json); every schema is a
  valid Draft 2020-12 schema;
- GET /v1/openapi.json returns the same document;
- the set of `sinsid serve routes` equals the set of (method, path) of the
  document;
- every response of a scripted flow (success and error statuses) is
  documented for its operation and its JSON body validates against the
  documented schema (NDJSON lines against x-sinsid-line-schema, SSE data
  against x-sinsid-event-data).

usage: test_openapi.py SINSID SRC_DIR WORK_DIR
"""
import json
import os
import shutil
import sys
import unittest

from jsonschema import Draft202012Validator

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import service_harness as H  # noqa: E402

BASE = "sinsid/openapi.json"
METHODS = ("get", "put", "post", "delete", "patch", "head", "options")
SERIAL = "OAPI-1"


def load_doc():
    with open(os.path.join(H.SRC, "schemas/openapi.json")) as f:
        return json.load(f)


def registry(doc):
    return H.registry_with(H.schema_registry(), BASE, doc)


class Document(unittest.TestCase):
    """Static checks: need no server."""

    def setUp(self):
        self.doc = load_doc()
        self.reg = registry(self.doc)

    def test_structure(self):
        d = self.doc
        self.assertRegex(d["openapi"], r"^3\.1\.\d+$")
        self.assertTrue(d["info"]["title"] and d["info"]["version"])
        self.assertIn("bearer", d["components"]["securitySchemes"])
        self.assertEqual(d["components"]["securitySchemes"]["bearer"]["scheme"], "bearer")
        ids = set()
        for path, item in d["paths"].items():
            self.assertTrue(path.startswith("/v1/"), path)
            for m, op in item.items():
                self.assertIn(m, METHODS, (path, m))
                self.assertTrue(op.get("responses"), (path, m))
                self.assertIn(op.get("x-sinsid-role"), ("none", "reader", "submitter", "approver", "admin"), (path, m))
                self.assertNotIn(op["operationId"], ids)
                ids.add(op["operationId"])
                for code in op["responses"]:
                    self.assertRegex(code, r"^[1-5][0-9][0-9]$", (path, m))
                if op["x-sinsid-role"] != "none":
                    self.assertIn("401", op["responses"], (path, m))
                    self.assertIn("403", op["responses"], (path, m))
                    self.assertEqual(op.get("security", d["security"]), [{"bearer": []}], (path, m))
                else:
                    self.assertEqual(op.get("security"), [], (path, m))
                for p in op.get("parameters", []):
                    if p["in"] == "path":
                        self.assertIn("{%s}" % p["name"], path)
                        self.assertTrue(p["required"])
                for name in [s[1:-1] for s in path.split("/") if s.startswith("{")]:
                    self.assertIn(name, [p["name"] for p in op.get("parameters", []) if p["in"] == "path"], (path, m))
        for status in ("400", "401", "403", "404", "409", "413", "422", "429"):
            self.assertIn("E" + status, d["components"]["responses"])

    def test_schemas_valid(self):
        for name, s in self.doc["components"]["schemas"].items():
            Draft202012Validator.check_schema(s)
        with open(os.path.join(H.SRC, "schemas/qa-export.schema.json")) as f:
            Draft202012Validator.check_schema(json.load(f))

    def test_refs_resolve(self):
        refs = []

        def walk(x, where):
            if isinstance(x, dict):
                for k, v in x.items():
                    if k == "$ref" and isinstance(v, str):
                        refs.append((v, where))
                    else:
                        walk(v, where + "/" + k)
            elif isinstance(x, list):
                for i, v in enumerate(x):
                    walk(v, "%s/%d" % (where, i))
        walk(self.doc, "")
        self.assertTrue(refs)
        for ref, where in refs:
            with self.subTest(ref=ref, at=where):
                H.resolve_ref(self.reg, BASE, ref)
        # and the refs inside the sibling files they reach
        for fn in ("qa-export.schema.json", "replay-config.schema.json"):
            v = H.validator_for_ref("sinsid/" + fn, self.reg)
            v.is_valid({})


class Live(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.doc = load_doc()
        cls.reg = registry(cls.doc)
        cls.data = H.fresh_dir(os.path.join(H.WORK, "data"))
        cls.imp = H.fresh_dir(os.path.join(H.WORK, "import"))
        cls.drive, _ = H.small_drive()
        shutil.copy(cls.drive, os.path.join(cls.imp, "copy.sdrv"))
        cls.srv = H.Server(cls.data, ["--import-root", cls.imp]).start()
        cls.srv.make_tokens()
        cls.validators = {}
        cls.checked = []
        cls.problems = []

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()

    def validator(self, pointer):
        if pointer not in self.validators:
            self.validators[pointer] = H.validator_for_ref(pointer, self.reg)
        return self.validators[pointer]

    def ptr(self, *parts):
        return BASE + "#/" + "/".join(p.replace("~", "~0").replace("/", "~1") for p in parts)

    def check(self, r, method, template):
        """r is documented for (method, template) and its body validates;
        a mismatch is collected (all are reported at the end of the flow)."""
        from jsonschema import ValidationError
        try:
            self._check(r, method, template)
        except (AssertionError, ValidationError) as e:
            msg = e.message if isinstance(e, ValidationError) else str(e)
            where = "/".join(str(x) for x in getattr(e, "absolute_path", []))
            self.problems.append("%s %s -> %d: %s%s" % (method, template, r.status_code, msg[:400],
                                                       (" at " + where) if where else ""))

    def _check(self, r, method, template):
        m = method.lower()
        op = self.doc["paths"][template][m]
        code = str(r.status_code)
        self.assertIn(code, op["responses"], "%s %s: status %s not documented (%s)" % (method, template, code, r.text[:300]))
        resp = op["responses"][code]
        rptr = ("paths", template, m, "responses", code)
        if "$ref" in resp:
            name = resp["$ref"].split("/")[-1]
            resp = self.doc["components"]["responses"][name]
            rptr = ("components", "responses", name)
        if code == "304":
            self.assertEqual(r.content, b"")
            return
        ctype = r.headers.get("Content-Type", "").split(";")[0].strip()
        content = resp.get("content", {})
        types = {k.split(";")[0].strip(): k for k in content}
        self.assertIn(ctype, types, "%s %s %s: Content-Type %r not documented (%s)" % (method, template, code, ctype, list(content)))
        if ctype == "application/json":
            body = r.json()
            self.validator(self.ptr(*rptr, "content", types[ctype], "schema")).validate(body)
        elif ctype == "application/x-ndjson":
            v = self.validator(self.ptr("paths", template, m, "x-sinsid-line-schema"))
            for line in r.text.split("\n"):
                if line:
                    v.validate(json.loads(line))
        self.checked.append((method, template, code))

    def test_openapi_served(self):
        r = self.srv.session("reader").get("/v1/openapi.json")
        self.assertEqual(r.status_code, 200)
        self.assertTrue(r.headers.get("Content-Type", "").startswith("application/json"))
        self.assertEqual(r.json(), self.doc, "GET /v1/openapi.json differs from schemas/openapi.json")
        with open(os.path.join(H.SRC, "schemas/openapi.json"), "rb") as f:
            self.assertEqual(r.content, f.read(), "not byte for byte (rebuild after editing schemas/openapi.json)")

    def test_route_set(self):
        served = {(m.lower(), p) for m, p, _ in H.served_routes()}
        documented = {(m, p) for p, item in self.doc["paths"].items() for m in item}
        self.assertEqual(sorted(served - documented), [], "served but not in openapi.json")
        self.assertEqual(sorted(documented - served), [], "in openapi.json but not served")

    def test_flow_responses_validate(self):
        srv = self.srv
        rd, sub, ap, adm = (srv.session(r) for r in ("reader", "submitter", "approver", "admin"))
        anon = srv.session()
        c = self.check
        c(anon.get("/v1/health"), "GET", "/v1/health")
        c(rd.get("/v1/openapi.json"), "GET", "/v1/openapi.json")
        r = rd.get("/v1/metrics")
        c(r, "GET", "/v1/metrics")
        self.assertTrue(r.headers["Content-Type"].startswith("text/plain"), r.headers)
        self.assertIn("version=0.0.4", r.headers["Content-Type"])
        c(anon.get("/v1/units"), "GET", "/v1/units")                       # 401
        c(rd.post("/v1/units", json={"serial": "X", "model": "m", "factory_calibration": {}}), "POST", "/v1/units")  # 403
        body = {"serial": SERIAL, "model": "SINS-500", "factory_calibration": H.demo_config()}
        c(H.expect(sub.post("/v1/units", json=body), 201), "POST", "/v1/units")
        c(H.expect(sub.post("/v1/units", json=body), 409), "POST", "/v1/units")
        c(H.expect(sub.post("/v1/units", json={"serial": "../x"}), 400), "POST", "/v1/units")
        c(rd.get("/v1/units"), "GET", "/v1/units")
        c(rd.get("/v1/units/" + SERIAL), "GET", "/v1/units/{serial}")
        c(H.expect(rd.get("/v1/units/NOPE"), 404), "GET", "/v1/units/{serial}")
        c(rd.get("/v1/units/%s/calibrations" % SERIAL), "GET", "/v1/units/{serial}/calibrations")
        c(rd.get("/v1/units/%s/calibrations/0" % SERIAL), "GET", "/v1/units/{serial}/calibrations/{version}")
        c(H.expect(rd.get("/v1/units/%s/calibrations/7" % SERIAL), 404), "GET", "/v1/units/{serial}/calibrations/{version}")
        c(rd.get("/v1/units/%s/calibration" % SERIAL), "GET", "/v1/units/{serial}/calibration")
        r1 = H.upload_drive(sub, self.drive, SERIAL, expect_codes=(201,))
        c(r1, "POST", "/v1/drives")
        c(H.upload_drive(sub, self.drive, SERIAL, expect_codes=(200,)), "POST", "/v1/drives")
        c(H.expect(sub.post("/v1/drives", params={"serial": SERIAL}, data=b"garbage",
                            headers={"Content-Type": "application/octet-stream"}), 400), "POST", "/v1/drives")
        did = r1.json()["id"]
        c(sub.post("/v1/drives/register", json={"path": "copy.sdrv", "serial": SERIAL, "kind": "car"}), "POST", "/v1/drives/register")
        c(H.expect(sub.post("/v1/drives/register", json={"path": "../x", "serial": SERIAL}), 400), "POST", "/v1/drives/register")
        c(rd.get("/v1/drives", params={"serial": SERIAL}), "GET", "/v1/drives")
        c(rd.get("/v1/drives/" + did), "GET", "/v1/drives/{id}")
        c(H.expect(rd.get("/v1/drives/" + "0" * 64), 404), "GET", "/v1/drives/{id}")
        job_body = {"kind": "identify", "unit": SERIAL, "drives": [did], "options": H.FAST_IDENTIFY, "idempotency_key": "oapi-1"}
        rj = H.expect(sub.post("/v1/jobs", json=job_body), 201)
        c(rj, "POST", "/v1/jobs")
        c(H.expect(sub.post("/v1/jobs", json=job_body), 200), "POST", "/v1/jobs")
        c(H.expect(sub.post("/v1/jobs", json=dict(job_body, priority=5)), 422), "POST", "/v1/jobs")
        c(H.expect(sub.post("/v1/jobs", json=dict(job_body, kind="nope", idempotency_key="oapi-2")), 400), "POST", "/v1/jobs")
        jid = rj.json()["id"]
        rep = H.expect(sub.post("/v1/jobs", json={"kind": "replay", "unit": SERIAL, "drives": [did],
                                                  "options": {"outage-every": "30:10", "smooth": True}}), 201)
        c(rep, "POST", "/v1/jobs")
        with rd.get("/v1/jobs/%d/events" % jid, stream=True, timeout=(5, 120)) as es:
            self.assertEqual(es.status_code, 200)
            self.assertTrue(es.headers["Content-Type"].startswith("text/event-stream"))
            v = self.validator(self.ptr("paths", "/v1/jobs/{id}/events", "get", "x-sinsid-event-data"))
            n = 0
            for name, data in H.sse_events(es):
                self.assertIn(name, ("progress", "end"))
                if data:
                    v.validate(json.loads(data))
                n += 1
                if name == "end":
                    break
            self.assertGreater(n, 0)
        c(rd.get("/v1/jobs/%d" % jid), "GET", "/v1/jobs/{id}")
        H.wait_job(rd, jid, timeout=120)
        H.wait_job(rd, rep.json()["id"], timeout=120)
        job = rd.get("/v1/jobs/%d" % jid)
        c(job, "GET", "/v1/jobs/{id}")
        job = job.json()
        c(H.expect(rd.get("/v1/jobs/424242"), 404), "GET", "/v1/jobs/{id}")
        c(rd.get("/v1/jobs"), "GET", "/v1/jobs")
        c(rd.get("/v1/jobs", params={"state": "succeeded", "unit": SERIAL, "kind": "identify"}), "GET", "/v1/jobs")
        c(rd.get("/v1/jobs", params={"state": "bogus"}), "GET", "/v1/jobs")  # 400 (test_bad_input checks it)
        c(H.expect(sub.post("/v1/jobs/%d/cancel" % jid), 409), "POST", "/v1/jobs/{id}/cancel")
        c(rd.get("/v1/jobs/%d" % rep.json()["id"]), "GET", "/v1/jobs/{id}")
        # a queued job, cancelled at once
        q = H.expect(sub.post("/v1/jobs", json={"kind": "identify", "unit": SERIAL, "drives": [did], "priority": -100,
                                                "options": {"params": "gm", "solver": "nlopt:GN_ISRES", "max-evals": 100000000}}), 201).json()
        c(H.expect(sub.post("/v1/jobs/%d/cancel" % q["id"]), 200), "POST", "/v1/jobs/{id}/cancel")
        H.wait_job(rd, q["id"], timeout=60)
        c(rd.get("/v1/jobs/%d" % q["id"]), "GET", "/v1/jobs/{id}")
        self.assertEqual(job["state"], "succeeded", job)
        c(rd.get("/v1/units/%s/calibrations/1" % SERIAL), "GET", "/v1/units/{serial}/calibrations/{version}")
        c(H.expect(sub.post("/v1/units/%s/calibrations/1/approve" % SERIAL, json={}), 403), "POST", "/v1/units/{serial}/calibrations/{version}/approve")
        c(H.expect(ap.post("/v1/units/%s/calibrations/0/approve" % SERIAL, json={}), 409), "POST", "/v1/units/{serial}/calibrations/{version}/approve")
        ra = ap.post("/v1/units/%s/calibrations/1/approve" % SERIAL, json={"comment": "openapi flow"})
        c(ra, "POST", "/v1/units/{serial}/calibrations/{version}/approve")   # 200, or 409 qa_failed
        c(H.expect(ap.post("/v1/units/%s/calibrations/1/reject" % SERIAL, json={}), 200, 409), "POST", "/v1/units/{serial}/calibrations/{version}/reject")
        c(rd.get("/v1/units/%s/calibrations" % SERIAL), "GET", "/v1/units/{serial}/calibrations")
        c(rd.get("/v1/units/%s/calibration" % SERIAL), "GET", "/v1/units/{serial}/calibration")
        c(rd.get("/v1/units/" + SERIAL), "GET", "/v1/units/{serial}")
        r = rd.get("/v1/qa/export")
        c(r, "GET", "/v1/qa/export")
        self.assertTrue([l for l in r.text.split("\n") if l], "QA export empty after a finished identify job")
        c(rd.get("/v1/qa/export", params={"since": "2026-01-01T00:00:00Z"}), "GET", "/v1/qa/export")
        c(H.expect(rd.get("/v1/qa/export", params={"since": "never"}), 400), "GET", "/v1/qa/export")
        sha = job["artifacts"]["calibration.json"]
        c(rd.get("/v1/artifacts/" + sha), "GET", "/v1/artifacts/{sha256}")
        c(rd.get("/v1/artifacts/" + sha, headers={"If-None-Match": '"%s"' % sha}), "GET", "/v1/artifacts/{sha256}")
        c(H.expect(rd.get("/v1/artifacts/" + "f" * 64), 404), "GET", "/v1/artifacts/{sha256}")
        c(H.expect(rd.get("/v1/audit"), 403), "GET", "/v1/audit")
        c(adm.get("/v1/audit"), "GET", "/v1/audit")
        self.assertEqual(srv.log.server_errors, [])
        self.assertEqual(self.problems, [], "responses not as documented:\n" + "\n".join(self.problems))
        print("validated %d responses of %d operations" % (len(self.checked), len({(m, p) for m, p, _ in self.checked})))


if __name__ == "__main__":
    H.main()
