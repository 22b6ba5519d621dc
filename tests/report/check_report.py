#!/usr/bin/env python3
"""Open sinsid HTML reports in headless Chromium through Selenium (Debian's
python3-selenium with chromium-driver) and check them, printing included.

Per report, fails (exit 1) on: any console error or exception (browser log,
and the errors the page records itself), any request that is not the file
itself (or data:/blob:; CDP Network events from the performance log), a
figure missing from the page or without content (chart canvas or table
rows), an empty series, no "done" status within the time limit, a decoder
that did not use the worker. Figures are drawn lazily when scrolled into
view: the open time is navigation start to the first viewport drawn (wall
clock); then every figure is forced (window.sinsidRenderAll()) and checked.

Printing: the report is opened again and printed at once after its load
event with Page.printToPDF and the parameters of `chromium --headless
--print-to-pdf` (components/headless/command_handler/headless_command.js),
which is what that command does. The page draws every figure in its
'beforeprint' handler; checked: a PDF came back, the page's print record
(status.print) says every figure had content and no placeholder was left at
print time, the DOM after printing has no "Drawing..." / "Decoding..." and a
canvas or table per figure, and (when pdf_text.py can read the PDF's text)
the PDF holds every figure caption and no placeholder.
--cli-print PDF: also runs the plain QA command line on the first report
(a separate chromium process, no WebDriver) and checks its PDF the same way;
--check-pdf PDF: checks a PDF of the first report printed elsewhere (the
test runs the QA command line itself, in parallel with its other steps).

usage: check_report.py CHROMIUM PROFILE_DIR REPORT.html[:MIN_FIGURES]... [--screenshot PNG]
       [--shot-height H] [--max-open-s S] [--width W] [--timeout-s S] [--scroll-to FIGURE]
       [--chromedriver PATH] [--no-print] [--pdf-dir DIR] [--cli-print PDF] [--check-pdf PDF]
Several reports are checked one after the other in one browser (one start-up);
--screenshot is of the first one. Prints one JSON line per report (times,
status, print). Exit 1 if any report has a problem.
"""
import argparse, base64, json, os, re, shutil, subprocess, sys, tempfile, time
import unicodedata

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pdf_text import pdf_text  # noqa: E402

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"]
# Page.printToPDF as `chromium --headless --print-to-pdf` calls it.
PRINT_PARAMS = {"displayHeaderFooter": True, "generateTaggedPDF": True, "printBackground": True,
                "preferCSSPageSize": True}
PLACEHOLDERS = ("Drawing...", "Decoding the full-rate signal")
STATUS_JS = "return (document.getElementById('sinsid-status')||{}).textContent || ''"
# Figures in the DOM, those with content, placeholders left, and the captions.
DOM_JS = """
const f = [...document.querySelectorAll('figure[data-figure]')];
return {n: f.length,
        with_content: f.filter((e) => e.querySelector('canvas') || e.querySelector('table tbody tr')).length,
        pending: document.querySelectorAll('p.pending').length,
        placeholder_text: %s.filter((t) => document.body.innerText.includes(t)),
        captions: f.map((e) => (e.querySelector('figcaption') || {}).textContent || ''),
        title: (document.querySelector('h1') || {}).textContent || '',
        ylabels: JSON.parse(document.getElementById('sinsid-data').textContent).figures
          .filter((g) => ['time', 'xy', 'bars'].includes(g.type) && g.ylabel).map((g) => g.ylabel)};
""" % json.dumps(PLACEHOLDERS)


def squash(s):
    """Text without white space (line breaks of the PDF), ligatures undone."""
    return re.sub(r"\s+", "", unicodedata.normalize("NFKC", s))


def check_pdf(pdf, dom, what):
    """Problems of a printed PDF given the DOM state (captions) it was printed from."""
    problems = []
    if not pdf.startswith(b"%PDF-") or len(pdf) < 20000:
        return [f"{what}: not a PDF or trivially small ({len(pdf)} bytes)"]
    text = pdf_text(pdf)
    flat = squash(text)
    if not dom["title"] or squash(dom["title"]) not in flat:
        print(f"note: {what}: PDF text not readable by pdf_text.py; checked in the DOM only", file=sys.stderr)
        return problems
    for p in PLACEHOLDERS:
        if squash(p) in flat:
            problems.append(f"{what}: placeholder '{p}' printed")
    missing = [c for c in dom["captions"] if squash(c)[:60] not in flat]
    if missing:
        problems.append(f"{what}: {len(missing)} figure captions not in the PDF, e.g. {missing[:3]}")
    # The y axis labels are drawn on the plots' canvases: in the PDF only if the
    # plots were drawn (a long label is clipped by the plot height: its start).
    missing = [y for y in dom["ylabels"] if squash(y)[:12] not in flat]
    if missing:
        problems.append(f"{what}: {len(missing)} of {len(dom['ylabels'])} plots without their axis label in the PDF "
                        f"(not drawn?), e.g. {missing[:3]}")
    return problems


def check_dom_printed(dom, expected, what):
    problems = []
    if dom["n"] != expected or dom["with_content"] < dom["n"]:
        problems.append(f"{what}: DOM has {dom['n']} figures, {dom['with_content']} with content, expected {expected}")
    if dom["pending"] or dom["placeholder_text"]:
        problems.append(f"{what}: {dom['pending']} placeholders left {dom['placeholder_text']}")
    return problems


class Checker:
    def __init__(self, a):
        self.a = a
        o = webdriver.ChromeOptions()
        o.binary_location = a.chromium
        for f in FLAGS + [f"--user-data-dir={os.path.abspath(a.profile)}", f"--window-size={a.width},1000"]:
            o.add_argument(f)
        o.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
        o.page_load_strategy = "normal"  # driver.get returns after the load event
        # An explicit driver: Selenium Manager is not run (it would try to download one).
        self.d = webdriver.Chrome(service=Service(executable_path=a.chromedriver), options=o)
        self.d.set_script_timeout(a.timeout_s)
        self.d.set_page_load_timeout(a.timeout_s)

    def quit(self):
        self.d.quit()

    def status(self):
        txt = self.d.execute_script(STATUS_JS)
        return json.loads(txt) if txt else None

    def drain_logs(self):
        return self.d.get_log("browser"), self.d.get_log("performance")

    def log_problems(self, url):
        problems = []
        browser, perf = self.drain_logs()
        for e in browser:
            if e.get("level") == "SEVERE":
                problems.append("console error: " + e.get("message", "")[:500])
        for e in perf:
            m = json.loads(e["message"])["message"]
            if m.get("method") == "Network.requestWillBeSent":
                # Chromium's own pages (the print header/footer template) are not the report's.
                if m["params"].get("documentURL", "").startswith("chrome://"):
                    continue
                u = m["params"].get("request", {}).get("url", "")
                # data: and blob: (the decoder worker, built in memory) never leave the file.
                if u != url and not u.startswith("data:") and not u.startswith("blob:"):
                    problems.append("request leaving the file: " + u)
        return problems

    def poll(self, t0, key):
        status = None
        while time.time() - t0 < self.a.timeout_s:
            status = self.status()
            if status and (status.get(key) or status.get("errors")):
                return status, True
            time.sleep(0.02)
        return status, False

    def check_one(self, report, min_figures, screenshot, pdf_path, via_button=False):
        a, d = self.a, self.d
        url = "file://" + os.path.abspath(report)
        self.drain_logs()
        # Open time: navigation start to the first viewport drawn (the figures
        # further down are decoded and drawn when scrolled to).
        t0 = time.time()
        d.get(url)
        status, ok = self.poll(t0, "visible")
        open_s = time.time() - t0 if ok else None
        # Optional: latency of a lazily drawn figure when the reader scrolls to it.
        scroll = None
        if a.scroll_to and status and status.get("visible"):
            ts = time.time()
            d.execute_script(f"document.getElementById('fig-{a.scroll_to}').scrollIntoView()")
            while time.time() - ts < a.timeout_s:
                st = self.status()
                if a.scroll_to in st.get("figure_total_ms", {}):
                    scroll = {"figure": a.scroll_to, "drawn_s": round(time.time() - ts, 3),
                              "page_ms": st["figure_total_ms"][a.scroll_to]}
                    break
                time.sleep(0.02)
        # Then every figure, forced (as scrolling through the whole page would):
        # sinsidRenderAll(), or for the first report the page's Print button
        # (draws every figure, then calls window.print(), stubbed here).
        t1 = time.time()
        button = None
        if status and status.get("visible") and not status.get("errors"):
            if via_button:
                d.execute_script("window.__sinsidPrinted = 0; window.print = () => { window.__sinsidPrinted++; };"
                                 "document.getElementById('print-button').click(); return 0;")
            else:
                d.execute_script("window.sinsidRenderAll(); return 0;")
            status, _ = self.poll(t0, "done")
            if via_button:
                while time.time() - t0 < a.timeout_s and not d.execute_script("return window.__sinsidPrinted"):
                    time.sleep(0.02)
                button = d.execute_script("return window.__sinsidPrinted")
        all_s = time.time() - t0
        force_s = time.time() - t1
        problems = self.log_problems(url)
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
            if via_button and button != 1:
                problems.append(f"Print button: window.print() called {button} times after drawing (expected once)")
            # Every figure has drawn content: a chart canvas or a table with rows.
            problems += check_dom_printed(d.execute_script(DOM_JS), status["expected"],
                                          "after the Print button" if via_button else "after sinsidRenderAll")
            if a.max_open_s and (open_s is None or open_s > a.max_open_s):
                problems.append(f"open time {open_s} s exceeds {a.max_open_s} s")
        if screenshot and status and status.get("done"):
            h = d.execute_script("return document.documentElement.scrollHeight")
            hh = min(int(h), a.shot_height)
            d.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                              {"width": a.width, "height": hh, "deviceScaleFactor": 1, "mobile": False})
            time.sleep(0.5)
            shot = d.execute_cdp_cmd("Page.captureScreenshot", {
                "format": "png", "captureBeyondViewport": True,
                "clip": {"x": 0, "y": 0, "width": a.width, "height": hh, "scale": 1}})
            with open(screenshot, "wb") as f:
                f.write(base64.b64decode(shot["data"]))
            d.execute_cdp_cmd("Emulation.clearDeviceMetricsOverride", {})
        expected = status.get("expected") if status else None
        pr = None
        if not a.no_print:
            pr = self.print_fresh(url, expected, pdf_path)
            problems += pr.pop("problems")
        return {"report": report, "open_s": open_s and round(open_s, 3), "all_s": round(all_s, 3),
                "force_all_s": round(force_s, 3), "figures": status and status.get("figures"),
                "page_layout_ms": status and status.get("layout_ms"),
                "page_first_ms": status and status.get("first_ms"),
                "page_ready_ms": status and status.get("ready_ms"),
                "series": len(status["series"]) if status else 0, "scroll": scroll, "print_button": button, "print": pr,
                "problems": problems}, problems

    def print_fresh(self, url, expected, pdf_path):
        """Open the report again and print it right after its load event, as
        `chromium --headless --print-to-pdf` does (nothing scrolled, at most
        the first figures drawn): every figure must be in the printout."""
        d = self.d
        problems = []
        self.drain_logs()
        t0 = time.time()
        d.get(url)
        load_s = time.time() - t0
        before = self.status() or {}
        pdf = base64.b64decode(d.execute_cdp_cmd("Page.printToPDF", dict(PRINT_PARAMS))["data"])
        print_s = time.time() - t0 - load_s
        if pdf_path:
            with open(pdf_path, "wb") as f:
                f.write(pdf)
        status = self.status() or {}
        dom = d.execute_script(DOM_JS)
        problems += self.log_problems(url)
        problems += ["print: " + e for e in status.get("errors", [])]
        p = status.get("print")
        if not p:
            problems.append("print: the page recorded no print (no 'beforeprint' handled)")
        else:
            if p.get("without_content") or p.get("pending"):
                problems.append(f"print: at print time {p.get('pending')} placeholders left, "
                                f"figures without content {p.get('without_content')}")
            if expected is not None and p.get("figures") != expected:
                problems.append(f"print: {p.get('figures')} figures at print time, expected {expected}")
        if not status.get("done"):
            problems.append("print: not every figure drawn after printing")
        if expected is not None:
            problems += check_dom_printed(dom, expected, "print")
        problems += check_pdf(pdf, dom, "print")
        return {"load_s": round(load_s, 3), "print_s": round(print_s, 3), "pdf_bytes": len(pdf),
                "drawn_at_load": before.get("figures"), "page": p, "problems": problems}


def cli_print(a, report, pdf_path, dom):
    """The QA command line: `chromium --headless --no-sandbox --disable-gpu
    --print-to-pdf=OUT file:///...report.html` (own temporary profile)."""
    problems = []
    url = "file://" + os.path.abspath(report)
    if os.path.exists(pdf_path):
        os.remove(pdf_path)
    prof = tempfile.mkdtemp(prefix="sinsid-print-")
    t0 = time.time()
    try:
        r = subprocess.run([a.chromium, "--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={prof}",
                            f"--print-to-pdf={pdf_path}", url], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True, timeout=a.timeout_s)
        out = r.stdout
        if r.returncode != 0:
            problems.append(f"cli print: chromium exit {r.returncode}: {out[-500:]}")
    except subprocess.TimeoutExpired:
        problems.append(f"cli print: chromium did not finish within {a.timeout_s} s")
    finally:
        shutil.rmtree(prof, ignore_errors=True)
    dt = time.time() - t0
    if not os.path.exists(pdf_path):
        problems.append("cli print: no PDF written")
        return {"cli_print_s": round(dt, 3), "pdf_bytes": 0, "problems": problems}
    pdf = open(pdf_path, "rb").read()
    problems += check_pdf(pdf, dom, "cli print")
    return {"cli_print_s": round(dt, 3), "pdf": pdf_path, "pdf_bytes": len(pdf), "problems": problems}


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
    ap.add_argument("--chromedriver", default=shutil.which("chromedriver") or "/usr/bin/chromedriver")
    ap.add_argument("--no-print", action="store_true", help="skip the print to PDF (open-time measurements)")
    ap.add_argument("--pdf-dir", help="keep the PDF printed of each report here (NAME.pdf)")
    ap.add_argument("--cli-print", metavar="PDF", help="also print the first report with the plain chromium command line")
    ap.add_argument("--check-pdf", metavar="PDF", help="a PDF of the first report printed elsewhere (the QA command "
                    "line run by report_browser.sh): check it like the others")
    a = ap.parse_args()
    # An existing driver, or Selenium would fall back to Selenium Manager (a download).
    if not (a.chromedriver and os.path.isfile(a.chromedriver) and os.access(a.chromedriver, os.X_OK)):
        sys.exit(f"chromedriver not found ({a.chromedriver}): apt-get install chromium-driver, or --chromedriver PATH")
    os.makedirs(a.profile, exist_ok=True)
    if os.listdir(a.profile):
        sys.exit(f"profile dir {a.profile} is not empty")
    failed = False
    first_dom = None
    reports = []
    for r in a.reports:
        path, _, n = r.rpartition(":") if re.search(r":\d+$", r) else (r, "", "0")
        reports.append((path, int(n)))
    c = Checker(a)
    try:
        for i, (path, n) in enumerate(reports):
            pdf_path = None
            if a.pdf_dir:
                os.makedirs(a.pdf_dir, exist_ok=True)
                pdf_path = os.path.join(a.pdf_dir, f"{i + 1}-{os.path.splitext(os.path.basename(path))[0]}.pdf")
            result, problems = c.check_one(path, n, a.screenshot if i == 0 else None, pdf_path, via_button=i == 0)
            if i == 0:
                first_dom = c.d.execute_script(DOM_JS)
            print(json.dumps(result), flush=True)
            failed = failed or bool(problems)
    finally:
        c.quit()
    if a.check_pdf:
        pdf = open(a.check_pdf, "rb").read() if os.path.exists(a.check_pdf) else b""
        problems = check_pdf(pdf, first_dom, "printed PDF " + a.check_pdf)
        print(json.dumps({"pdf": a.check_pdf, "pdf_bytes": len(pdf), "problems": problems}), flush=True)
        failed = failed or bool(problems)
    if a.cli_print:
        result = cli_print(a, reports[0][0], a.cli_print, first_dom)
        print(json.dumps(result), flush=True)
        failed = failed or bool(result["problems"])
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
