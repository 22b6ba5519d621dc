#!/usr/bin/env python3
"""Transport rules of `sinsid serve`: HTTPS with --cert/--key (cpp-httplib
built with OpenSSL), a self-signed certificate made with the openssl CLI;
plain HTTP refused on the TLS port; listening beyond loopback without TLS
refused unless --insecure; half a TLS pair refused.

usage: test_tls.py SINSID SRC_DIR WORK_DIR
"""
import json
import os
import shutil
import subprocess
import sys
import time
import unittest

import requests
import urllib3

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import service_harness as H  # noqa: E402


def serve(data, *args, timeout=20.0):
    """Start a server; returns (process, url) once serve.json exists."""
    info = os.path.join(data, "serve.json")
    if os.path.exists(info):
        os.remove(info)
    log = open(data.rstrip("/") + ".log", "w")
    p = subprocess.Popen([H.SINSID, "serve", "--data", data] + list(args), stdout=subprocess.DEVNULL,
                         stderr=log, stdin=subprocess.DEVNULL, text=True, start_new_session=True)
    p.log_path = log.name
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if p.poll() is not None:
            return p, None
        try:
            with open(info) as f:
                return p, json.load(f)["url"]
        except (OSError, ValueError):
            time.sleep(0.05)
    p.kill()
    raise AssertionError("no serve.json")


class Tls(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        if not shutil.which("openssl"):
            raise unittest.SkipTest("no openssl CLI")
        cls.dir = H.fresh_dir(os.path.join(H.WORK, "tls"))
        cls.cert, cls.key = os.path.join(cls.dir, "cert.pem"), os.path.join(cls.dir, "key.pem")
        subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", cls.key, "-out", cls.cert,
                        "-days", "1", "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1"], check=True, capture_output=True)
        urllib3.disable_warnings()

    def test_https_with_cert_and_key(self):
        data = H.fresh_dir(os.path.join(self.dir, "data"))
        tok = H.run(["serve", "token", "create", "--data", data, "--role", "reader", "--name", "r"]).stdout.strip()
        p, url = serve(data, "--listen", "127.0.0.1:0", "--cert", self.cert, "--key", self.key)
        try:
            self.assertIsNotNone(url, "server exited: " + open(p.log_path).read())
            self.assertTrue(url.startswith("https://"), url)
            r = None
            for _ in range(100):  # serve.json is written just before the accept loop
                try:
                    r = requests.get(url + "/v1/health", verify=self.cert, timeout=5)
                    break
                except requests.ConnectionError:
                    time.sleep(0.05)
            self.assertEqual(r.status_code, 200)
            r = requests.get(url + "/v1/units", verify=self.cert, headers={"Authorization": "Bearer " + tok}, timeout=5)
            self.assertEqual(r.status_code, 200, r.text)
            # Plain HTTP to the TLS port gets no answer.
            with self.assertRaises(requests.RequestException):
                requests.get(url.replace("https://", "http://") + "/v1/health", timeout=5)
        finally:
            p.terminate()
            p.wait(timeout=30)

    def test_plain_http_beyond_loopback_is_refused(self):
        data = H.fresh_dir(os.path.join(self.dir, "data2"))
        p, url = serve(data, "--listen", "0.0.0.0:0")
        self.assertIsNone(url)
        self.assertEqual(p.returncode, 2)
        self.assertIn("without TLS", open(p.log_path).read())
        p, url = serve(data, "--listen", "0.0.0.0:0", "--insecure")
        try:
            self.assertIsNotNone(url)
        finally:
            p.terminate()
            p.wait(timeout=30)

    def test_half_a_tls_pair_is_refused(self):
        data = H.fresh_dir(os.path.join(self.dir, "data3"))
        p, url = serve(data, "--listen", "127.0.0.1:0", "--cert", self.cert)
        self.assertIsNone(url)
        self.assertEqual(p.returncode, 2)
        self.assertIn("--key", open(p.log_path).read())
        p, url = serve(data, "--listen", "127.0.0.1:0", "--cert", self.key, "--key", self.key)
        self.assertIsNone(url)
        self.assertNotEqual(p.returncode, 0)


if __name__ == "__main__":
    H.main()
