#!/usr/bin/env python3
"""Open a sinsid HTML report in headless Chromium over the DevTools protocol
(python3 stdlib only: a minimal WebSocket client) and check it.

Fails (exit 1) on: any console error or exception, any request that is not
the file itself (or data:), a figure missing from the page, an empty series,
or no "done" status within the time limit. Prints JSON with the open time
(navigation start to the last figure rendered, wall clock) and the status.

usage: check_report.py CHROMIUM REPORT.html PROFILE_DIR [--screenshot PNG]
       [--expect-figures N] [--max-open-s S] [--width W]
"""
import argparse, base64, json, os, re, socket, struct, subprocess, sys, time, urllib.request

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]


class Ws:
    """Just enough RFC 6455 for the DevTools protocol (text frames, client masking)."""

    def __init__(self, url):
        m = re.match(r"ws://([^/:]+):(\d+)(/.*)", url)
        self.s = socket.create_connection((m.group(1), int(m.group(2))), timeout=60)
        key = base64.b64encode(os.urandom(16)).decode()
        self.s.sendall((f"GET {m.group(3)} HTTP/1.1\r\nHost: {m.group(1)}:{m.group(2)}\r\nUpgrade: websocket\r\n"
                        f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
        resp = b""
        while b"\r\n\r\n" not in resp:
            resp += self.s.recv(4096)
        if b" 101 " not in resp.split(b"\r\n")[0]:
            raise RuntimeError("websocket handshake failed: " + resp.decode(errors="replace"))
        self.buf = resp.split(b"\r\n\r\n", 1)[1]
        self.next_id = 0
        self.events = []

    def _recv_exact(self, n):
        while len(self.buf) < n:
            chunk = self.s.recv(1 << 20)
            if not chunk:
                raise RuntimeError("devtools connection closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def _recv_frame(self):
        msg = b""
        while True:
            b0, b1 = self._recv_exact(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._recv_exact(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._recv_exact(8))[0]
            msg += self._recv_exact(n)
            if b0 & 0x80:
                return msg

    def send(self, method, params=None):
        self.next_id += 1
        data = json.dumps({"id": self.next_id, "method": method, "params": params or {}}).encode()
        mask = os.urandom(4)
        hdr = bytes([0x81])
        n = len(data)
        hdr += bytes([0x80 | n]) if n < 126 else (bytes([0x80 | 126]) + struct.pack(">H", n) if n < 65536
                                                  else bytes([0x80 | 127]) + struct.pack(">Q", n))
        self.s.sendall(hdr + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))
        want = self.next_id
        while True:
            m = json.loads(self._recv_frame())
            if m.get("id") == want:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def evaluate(self, expr):
        r = self.send("Runtime.evaluate", {"expression": expr, "returnByValue": True})
        return r.get("result", {}).get("value")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("chromium")
    ap.add_argument("report")
    ap.add_argument("profile")
    ap.add_argument("--screenshot")
    ap.add_argument("--expect-figures", type=int, default=0)
    ap.add_argument("--max-open-s", type=float, default=0)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--shot-height", type=int, default=16000, help="screenshot height cap (px)")
    ap.add_argument("--timeout-s", type=float, default=60)
    a = ap.parse_args()
    if os.listdir(a.profile):
        sys.exit(f"profile dir {a.profile} is not empty")
    url = "file://" + os.path.abspath(a.report)
    proc = subprocess.Popen([a.chromium] + FLAGS + [f"--user-data-dir={a.profile}", "--remote-debugging-port=0",
                                                    f"--window-size={a.width},1000", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    problems = []
    try:
        port = None
        t_end = time.time() + 30
        while time.time() < t_end and port is None:
            line = proc.stderr.readline()
            m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
            if m:
                port = int(m.group(1))
        if port is None:
            sys.exit("chromium did not start its DevTools endpoint")
        pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list"))
        ws = Ws([p for p in pages if p.get("type") == "page"][0]["webSocketDebuggerUrl"])
        for d in ("Runtime.enable", "Log.enable", "Network.enable", "Page.enable"):
            ws.send(d)
        t0 = time.time()
        ws.send("Page.navigate", {"url": url})
        status = None
        while time.time() - t0 < a.timeout_s:
            txt = ws.evaluate("(document.getElementById('sinsid-status')||{}).textContent || ''")
            if txt:
                status = json.loads(txt)
                if status.get("done") or status.get("errors"):
                    break
            time.sleep(0.02)
        open_s = time.time() - t0
        # Events: console errors, exceptions, log errors, requests.
        for e in ws.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                problems.append("console error: " + " ".join(str(x.get("value", x.get("description"))) for x in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                problems.append("exception: " + json.dumps(p.get("exceptionDetails", {}))[:500])
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                problems.append("log error: " + p["entry"].get("text", ""))
            elif m == "Network.requestWillBeSent":
                u = p.get("request", {}).get("url", "")
                if u != url and not u.startswith("data:"):
                    problems.append("request leaving the file: " + u)
        if status is None or not status.get("done"):
            problems.append(f"report did not finish rendering within {a.timeout_s} s: {status}")
        else:
            problems += status.get("errors", [])
            if status["figures"] != status["expected"]:
                problems.append(f"rendered {status['figures']} of {status['expected']} figures")
            if a.expect_figures and status["figures"] < a.expect_figures:
                problems.append(f"only {status['figures']} figures, expected at least {a.expect_figures}")
            for s in status["series"]:
                if s["n"] <= 0:
                    problems.append(f"empty series {s['figure']} / {s['label']}")
            n_dom = ws.evaluate("document.querySelectorAll('figure[data-figure] canvas').length")
            n_fig = ws.evaluate("document.querySelectorAll('figure[data-figure]').length")
            if n_fig != status["expected"] or n_dom < n_fig:
                problems.append(f"DOM has {n_fig} figures, {n_dom} canvases, expected {status['expected']}")
            if a.max_open_s and open_s > a.max_open_s:
                problems.append(f"open time {open_s:.2f} s exceeds {a.max_open_s} s")
        if a.screenshot and status and status.get("done"):
            h = ws.evaluate("document.documentElement.scrollHeight")
            ws.send("Emulation.setDeviceMetricsOverride", {"width": a.width, "height": min(int(h), a.shot_height),
                                                          "deviceScaleFactor": 1, "mobile": False})
            time.sleep(0.5)
            hh = min(int(h), a.shot_height)
            shot = ws.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True,
                                                      "clip": {"x": 0, "y": 0, "width": a.width, "height": hh, "scale": 1}})
            with open(a.screenshot, "wb") as f:
                f.write(base64.b64decode(shot["data"]))
        print(json.dumps({"open_s": round(open_s, 3), "figures": status and status.get("figures"),
                          "page_first_ms": status and status.get("first_ms"),
                          "page_ready_ms": status and status.get("ready_ms"),
                          "decode_ms": status and status.get("decode_ms"),
                          "series": len(status["series"]) if status else 0, "problems": problems}))
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
