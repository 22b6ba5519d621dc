#!/usr/bin/env python3
"""A report.html artifact of `sinsid serve`, printed to PDF in headless
Chromium through Selenium (chromium-driver): every figure is drawn before
printing (window.sinsidRenderAll(), status "done"; no "Drawing..." left in
the DOM; a canvas or table rows in every figure), no error in the page's
status, and Page.printToPDF gives a PDF with pages.

The report comes from a `report` job of the service (its artifact
report.html, fetched through GET /v1/artifacts); the test fails naming the
artifacts when the job wrote none. Skips (exit 0, message) when Selenium
cannot start Chromium.

usage: test_report_pdf.py SINSID SRC_DIR WORK_DIR
"""
import base64
import json
import os
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import service_harness as H  # noqa: E402

SERIAL = "PDF-1"


def start_driver():
    """A headless Chromium WebDriver, or (None, reason)."""
    try:
        from selenium import webdriver
    except ImportError:
        sys.path.append("/usr/lib/python3/dist-packages")  # Debian's python3-selenium
        try:
            from selenium import webdriver
        except ImportError as e:
            return None, "selenium not importable: %s" % e
    try:
        from selenium.webdriver.chrome.service import Service
        opts = webdriver.ChromeOptions()
        for f in ("--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-dev-shm-usage",
                  "--disable-background-networking", "--window-size=1280,1000"):
            opts.add_argument(f)
        if os.path.exists("/usr/bin/chromium"):
            opts.binary_location = "/usr/bin/chromium"
        svc = Service("/usr/bin/chromedriver") if os.path.exists("/usr/bin/chromedriver") else Service()
        return webdriver.Chrome(service=svc, options=opts), None
    except Exception as e:  # noqa: BLE001 (any start-up failure is a skip)
        return None, "selenium could not start chromium: %s" % str(e).splitlines()[0][:300]


class ReportPdf(unittest.TestCase):
    driver = None

    @classmethod
    def setUpClass(cls):
        cls.data = H.fresh_dir(os.path.join(H.WORK, "data"))
        cls.drive, _ = H.small_drive()
        cls.srv = H.Server(cls.data).start()
        cls.srv.make_tokens()

    @classmethod
    def tearDownClass(cls):
        cls.srv.stop()
        if cls.driver is not None:
            cls.driver.quit()

    def report_artifact(self):
        s = self.srv.session("submitter")
        H.create_unit(s, SERIAL, {})
        did = H.upload_drive(s, self.drive, SERIAL).json()["id"]
        r = s.post("/v1/jobs", json={"kind": "report", "unit": SERIAL, "drives": [did], "options": {}})
        if r.status_code != 201:
            # docs/service.md lists the kind "report"; a server without it writes
            # the report of a replay job with options.report.
            print("note: kind report refused (%d %s); using a replay job with options.report"
                  % (r.status_code, r.text[:200]))
            r = s.post("/v1/jobs", json={"kind": "replay", "unit": SERIAL, "drives": [did], "options": {"report": True}})
        j = H.expect(r, 201).json()
        j = H.wait_job(s, j["id"], timeout=120)
        self.assertEqual(j["state"], "succeeded", j)
        html = [n for n in j["artifacts"] if n.endswith("report.html")]
        self.assertTrue(html, "report job wrote no report.html: %s" % sorted(j["artifacts"]))
        r = H.expect(s.get("/v1/artifacts/" + j["artifacts"][html[0]]), 200)
        path = os.path.join(H.WORK, "report.html")
        with open(path, "wb") as f:
            f.write(r.content)
        return path

    def test_print_pdf(self):
        path = self.report_artifact()
        driver, why = start_driver()
        if driver is None:
            print("SKIP:", why)
            return
        self.__class__.driver = driver
        driver.set_script_timeout(120)
        driver.get("file://" + path)

        def status():
            txt = driver.execute_script("return (document.getElementById('sinsid-status')||{}).textContent || ''")
            return json.loads(txt) if txt else {}

        deadline = time.monotonic() + 120
        while not status().get("visible") and not status().get("errors"):
            self.assertLess(time.monotonic(), deadline, "report never drew its first view: %s" % status())
            time.sleep(0.1)
        driver.execute_script("window.sinsidRenderAll && window.sinsidRenderAll()")
        while not status().get("done") and not status().get("errors"):
            self.assertLess(time.monotonic(), deadline, "report never finished drawing: %s" % status())
            time.sleep(0.1)
        st = status()
        self.assertEqual(st.get("errors"), [], st.get("errors"))
        self.assertEqual(st["figures"], st["expected"], st)
        self.assertGreater(st["figures"], 0)
        pending = driver.execute_script(
            "return [...document.querySelectorAll('.pending')].map((e) => e.textContent)"
            ".concat(document.body.innerText.includes('Drawing...') ? ['Drawing...'] : [])")
        self.assertEqual(pending, [], "figures not drawn before printing")
        n_fig = driver.execute_script("return document.querySelectorAll('figure[data-figure]').length")
        n_drawn = driver.execute_script(
            "return [...document.querySelectorAll('figure[data-figure]')].filter((f) => "
            "f.querySelector('canvas') || f.querySelector('table tbody tr')).length")
        self.assertEqual(n_fig, st["expected"])
        self.assertEqual(n_drawn, n_fig, "figures without a canvas or table rows")
        n_canvas = driver.execute_script("return document.querySelectorAll('figure[data-figure] canvas').length")
        self.assertGreater(n_canvas, 0)
        pdf = base64.b64decode(driver.execute_cdp_cmd("Page.printToPDF", {"printBackground": True,
                                                                         "preferCSSPageSize": True})["data"])
        out = os.path.join(H.WORK, "report.pdf")
        with open(out, "wb") as f:
            f.write(pdf)
        self.assertTrue(pdf.startswith(b"%PDF-"), pdf[:20])
        import re
        pages = len(re.findall(rb"/Type\s*/Page(?![s])", pdf))
        self.assertGreaterEqual(pages, 1)
        print("report: %d figures (%d canvases), PDF %d bytes, %d pages -> %s" % (n_fig, n_canvas, len(pdf), pages, out))


if __name__ == "__main__":
    H.main()
