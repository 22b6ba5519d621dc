#!/usr/bin/env python3
"""Open a sinsid HTML report in headless Chromium over the DevTools protocol
(python3 stdlib only: a minimal WebSocket client) and check it.

Fails (exit 1) on: any console error or exception, any request that is not
the file itself (or data:), a figure missing from the page or without content
(chart canvas or table rows), an empty series, or no "done" status within the
time limit. Figures are drawn lazily when scrolled into view: the open time
is navigation start to the first viewport drawn (wall clock); then every
figure is forced (window.sinsidRenderAll()) and checked. Prints JSON with
both times and the status.

usage: check_report.py CHROMIUM PROFILE_DIR REPORT.html[:MIN_FIGURES]... [--screenshot PNG]
       [--max-open-s S] [--width W]
Several reports are checked one after the other in one browser (one start-up);
--screenshot is of the first one. Exit 1 if any report has a problem.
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


def check_one(ws, a, report, min_figures, screenshot):
    """Open one report in the page and return (result dict, problems)."""
    url = "file://" + os.path.abspath(report)
    ws.events = []
    t0 = time.time()
    ws.send("Page.navigate", {"url": url})
    status = None
    open_s = None

    def poll(key):
        nonlocal status
        while time.time() - t0 < a.timeout_s:
            txt = ws.evaluate("(document.getElementById('sinsid-status')||{}).textContent || ''")
            if txt:
                status = json.loads(txt)
                if status.get(key) or status.get("errors"):
                    return True
            time.sleep(0.02)
        return False

    # Open time: navigation start to the first viewport drawn (the figures
    # further down are decoded and drawn when scrolled to).
    if poll("visible"):
        open_s = time.time() - t0
    # Optional: latency of a lazily drawn figure when the reader scrolls to it.
    scroll = None
    if a.scroll_to and status and status.get("visible"):
        ts = time.time()
        ws.evaluate(f"document.getElementById('fig-{a.scroll_to}').scrollIntoView()")
        while time.time() - ts < a.timeout_s:
            txt = ws.evaluate("(document.getElementById('sinsid-status')||{}).textContent || ''")
            if a.scroll_to in json.loads(txt).get("figure_total_ms", {}):
                scroll = {"figure": a.scroll_to, "drawn_s": round(time.time() - ts, 3),
                          "page_ms": json.loads(txt)["figure_total_ms"][a.scroll_to]}
                break
            time.sleep(0.02)
    # Then every figure, forced (as scrolling through the whole page would).
    t1 = time.time()
    if status and status.get("visible") and not status.get("errors"):
        ws.send("Runtime.evaluate", {"expression": "window.sinsidRenderAll()", "awaitPromise": False})
        poll("done")
    all_s = time.time() - t0
    force_s = time.time() - t1
    problems = []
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
            # data: and blob: (the decoder worker, built in memory) never leave the file.
            if u != url and not u.startswith("data:") and not u.startswith("blob:"):
                problems.append("request leaving the file: " + u)
    if status is None or not status.get("done"):
        problems.append(f"report did not finish rendering within {a.timeout_s} s: {status}")
    else:
        problems += status.get("errors", [])
        if status["figures"] != status["expected"]:
            problems.append(f"rendered {status['figures']} of {status['expected']} figures")
        if status.get("decoder") != "worker":
            problems.append(f"columns decoded on the main thread (decoder {status.get('decoder')}), not in the worker")
        if min_figures and status["figures"] < min_figures:
            problems.append(f"only {status['figures']} figures, expected at least {min_figures}")
        for s in status["series"]:
            if s["n"] <= 0:
                problems.append(f"empty series {s['figure']} / {s['label']}")
        # Every figure has drawn content: a chart canvas or a table with rows.
        n_dom = ws.evaluate("[...document.querySelectorAll('figure[data-figure]')].filter((f) => "
                            "f.querySelector('canvas') || f.querySelector('table tbody tr')).length")
        n_fig = ws.evaluate("document.querySelectorAll('figure[data-figure]').length")
        if n_fig != status["expected"] or n_dom < n_fig:
            problems.append(f"DOM has {n_fig} figures, {n_dom} with content, expected {status['expected']}")
        if a.max_open_s and (open_s is None or open_s > a.max_open_s):
            problems.append(f"open time {open_s} s exceeds {a.max_open_s} s")
    if screenshot and status and status.get("done"):
        h = ws.evaluate("document.documentElement.scrollHeight")
        hh = min(int(h), a.shot_height)
        ws.send("Emulation.setDeviceMetricsOverride", {"width": a.width, "height": hh, "deviceScaleFactor": 1, "mobile": False})
        time.sleep(0.5)
        shot = ws.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True,
                                                  "clip": {"x": 0, "y": 0, "width": a.width, "height": hh, "scale": 1}})
        with open(screenshot, "wb") as f:
            f.write(base64.b64decode(shot["data"]))
        ws.send("Emulation.clearDeviceMetricsOverride")
    return {"report": report, "open_s": open_s and round(open_s, 3), "all_s": round(all_s, 3),
            "force_all_s": round(force_s, 3), "figures": status and status.get("figures"),
            "page_layout_ms": status and status.get("layout_ms"),
            "page_first_ms": status and status.get("first_ms"),
            "page_ready_ms": status and status.get("ready_ms"),
            "series": len(status["series"]) if status else 0, "scroll": scroll, "problems": problems}, problems


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("chromium")
    ap.add_argument("profile")
    ap.add_argument("reports", nargs="+", help="REPORT.html or REPORT.html:MIN_FIGURES")
    ap.add_argument("--screenshot", help="PNG of the first report")
    ap.add_argument("--max-open-s", type=float, default=0)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--shot-height", type=int, default=16000, help="screenshot height cap (px)")
    ap.add_argument("--timeout-s", type=float, default=60)
    ap.add_argument("--scroll-to", help="figure id: also measure scroll-to-drawn latency of that figure")
    a = ap.parse_args()
    if os.listdir(a.profile):
        sys.exit(f"profile dir {a.profile} is not empty")
    proc = subprocess.Popen([a.chromium] + FLAGS + [f"--user-data-dir={a.profile}", "--remote-debugging-port=0",
                                                    f"--window-size={a.width},1000", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    failed = False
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
        for i, r in enumerate(a.reports):
            path, _, n = r.rpartition(":") if re.search(r":\d+$", r) else (r, "", "0")
            result, problems = check_one(ws, a, path, int(n), a.screenshot if i == 0 else None)
            print(json.dumps(result))
            failed = failed or bool(problems)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
