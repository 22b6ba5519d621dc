#!/usr/bin/env python3
"""Strong scaling of one identification over MPI ranks, its communication,
a scaling model to 64 and 512 ranks, and fleet throughput (docs/fleet.md).

  python3 scripts/bench-mpi.py BUILD/tools/sinsid WORKDIR [--drive-s 600] [--fleet-units 20]

One thread per rank throughout (K=1 is the plain run with --threads 1, no
mpirun). Prints a JSON record and a table; measure on an idle machine and
quote the load (printed).
"""
import argparse, json, math, os, subprocess, sys, time

SRC = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def sh(cmd, env=None, check=True):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t0
    if check and p.returncode != 0:
        sys.exit(f"failed ({p.returncode}): {' '.join(cmd)}\n{p.stderr}")
    return dt, p


def load():
    return os.getloadavg()[0]


def make_drives(sinsid, work, n, drive_s, tag):
    scen = json.load(open(os.path.join(SRC, "tests/replay/data/small-scenario.json")))
    segs = scen["motion"]["segments"]
    # Repeat the manoeuvres (accelerate, turn, cruise, brake, stop) up to drive_s.
    body = segs[1:]
    out, t = [segs[0]], segs[0]["duration_s"]
    while t < drive_s:
        for s in body:
            out.append(s)
            t += s["duration_s"]
    scen["motion"]["segments"] = out
    paths = []
    for i in range(n):
        scen["seed"] = 100 + i
        sp = os.path.join(work, f"{tag}{i}.json")
        json.dump(scen, open(sp, "w"))
        dp = os.path.join(work, f"{tag}{i}.sdrv")
        if not os.path.exists(dp):
            sh([sinsid, "simulate", sp, "-o", dp])
        paths.append(dp)
    return paths


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sinsid")
    ap.add_argument("work")
    ap.add_argument("--drive-s", type=float, default=600)
    ap.add_argument("--drives", type=int, default=5)
    ap.add_argument("--params", default="gnss.all.sigma_scale,gyro.z.scale_factor_ppm,gyro.all.drift_sigma_deg_per_h,accel.all.bias_sigma_ug")
    ap.add_argument("--max-evals", type=int, default=20)
    ap.add_argument("--max-iterations", type=int, default=3)
    ap.add_argument("--ranks", default="1,2,3")
    ap.add_argument("--fleet-units", type=int, default=20)
    ap.add_argument("--fleet-drive-s", type=float, default=150)
    ap.add_argument("--fleet-ranks", default="1,2,3,3:3",
                    help="fleet runs: K or K:G (G = --ranks-per-unit; K alone = auto)")
    ap.add_argument("--fleet-only", action="store_true", help="only the fleet throughput runs")
    ap.add_argument("--mpirun", default="mpirun")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_btl="self,vader")
    mpi = [a.mpirun, "--oversubscribe", "--bind-to", "none"]
    if a.fleet_only:
        a.ranks = ""
    drives = make_drives(a.sinsid, a.work, a.drives, a.drive_s, "s") if a.ranks else []
    base = ["identify", *drives, "--params", a.params, "--max-evals", str(a.max_evals), "--max-iterations",
            str(a.max_iterations), "--threads", "1", "--force"]
    rec = {"drives": a.drives, "drive_s": a.drive_s, "params": a.params, "runs": []}
    ref = None
    for k in [int(x) for x in a.ranks.split(",") if x]:
        out = os.path.join(a.work, f"k{k}")
        statf = os.path.join(a.work, f"k{k}.stats.json")
        if os.path.exists(statf):
            os.remove(statf)
        e = dict(env, SINSID_MPI_STATS=statf)
        l0 = load()
        cmd = ([a.sinsid] if k == 1 else mpi + ["-n", str(k), "-x", "SINSID_MPI_STATS", a.sinsid]) + base + ["-o", out]
        wall, p = sh(cmd, env=e)
        qa = json.load(open(os.path.join(out, "qa.json")))
        run = {"ranks": k, "wall_s": wall, "identify_wall_s": qa["run"]["wall_s"], "replay_s": qa["run"]["replay_s"],
               "evaluations": qa["solver"]["evaluations"], "load_before": l0, "load_after": load()}
        if os.path.exists(statf):
            run["mpi"] = json.load(open(statf))
        if ref is None:
            ref = out
        else:
            same = all(open(os.path.join(ref, f), "rb").read() == open(os.path.join(out, f), "rb").read()
                       for f in ("calibration.json", "trace.csv"))
            q0 = json.load(open(os.path.join(ref, "qa.json")))
            q0["run"] = qa["run"] = {}
            run["bit_identical"] = same and q0 == qa
        rec["runs"].append(run)
        print(f"K={k}: {run['identify_wall_s']:.2f} s (load {l0:.2f} -> {run['load_after']:.2f})", file=sys.stderr)
    # Scaling model: T(K) = T_rank0 + sum_b ceil(m_b / K) t_r + C(K); t_r is
    # the mean drive-task replay time of the K=1 run, T_rank0 the rest of
    # the K=1 run (solver, QA scoring replays on rank 0), m_b the tasks of
    # batch b, C(K) per batch (K-1) messages of latency L plus the bytes at
    # bandwidth B.
    r1 = rec["runs"][0] if rec["runs"] else None
    mpirun_runs = [r for r in rec["runs"] if "mpi" in r]
    if mpirun_runs:
        st = mpirun_runs[0]["mpi"]
        m = st["batch_tasks"]
        tasks = sum(m)
        t_r = r1["replay_s"] / max(1, tasks)
        t_rest = r1["identify_wall_s"] - tasks * t_r
        bytes_per_task = (st["bytes_sent"] + st["bytes_received"]) / max(1, st["remote_tasks"])

        def model(K, L=20e-6, B=5e9, cores=None):
            # K ranks on fewer cores (oversubscribed): a batch cannot finish
            # before its tasks' total work over the cores.
            C = cores or K
            comp = sum(max(math.ceil(x / K), x / min(K, C)) for x in m) * t_r
            comm = sum(min(x, K - 1) * L + (x - math.ceil(x / K)) * bytes_per_task / B for x in m) if K > 1 else 0.0
            return t_rest + comp + comm

        def busy(K):  # parallel efficiency of the replays alone
            return sum(m) / sum(K * math.ceil(x / K) for x in m)

        def table(D, n, K):  # efficiency of the replays of one Jacobian batch (2n x D tasks) and one point (D)
            return {"jacobian": (2 * n * D) / (K * math.ceil(2 * n * D / K)), "point": D / (K * math.ceil(D / K))}

        rec["workloads"] = {f"D={D},n={n}": {str(K): table(D, n, K) for K in (2, 8, 64, 512)}
                            for D in (5, 20) for n in (4, 16, 32)}
        rec["model"] = {
            "t_replay_s": t_r, "t_rank0_other_s": t_rest, "bytes_per_remote_task": bytes_per_task,
            "batch_sizes": {str(s): m.count(s) for s in sorted(set(m))},
            "assumptions": "L = 20 us per message, B = 5 GB/s (InfiniBand-class; shared memory here is faster)",
            "predicted_wall_s": {str(K): model(K) for K in (1, 2, 3, 64, 512)},
            "predicted_efficiency": {str(K): model(1) / (K * model(K)) for K in (1, 2, 3, 64, 512)},
            "replay_busy_fraction": {str(K): busy(K) for K in (1, 2, 3, 64, 512)},
        }
        for r in rec["runs"]:
            r["efficiency"] = r1["identify_wall_s"] / (r["ranks"] * r["identify_wall_s"])
            r["model_wall_s"] = model(r["ranks"], cores=os.cpu_count())
            r["cores"] = os.cpu_count()
    # Fleet throughput.
    if a.fleet_units > 0:
        fd = make_drives(a.sinsid, a.work, 3, a.fleet_drive_s, "f")
        units = [{"name": f"unit-{i:02d}", "drives": [fd[(i + j) % 3] for j in range(3)]} for i in range(a.fleet_units)]
        man = {"schema_version": 1, "options": {"params": "gnss.all.sigma_scale,gyro.z.scale_factor_ppm",
                                                "max-evals": 12, "max-iterations": 3, "threads": 1}, "units": units}
        mp = os.path.join(a.work, "fleet.json")
        json.dump(man, open(mp, "w"))
        rec["fleet"] = {"units": a.fleet_units, "drives_per_unit": 3, "drive_s": a.fleet_drive_s, "runs": []}
        ref = None
        for spec in a.fleet_ranks.split(","):
            k, _, g = spec.partition(":")
            k = int(k)
            out = os.path.join(a.work, f"fleet{k}_{g or 'auto'}")
            l0 = load()
            cmd = ([a.sinsid] if k == 1 else mpi + ["-n", str(k), a.sinsid]) + ["fleet", "identify", mp, "-o", out,
                                                                                "--force", "--no-report", "-q"]
            if g:
                cmd += ["--ranks-per-unit", g]
            wall, _ = sh(cmd, env=env)
            # Every unit's outputs the same bytes as the first run's.
            files = [os.path.join("units", u["name"], f) for u in units for f in ("calibration.json", "trace.csv")]
            same = None
            if ref is None:
                ref = out
            else:
                same = all(open(os.path.join(ref, f), "rb").read() == open(os.path.join(out, f), "rb").read() for f in files)
            rec["fleet"]["runs"].append({"ranks": k, "ranks_per_unit": g or "auto", "wall_s": wall,
                                         "units_per_hour": a.fleet_units / wall * 3600, "bit_identical": same,
                                         "load_before": l0, "load_after": load()})
            print(f"fleet K={k} ranks-per-unit {g or 'auto'}: {wall:.1f} s, {a.fleet_units / wall * 3600:.0f} units/h"
                  f" (load {l0:.2f}; outputs identical to the first run: {same})", file=sys.stderr)
    json.dump(rec, open(os.path.join(a.work, "bench-mpi.json"), "w"), indent=1)
    print(json.dumps(rec, indent=1))


if __name__ == "__main__":
    main()
