#!/usr/bin/env python3
"""Regenerates the malformed-file corpus in this folder (deterministic).

Each file is a small input with one defect; tests/io/test_malformed.cpp holds
the table of expected error substrings (file, line, field). Also used as the
seed corpus of the fuzz targets (scripts/fuzz-smoke.sh). Not generated here:
npy_fuzz_crash_shape.npy, a crash input found by fuzz_npy (kept as a regression
test in tests/io/test_import_formats.cpp)."""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def w(name, data, mode="w"):
    p = os.path.join(HERE, name)
    os.makedirs(os.path.dirname(p), exist_ok=True)
    with open(p, mode + ("b" if isinstance(data, bytes) else ""), **({} if isinstance(data, bytes) else {"newline": ""})) as f:
        f.write(data)


IMU_OK = ["100.000 1e-5 2e-5 3e-5 0.01 0.02 -0.049", "100.005 1e-5 2e-5 3e-5 0.01 0.02 -0.049",
          "100.010 1e-5 2e-5 3e-5 0.01 0.02 -0.049", "100.015 1e-5 2e-5 3e-5 0.01 0.02 -0.049"]


def imu(bad_line_no, bad):
    lines = list(IMU_OK)
    lines[bad_line_no - 1] = bad
    return "\n".join(lines) + "\n"


# ---- KF-GINS IMU
w("kfg_imu_truncated.txt", imu(3, "100.010 1e-5 2e-5 3e-5 0.01 0.02"))
w("kfg_imu_extra_column.txt", imu(2, "100.005 1e-5 2e-5 3e-5 0.01 0.02 -0.049 7"))
w("kfg_imu_nan.txt", imu(2, "100.005 1e-5 nan 3e-5 0.01 0.02 -0.049"))
w("kfg_imu_inf.txt", imu(4, "100.015 1e-5 2e-5 3e-5 -inf 0.02 -0.049"))
w("kfg_imu_text.txt", imu(3, "100.010 1e-5 2e-5 abc 0.01 0.02 -0.049"))
w("kfg_imu_time_backwards.txt", imu(3, "100.001 1e-5 2e-5 3e-5 0.01 0.02 -0.049"))
w("kfg_imu_duplicate_time.txt", imu(3, "100.005 1e-5 2e-5 3e-5 0.01 0.02 -0.049"))
w("kfg_imu_absurd_gyro.txt", imu(2, "100.005 1.0 2e-5 3e-5 0.01 0.02 -0.049"))
w("kfg_imu_absurd_accel.txt", imu(2, "100.005 1e-5 2e-5 3e-5 0.01 0.02 -9.0"))
w("kfg_imu_empty.txt", "")
w("kfg_imu_blank_lines.txt", "\n   \n\t\n")
w("kfg_imu_crlf_bad.txt", "\r\n".join(IMU_OK[:2] + ["100.010 1e-5 2e-5 3e-5 0.01 0.02 0x1F"] + IMU_OK[3:]) + "\r\n")
w("kfg_imu_crlf_ok.txt", "\r\n".join(IMU_OK) + "\r\n")
w("kfg_imu_binary.bin", bytes((i * 37 + 128) % 256 for i in range(200) if (i * 37 + 128) % 256 not in (10, 13)))
w("kfg_imu_no_final_newline.txt", "\n".join(IMU_OK[:3]) + "\n100.015 1e-5 2e-5")

# ---- KF-GINS GNSS
G13 = "100.0 30.5 114.25 20.0 0.1 0.2 0.3 1.0 2.0 3.0 0.01 0.02 0.03"
G13b = "101.0 30.5 114.25 20.0 0.1 0.2 0.3 1.0 2.0 3.0 0.01 0.02 0.03"
w("kfg_gnss_lat91.txt", G13 + "\n101.0 91.0 114.25 20.0 0.1 0.2 0.3 1.0 2.0 3.0 0.01 0.02 0.03\n")
w("kfg_gnss_negative_std.txt", G13 + "\n101.0 30.5 114.25 20.0 -0.5 0.2 0.3 1.0 2.0 3.0 0.01 0.02 0.03\n")
w("kfg_gnss_mixed_columns.txt", G13 + "\n101.0 30.5 114.25 20.0 0.1 0.2 0.3\n")
w("kfg_gnss_height_absurd.txt", G13 + "\n101.0 30.5 114.25 2e6 0.1 0.2 0.3 1.0 2.0 3.0 0.01 0.02 0.03\n")
w("kfg_gnss_velocity_absurd.txt", G13 + "\n101.0 30.5 114.25 20.0 0.1 0.2 0.3 5000 2.0 3.0 0.01 0.02 0.03\n")
w("kfg_gnss_eight_columns.txt", "100.0 30.5 114.25 20.0 0.1 0.2 0.3 9\n" + G13b + "\n")

# ---- RTKLIB .pos
HDR = ("%  GPST            latitude(deg) longitude(deg) height(m) Q  ns sdn(m) sde(m) sdu(m) sdne(m) sdeu(m) sdun(m) "
       "age(s) ratio vn(m/s) ve(m/s) vu(m/s) sdvn sdve sdvu sdvne sdveu sdvun\n")
P1 = "2025/08/28 17:30:39.749 40.0966916 -105.1471665 1601.435 1 25 0.0099 0.0099 0.01 0 0 0 0 0 0.001 -0.002 0.027 0.049 0.049 0.049 0 0 0\n"
P2 = "2025/08/28 17:30:39.999 40.0966916 -105.1471665 1601.435 1 25 0.0099 0.0099 0.01 0 0 0 0 0 0.005 0.000 0.022 0.049 0.049 0.049 0 0 0\n"
w("pos_no_header.pos", P1 + P2)
w("pos_header_only.pos", "% program   : RTKLIB ver.demo5\n" + HDR)
w("pos_truncated_line.pos", HDR + P1 + P2[:60] + "\n")
w("pos_bad_q.pos", HDR + P1 + P2.replace(" 1 25 ", " 9 25 "))
w("pos_utc.pos", HDR.replace("GPST", "UTC ") + P1)
w("pos_bad_date.pos", HDR + P1 + P2.replace("2025/08/28", "2025/13/28"))
w("pos_ecef.pos", "%  GPST            x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   sdy(m)   sdz(m)\n" + P1)
w("pos_time_backwards.pos", HDR + P2 + P1)
w("pos_nan_height.pos", HDR + P1 + P2.replace("1601.435", "nan"))

# ---- gnss-ins-sim folders
def sim(folder, skip=(), override=None):
    files = {
        "time.csv": "time (sec)\n0.00\n0.01\n0.02\n0.03\n",
        "gyro-0.csv": "gyro_x (deg/s),gyro_y (deg/s),gyro_z (deg/s)\n1,0,0\n2,0,0\n3,0,0\n4,0,0\n",
        "accel-0.csv": "accel_x (m/s^2),accel_y (m/s^2),accel_z (m/s^2)\n0,0,-9.8\n0,0,-9.8\n0,0,-9.8\n0,0,-9.8\n",
        "gps_time.csv": "gps_time (sec)\n0\n1\n2\n",
        "gps-0.csv": "gps_lat (deg),gps_lon (deg),gps_alt (m),gps_vN (m/s),gps_vE (m/s),gps_vD (m/s)\n"
                     + "55.75,37.62,150,1,2,3\n" * 3,
        "gps_visibility.csv": "gps_visibility ()\n1\n0\n1\n",
    }
    files.update(override or {})
    for k, v in files.items():
        if k not in skip:
            w(os.path.join(folder, k), v)


sim("gis_missing_visibility", skip=("gps_visibility.csv",))
sim("gis_rowcount", override={"gyro-0.csv": "gyro_x (deg/s),gyro_y (deg/s),gyro_z (deg/s)\n1,0,0\n2,0,0\n3,0,0\n"})
sim("gis_bad_header", override={"gyro-0.csv": "gyro_x (rad/s),gyro_y (rad/s),gyro_z (rad/s)\n1,0,0\n2,0,0\n3,0,0\n4,0,0\n"})
sim("gis_header_only", override={"accel-0.csv": "accel_x (m/s^2),accel_y (m/s^2),accel_z (m/s^2)\n"})
sim("gis_bad_visibility", override={"gps_visibility.csv": "gps_visibility ()\n1\n2\n1\n"})
sim("gis_bad_meta", override={"truth/meta.json": '{"gps_err": {"stdp": [1, 1, 2], '})
sim("gis_meta_negative_sigma", override={"truth/meta.json": '{"gps_err": {"stdp": [1, -1, 2], "stdv": [0.1, 0.1, 0.1]}}'})
sim("gis_missing_header", override={"time.csv": "0.00\n0.01\n0.02\n0.03\n"})
sim("gis_absurd_accel", override={"accel-0.csv": "accel_x (m/s^2),accel_y (m/s^2),accel_z (m/s^2)\n0,0,-9.8\n0,0,-9.8\n0,0,-900\n0,0,-9.8\n"})

# ---- CSV mappings / data / time tags
GOOD_MAP = ('{"delimiter": ",", "columns": 7, "time": {"column": 6, "unit": "ms", "tag": "auto"},\n'
            ' "imu": {"accel": {"columns": [0, 1, 2], "unit": "g"}, "gyro": {"columns": [3, 4, 5], "unit": "deg/s"}}}\n')
w("csv_tag.json", GOOD_MAP)
DATA = "".join(f"-0.017,-0.007,1.011,0.038,-0.160,0.160,{3326345 + 6 * i}\n" for i in range(6))
w("csv_rtkimu_truncated_first.csv", "0.007,1.011,0.038,-0.160,0.160,3326339\n" + DATA)


def tag(start=1756402240, frac=0.961, recs=((0, 0), (30, 100)), magic=b"TIMETAG RTKLIB demo5"):
    b = magic.ljust(60, b"\0")[:60] + struct.pack("<IId", 705026197, start, frac)
    for t, o in recs:
        b += struct.pack("<II", t, o)
    return b


w("csv_rtkimu_truncated_first.csv.tag", tag())
w("csv_tag_bad_header.csv", DATA)
w("csv_tag_bad_header.csv.tag", tag(magic=b"GARBAGE HEADER"))
w("csv_tag_truncated.csv", DATA)
w("csv_tag_truncated.csv.tag", tag()[:-3])
w("csv_tag_short.csv", DATA)
w("csv_tag_short.csv.tag", tag()[:40])
w("csv_tag_wrong_span.csv", DATA)
w("csv_tag_wrong_span.csv.tag", tag(recs=((0, 0), (90000, 100))))
w("csv_tag_missing.csv", DATA)  # no .tag beside it
w("csv_bad_key.json", GOOD_MAP.replace('"delimiter"', '"delimeter"'))
w("csv_unknown_unit.json", GOOD_MAP.replace('"deg/s"', '"deg/min"'))
w("csv_bad_json.json", GOOD_MAP[:-10])
w("csv_named_columns.json", '{"header": true, "time": {"column": "t", "unit": "s"},'
  ' "imu": {"gyro": {"columns": ["gx", "gy", "gz"], "unit": "rad/s"}}}\n')
w("csv_missing_column.csv", "t,gx,gy,gq\n0.0,0,0,0\n0.01,0,0,0\n")
w("csv_header_only.csv", "t,gx,gy,gz\n")
w("csv_time_backwards.csv", "t,gx,gy,gz\n0.00,0,0,0\n0.01,0,0,0\n0.005,0,0,0\n")

# ---- comma2k19 segment with a broken .npy
def npy(shape, data, fortran=False, descr="<f8"):
    h = "{'descr': '%s', 'fortran_order': %s, 'shape': %s, }" % (descr, "True" if fortran else "False", shape)
    h = h + " " * ((64 - (10 + len(h) + 1) % 64) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h.encode() + struct.pack("<%dd" % len(data), *data)


base = "comma_bad_npy/processed_log/IMU/"
w(base + "accelerometer/t", npy("(3,)", [0.0, 0.01, 0.02]))
w(base + "accelerometer/value", npy("(3, 3)", [0.0] * 8))  # one value short
w(base + "gyro_uncalibrated/t", npy("(3,)", [0.0, 0.01, 0.02]))
w(base + "gyro_uncalibrated/value", npy("(3, 3)", [0.0] * 9))
base = "comma_bad_dtype/processed_log/IMU/"
w(base + "accelerometer/t", npy("(3,)", [0.0, 0.01, 0.02]))
w(base + "accelerometer/value", b"\x93NUMPY\x01\x00" + struct.pack("<H", 54) + b"{'descr': '>i4', 'fortran_order': False, 'shape': (3,), }\n"[:54])
