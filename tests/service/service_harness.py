"""Harness of the `sinsid serve` end-to-end tests (tests/service/test_*.py).

Every test file runs as `python3 tests/service/test_X.py SINSID SRC_DIR WORK_DIR`
(ctest passes $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} and a scratch folder).
The harness starts the server in a data folder under WORK_DIR with
`--listen 127.0.0.1:0`, waits for DATA/serve.json, creates one token per role
through the CLI and gives a requests.Session per role. Servers are started in
their own process group; every group started here is killed on exit, so no
server or worker outlives a test, even after kill -9 of a server.
"""
import atexit
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import unittest

import requests

ROLES = ("reader", "submitter", "approver", "admin")
FINISHED = ("succeeded", "failed", "cancelled")
TS_RE = re.compile(r"^\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}\.\d{3}Z$")
SHA_RE = re.compile(r"^[0-9a-f]{64}$")
FAST_IDENTIFY = {"params": "gnss.all.sigma_scale,gyro.z.scale_factor_ppm", "max-evals": 12,
                 "max-iterations": 3, "max-rounds": 1}

SINSID = SRC = WORK = None

_groups = set()          # process groups of the servers started here
_data_dirs = set()       # their data folders (workers run in their own process groups)
_groups_lock = threading.Lock()


def worker_pids(data_dir):
    """Pids of `sinsid serve worker --data DATA_DIR ...` processes (started by
    our servers; they run in their own process group and outlive the server)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open("/proc/%s/cmdline" % d, "rb") as f:
                argv = f.read().split(b"\0")
        except OSError:
            continue
        a = [x.decode("utf-8", "replace") for x in argv]
        if "serve" in a and "worker" in a and "--data" in a:
            i = a.index("--data")
            if i + 1 < len(a) and os.path.abspath(a[i + 1]) == os.path.abspath(data_dir):
                out.append(int(d))
    return out


def kill_workers(data_dir):
    pids = worker_pids(data_dir)
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    return pids


def _kill_groups():
    with _groups_lock:
        for pgid in list(_groups):
            try:
                os.killpg(pgid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        _groups.clear()
        for d in list(_data_dirs):
            kill_workers(d)


atexit.register(_kill_groups)


def _on_signal(sig, _frame):
    _kill_groups()
    sys.exit(128 + sig)


for _s in (signal.SIGTERM, signal.SIGINT):
    signal.signal(_s, _on_signal)


def parse_args():
    """SINSID SRC WORK from argv; the rest is left for unittest."""
    global SINSID, SRC, WORK
    if len(sys.argv) < 4:
        sys.exit("usage: %s SINSID SRC_DIR WORK_DIR [unittest args]" % sys.argv[0])
    SINSID, SRC, WORK = (os.path.abspath(a) for a in sys.argv[1:4])
    del sys.argv[1:4]
    os.makedirs(WORK, exist_ok=True)


def main():
    parse_args()
    t0 = time.monotonic()
    prog = unittest.main(exit=False, verbosity=2)
    print("%s: %.1f s" % (os.path.basename(sys.argv[0]), time.monotonic() - t0))
    _kill_groups()
    sys.exit(0 if prog.result.wasSuccessful() else 1)


def run(args, check=True, timeout=600, **kw):
    """Run the CLI (args without the binary); returns CompletedProcess (text)."""
    p = subprocess.run([SINSID] + list(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       text=True, timeout=timeout, **kw)
    if check and p.returncode != 0:
        raise AssertionError("sinsid %s: exit %d\n%s" % (" ".join(args), p.returncode, p.stderr[-4000:]))
    return p


def sha256_file(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for b in iter(lambda: f.read(1 << 20), b""):
            h.update(b)
    return h.hexdigest()


def fresh_dir(path):
    shutil.rmtree(path, ignore_errors=True)
    os.makedirs(path)
    return path


def small_drive(folder=None):
    """Simulate the small scenario (131 s at 100 Hz, ~1 MB) once; returns (sdrv, truth)."""
    folder = folder or os.path.join(WORK, "drives")
    os.makedirs(folder, exist_ok=True)
    d, t = os.path.join(folder, "small.sdrv"), os.path.join(folder, "small.truth")
    if not (os.path.exists(d) and os.path.exists(t)):
        run(["simulate", os.path.join(SRC, "tests/replay/data/small-scenario.json"), "-o", d, "--truth", t])
    return d, t


def demo_config():
    with open(os.path.join(SRC, "datasets/demo/replay-config.json")) as f:
        return json.load(f)


class ResponseLog:
    """requests response hook: every (method, url, status) seen; the 500s."""

    def __init__(self):
        self.lock = threading.Lock()
        self.count = 0
        self.server_errors = []

    def hook(self, r, *a, **kw):
        with self.lock:
            self.count += 1
            if r.status_code >= 500:
                self.server_errors.append((r.request.method, r.request.url, r.status_code, r.text[:500]))


class Server:
    """One `sinsid serve` process on a data folder (restartable on the same one)."""

    def __init__(self, data_dir, args=(), log=None, env=None):
        self.data = data_dir
        self.args = list(args)
        self.env = None if env is None else dict(os.environ, **env)
        self.proc = None
        self.url = None
        self.pid = None
        self.tokens = {}
        self.log = ResponseLog()
        self.logfile = log or (data_dir.rstrip("/") + ".log")
        self.starts = 0
        os.makedirs(data_dir, exist_ok=True)
        with _groups_lock:
            _data_dirs.add(os.path.abspath(data_dir))

    # process control ---------------------------------------------------
    def start(self, timeout=20.0):
        info = os.path.join(self.data, "serve.json")
        if os.path.exists(info):
            os.remove(info)
        out = open(self.logfile, "a")
        out.write("\n=== start %d: %s\n" % (self.starts, " ".join(self.command())))
        out.flush()
        self.proc = subprocess.Popen(self.command(), stdout=out, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True, env=self.env)
        out.close()
        with _groups_lock:
            _groups.add(self.proc.pid)
        self.starts += 1
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise AssertionError("sinsid serve exited with %s before listening; log %s:\n%s"
                                     % (self.proc.returncode, self.logfile, self.tail()))
            try:
                with open(info) as f:
                    j = json.load(f)
                self.url, self.pid = j["url"].rstrip("/"), j["pid"]
                break
            except (OSError, ValueError, KeyError):
                time.sleep(0.05)
        else:
            self.kill9()
            raise AssertionError("no %s after %.0f s; log:\n%s" % (info, timeout, self.tail()))
        if self.pid != self.proc.pid:
            raise AssertionError("serve.json pid %s != server pid %s" % (self.pid, self.proc.pid))
        # Listening: health answers.
        deadline = time.monotonic() + timeout
        while True:
            try:
                if requests.get(self.url + "/v1/health", timeout=2).status_code == 200:
                    return self
            except requests.RequestException:
                pass
            if time.monotonic() > deadline:
                raise AssertionError("health never answered at %s" % self.url)
            time.sleep(0.05)

    def command(self):
        return [SINSID, "serve", "--data", self.data, "--listen", "127.0.0.1:0"] + self.args

    def tail(self, n=3000):
        try:
            with open(self.logfile, errors="replace") as f:
                return f.read()[-n:]
        except OSError:
            return ""

    def alive(self):
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout=30.0):
        """SIGTERM (graceful) and wait; returns the exit code. kill -9 after timeout."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.kill9()
                raise AssertionError("server did not stop within %.0f s of SIGTERM" % timeout)
        rc = self.proc.returncode
        self._reap_group()
        # "running jobs keep running in their workers": end the ones of this
        # test's data folder (the test is over).
        left = kill_workers(self.data)
        if left:
            print("note: killed %d worker(s) still running after the server stopped: %s" % (len(left), left))
        return rc

    def kill9(self):
        """kill -9 the server process only (its workers are left as they are)."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def _reap_group(self):
        # Workers of a stopped server must be gone; kill what is left of the group.
        pgid = self.proc.pid
        try:
            os.killpg(pgid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        with _groups_lock:
            _groups.discard(pgid)

    def restart(self):
        self.kill9()
        return self.start()

    # tokens and sessions -----------------------------------------------
    def token(self, role, name=None):
        name = name or "t-" + role
        p = run(["serve", "token", "create", "--data", self.data, "--role", role, "--name", name])
        lines = [l for l in p.stdout.splitlines() if l.strip()]
        if len(lines) != 1:
            raise AssertionError("token create printed %r" % p.stdout)
        return lines[0].strip()

    def revoke(self, name):
        run(["serve", "token", "revoke", "--data", self.data, "--name", name])

    def make_tokens(self):
        for r in ROLES:
            self.tokens[r] = self.token(r)
        return self.tokens

    def session(self, role=None, token=None):
        """A session whose requests go to the current url (follows restarts)."""
        s = ServiceSession(self)
        tok = token if token is not None else (self.tokens[role] if role else None)
        if tok is not None:
            s.headers["Authorization"] = "Bearer " + tok
        s.hooks["response"].append(self.log.hook)
        return s


class ServiceSession(requests.Session):
    """requests.Session with paths relative to the server url and a default timeout."""

    def __init__(self, server):
        super().__init__()
        self.server = server
        self.trust_env = False  # no proxies from the environment

    def request(self, method, url, *a, **kw):
        if url.startswith("/"):
            url = self.server.url + url
        kw.setdefault("timeout", 60)
        return super().request(method, url, *a, **kw)


# API helpers ---------------------------------------------------------------
def served_routes():
    """[(METHOD, PATH, ROLE or None)] of `sinsid serve routes` (METHOD PATH [ROLE])."""
    out = run(["serve", "routes"]).stdout
    routes = []
    for line in out.splitlines():
        f = line.split()
        if f:
            routes.append((f[0].upper(), f[1], f[2] if len(f) > 2 else None))
    return routes


def expect(r, *codes):
    if r.status_code not in codes:
        raise AssertionError("%s %s -> %d (expected %s): %s" % (r.request.method, r.request.url, r.status_code,
                                                                 codes, r.text[:1500]))
    return r


def create_unit(s, serial, factory=None, model="SINS-500"):
    return expect(s.post("/v1/units", json={"serial": serial, "model": model,
                                             "factory_calibration": factory if factory is not None else {}}), 201).json()


def upload_drive(s, path, serial, kind="car", date="2026-12-17", tags="", filename=None, expect_codes=(201, 200)):
    params = {"serial": serial, "kind": kind, "date": date, "filename": filename or os.path.basename(path)}
    if tags:
        params["tags"] = tags
    with open(path, "rb") as f:
        r = s.post("/v1/drives", params=params, data=f, headers={"Content-Type": "application/octet-stream"},
                   timeout=600)
    return expect(r, *expect_codes)


def submit(s, body, codes=(201, 200)):
    return expect(s.post("/v1/jobs", json=body), *codes).json()


def wait_job(s, job_id, timeout=300, states=FINISHED):
    deadline = time.monotonic() + timeout
    while True:
        j = expect(s.get("/v1/jobs/%d" % job_id), 200).json()
        if j["state"] in states:
            return j
        if time.monotonic() > deadline:
            raise AssertionError("job %d still %s after %.0f s: %s" % (job_id, j["state"], timeout, j))
        time.sleep(0.1)


def check_error(tc, r, status, field=None, code=None):
    """Assert the status and the error body shape {"error": {"code", "message", "field"}}.
    field: None = not checked; "" = must be empty; str = must contain it; tuple = any of."""
    codes = (status,) if isinstance(status, int) else tuple(status)
    tc.assertIn(r.status_code, codes, "%s %s: %s" % (r.request.method, r.request.url, r.text[:800]))
    tc.assertTrue(r.headers.get("Content-Type", "").startswith("application/json"),
                  "error Content-Type %r" % r.headers.get("Content-Type"))
    try:
        body = r.json()
    except ValueError:
        tc.fail("error body is not JSON: %r" % r.text[:300])
    tc.assertIsInstance(body, dict, body)
    tc.assertEqual(set(body), {"error"}, body)
    e = body["error"]
    tc.assertIsInstance(e, dict, body)
    tc.assertEqual(set(e), {"code", "message", "field"}, body)
    tc.assertIsInstance(e["code"], str)
    tc.assertTrue(e["code"], body)
    tc.assertIsInstance(e["message"], str)
    tc.assertTrue(e["message"], body)
    tc.assertIsInstance(e["field"], str)
    if code is not None:
        tc.assertEqual(e["code"], code, body)
    if field is not None:
        fields = field if isinstance(field, tuple) else (field,)
        ok = any((f == "" and e["field"] == "") or (f != "" and f in e["field"]) for f in fields)
        tc.assertTrue(ok, "field %r does not name %r: %s" % (e["field"], field, body))
    return e


def parse_ts(s):
    """RFC 3339 UTC with ms -> seconds since the epoch (float)."""
    import datetime
    if not TS_RE.match(s or ""):
        raise AssertionError("not an RFC 3339 UTC ms timestamp: %r" % (s,))
    return datetime.datetime.strptime(s, "%Y-%m-%dT%H:%M:%S.%fZ").replace(
        tzinfo=datetime.timezone.utc).timestamp()


def sse_events(resp):
    """Yield (event, data) of a text/event-stream response (requests stream=True)."""
    event, data = None, []
    for raw in resp.iter_lines(decode_unicode=False):
        line = raw.decode("utf-8")
        if line == "":
            if event is not None or data:
                yield event or "message", "\n".join(data)
            event, data = None, []
            continue
        if line.startswith(":"):
            continue
        k, _, v = line.partition(":")
        if v.startswith(" "):
            v = v[1:]
        if k == "event":
            event = v
        elif k == "data":
            data.append(v)
    if event is not None or data:
        yield event or "message", "\n".join(data)


# schemas -------------------------------------------------------------------
def _have_referencing():
    try:
        import referencing  # noqa: F401  (jsonschema >= 4.18)
        return True
    except ImportError:
        return False


_ABS = "https://sinsid.invalid/"


def _abs(uri):
    """The fallback store uses absolute uris: RefResolver's urljoin of a
    relative "sinsid/x.json" onto a relative scope doubles the folder."""
    return _ABS + uri[len("sinsid/"):] if uri.startswith("sinsid/") else uri


class _Store(dict):
    """Fallback registry for jsonschema < 4.18 (Debian 12 ships 4.10, without
    `referencing`): absolute uri -> document, resolved through RefResolver."""

    def with_resource(self, uri, doc):
        out = _Store(self)
        out[_abs(uri)] = _scope_abs(doc)
        return out


def _scope_abs(doc):
    if isinstance(doc, dict) and isinstance(doc.get("$id"), str):
        doc = dict(doc)
        doc["$id"] = _abs(doc["$id"])
    return doc


def resolve_ref(registry, base, ref):
    """Resolve `ref` against the document at `base` (raises when it does not)."""
    if isinstance(registry, _Store):
        from jsonschema import RefResolver
        RefResolver(base_uri=_abs(base), referrer=registry[_abs(base)], store=dict(registry)).resolve(ref)
    else:
        registry.resolver(base_uri=base).lookup(ref)


def schema_registry():
    """Schemas/*.json under their $id and under sinsid/<file name> (the base
    of openapi.json's relative refs): a referencing.Registry when available,
    else a uri -> document store for RefResolver."""
    docs = []
    sd = os.path.join(SRC, "schemas")
    for fn in sorted(os.listdir(sd)):
        if not fn.endswith(".json"):
            continue
        with open(os.path.join(sd, fn)) as f:
            doc = json.load(f)
        uris = {"sinsid/" + fn}
        if isinstance(doc, dict) and isinstance(doc.get("$id"), str):
            uris.add(doc["$id"])
        docs += [(u, doc) for u in uris]
    if not _have_referencing():
        return _Store((_abs(u), _scope_abs(d)) for u, d in docs)
    from referencing import Registry, Resource
    from referencing.jsonschema import DRAFT202012
    return Registry().with_resources([(u, Resource.from_contents(d, default_specification=DRAFT202012)) for u, d in docs])


def registry_with(registry, uri, doc):
    """The registry plus one document under `uri`."""
    if isinstance(registry, _Store):
        return registry.with_resource(uri, doc)
    from referencing import Resource
    from referencing.jsonschema import DRAFT202012
    return registry.with_resource(uri, Resource.from_contents(doc, default_specification=DRAFT202012))


def validator_for_ref(uri, registry=None):
    """Draft 2020-12 validator of {"$ref": uri}, e.g. sinsid/openapi.json#/components/schemas/Job."""
    from jsonschema import Draft202012Validator
    registry = registry or schema_registry()
    if isinstance(registry, _Store):
        return _FreshValidator(uri, dict(registry))
    return Draft202012Validator({"$ref": uri}, registry=registry)


class _FreshValidator:
    """RefResolver keeps a scope pushed when a lazy error iteration stops
    early (is_valid), so a reused validator later joins "sinsid/x.json" onto
    "sinsid/x.json": a new resolver per call."""

    def __init__(self, uri, store):
        self.uri, self.store = uri, store

    def _v(self):
        from jsonschema import Draft202012Validator, RefResolver
        return Draft202012Validator({"$ref": _abs(self.uri)},
                                    resolver=RefResolver(base_uri="", referrer={}, store=self.store))

    def validate(self, instance):
        return self._v().validate(instance)

    def is_valid(self, instance):
        return self._v().is_valid(instance)

    def iter_errors(self, instance):
        return list(self._v().iter_errors(instance))


class RawResponse:
    """Minimal requests.Response look-alike of raw_request (for check_error)."""

    class _Req:
        def __init__(self, method, url):
            self.method, self.url = method, url

    def __init__(self, method, url, status, headers, body):
        self.request = RawResponse._Req(method, url)
        self.status_code = status
        self.headers = requests.structures.CaseInsensitiveDict(headers)
        self.content = body
        self.text = body.decode("utf-8", "replace")

    def json(self):
        return json.loads(self.content)


def raw_request(server, method, path, body=None, headers=None, token=None):
    """Send the request line exactly as given (no dot-segment normalization or
    re-encoding, unlike requests/urllib3): for path traversal cases."""
    import http.client
    from urllib.parse import urlparse
    u = urlparse(server.url)
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=60)
    h = dict(headers or {})
    if token:
        h["Authorization"] = "Bearer " + token
    c.putrequest(method, path, skip_accept_encoding=True)
    for k, v in h.items():
        c.putheader(k, v)
    if body is not None:
        c.putheader("Content-Length", str(len(body)))
    c.endheaders(body)
    r = c.getresponse()
    data = r.read()
    c.close()
    resp = RawResponse(method, server.url + path, r.status, r.getheaders(), data)
    server.log.hook(resp)
    return resp
