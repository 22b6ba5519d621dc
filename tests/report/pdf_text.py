#!/usr/bin/env python3
"""Text of a PDF written by Chromium (Page.printToPDF / --print-to-pdf), python3
stdlib only (no poppler): inflates the content streams, maps the hex glyph
strings through the fonts' ToUnicode CMaps. Enough for the report test to ask
"is a placeholder left in the printout, is every figure caption in it"; not a
general PDF reader (no object streams, no encryption). Returns "" when it
finds no text it can map (the caller then skips its PDF text checks).

usage: pdf_text.py FILE.pdf   (prints the text)
"""
import re
import sys
import unicodedata
import zlib


def _stream(body):
    m = re.search(rb"stream\r?\n(.*)endstream", body, re.S)
    if not m:
        return None
    s = m.group(1)
    if b"/FlateDecode" in body:
        try:
            return zlib.decompressobj().decompress(s)
        except zlib.error:
            return None
    return s


def pdf_text(data):
    objs = {int(m.group(1)): m.group(2) for m in re.finditer(rb"(\d+) 0 obj(.*?)endobj", data, re.S)}
    # font object -> glyph code -> text, from its ToUnicode CMap
    fonts = {}
    for num, body in objs.items():
        m = re.search(rb"/ToUnicode (\d+) 0 R", body)
        if not m or int(m.group(1)) not in objs:
            continue
        cmap = _stream(objs[int(m.group(1))]) or b""
        mp = {}
        for blk in re.findall(rb"beginbfchar(.*?)endbfchar", cmap, re.S):
            for a, u in re.findall(rb"<([0-9A-Fa-f]+)>\s*<([0-9A-Fa-f]+)>", blk):
                mp[int(a, 16)] = bytes.fromhex(u.decode()).decode("utf-16-be", "replace")
        for blk in re.findall(rb"beginbfrange(.*?)endbfrange", cmap, re.S):
            for a, b, u in re.findall(rb"<([0-9A-Fa-f]+)>\s*<([0-9A-Fa-f]+)>\s*<([0-9A-Fa-f]+)>", blk):
                for k in range(int(a, 16), int(b, 16) + 1):
                    mp[k] = chr(int(u, 16) + k - int(a, 16))
        fonts[num] = mp
    # resource name (/F1) -> font object, over all resource dictionaries
    names = {}
    for body in objs.values():
        for fm in re.finditer(rb"/Font\s*<<(.*?)>>", body, re.S):
            for name, num in re.findall(rb"/(\w+) (\d+) 0 R", fm.group(1)):
                if int(num) in fonts:
                    names[name] = fonts[int(num)]
    every = {}
    for mp in fonts.values():
        every.update(mp)
    out = []
    for body in objs.values():
        if re.search(rb"/Subtype\s*/Image", body):
            continue
        s = _stream(body)
        if not s or b"Tf" not in s:
            continue
        for m in re.finditer(rb"/(\w+) [\d.]+ Tf(.*?)(?=/\w+ [\d.]+ Tf|$)", s, re.S):
            mp = names.get(m.group(1), every)
            for h in re.findall(rb"<([0-9A-Fa-f]+)>", m.group(2)):
                h = h.decode()
                out.append("".join(mp.get(int(h[i:i + 4], 16), "") for i in range(0, len(h) - 3, 4)))
            out.append(" ")
    return unicodedata.normalize("NFKC", "".join(out)).strip()


if __name__ == "__main__":
    print(pdf_text(open(sys.argv[1], "rb").read()))
