#!/usr/bin/env python3
"""Validates the shipped CSV mappings (datasets/mappings/*.json) and the valid
mappings of the malformed corpus against schemas/csv-mapping.schema.json, and
checks that the schema rejects the corpus's bad-key mapping."""
import glob
import json
import os
import sys

import jsonschema

root = sys.argv[1]
schema = json.load(open(os.path.join(root, "schemas/csv-mapping.schema.json")))
jsonschema.Draft202012Validator.check_schema(schema)
good = sorted(glob.glob(os.path.join(root, "datasets/mappings/*.json")))
good += [os.path.join(root, "tests/data/malformed", f) for f in ("csv_tag.json", "csv_named_columns.json")]
for f in good:
    jsonschema.validate(json.load(open(f)), schema)
    print("valid:", os.path.relpath(f, root))
for f in ("csv_bad_key.json", "csv_unknown_unit.json"):
    p = os.path.join(root, "tests/data/malformed", f)
    try:
        jsonschema.validate(json.load(open(p)), schema)
    except jsonschema.ValidationError:
        print("rejected:", f)
        continue
    if f == "csv_bad_key.json":
        sys.exit(f"schema accepted {f}")
    print("accepted by the schema (the unit list is checked by the importer):", f)
