#!/usr/bin/env python3
"""Checks a running service's longer-record count on simulated wells.

For each of 30 seeded Table 1 records with a drive, the load and a crank
switch (`/v1/simulate` with `"sensors": "switch"`, 2 to 3 turns of 511
samples a turn, 5 to 9 strokes a minute), submits the record, reads the
sample count its warning names ("A longer record would narrow them enough
for a good verdict: about N samples ..."), draws the same well again with
that many samples over the same turns, and prints both verdicts, the widest
95 % half-width and the worst length error. docs/crank-angle.md, "Longer
records", quotes its summary.

    BASE=http://127.0.0.1:8080 python3 examples/longer-records.py

Standard library only; the service must be running (`cargo run --release`).
"""

import json
import os
import random
import re
import time
import urllib.request

BASE = os.environ.get("BASE", "http://127.0.0.1:8080")
TABLE_1 = {
    "crank_radius_m": 1.12,
    "link_length_m": 3.4,
    "base_length_m": 4.424,
    "height_m": 3.47,
    "rear_arm_m": 2.745,
    "front_arm_m": 3.64,
}
LENGTHS = ["link_length_m", "base_length_m", "height_m", "rear_arm_m"]
COUNT = re.compile(r"A longer record would narrow them enough for a good verdict: about (\d+) samples")


def call(path, body=None):
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(BASE + path, data=data, headers={"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=300) as answer:
        return json.loads(answer.read())


def job(seed, samples, turns, strokes_per_minute):
    """The finished job's result for the simulated record."""
    record = call(
        "/v1/simulate",
        {
            "ssp": TABLE_1,
            "samples": samples,
            "turns": turns,
            "seed": seed,
            "noise": {"beam_angle_deg": 0.05, "displacement_m": 0.005},
            "load": {"strokes_per_minute": strokes_per_minute},
            "drive": {},
            "sensors": "switch",
        },
    )
    job_id = call("/v1/jobs", record)["id"]
    while True:
        view = call("/v1/jobs/" + job_id)
        if view["status"] not in ("queued", "running"):
            break
        time.sleep(0.3)
    if view["status"] != "succeeded":
        raise SystemExit(f"record {seed}: job {job_id} {view['status']}: {view.get('error')}")
    return view["result"]


def summary(result):
    """Verdict, widest 95 % half-width (%), worst error (%), samples named."""
    widths = result["crank_angle"]["length_half_width_pct"]
    error = max(abs(result["ssp"][k] - TABLE_1[k]) / TABLE_1[k] * 100 for k in LENGTHS)
    named = [int(m.group(1)) for w in result["warnings"] for m in [COUNT.search(w)] if m]
    return result["quality"], max(widths.values()), error, (named[0] if named else None)


def main():
    rng = random.Random(1)
    told = good_after = already = 0
    worst = 0.0
    for seed in range(100, 130):
        turns = rng.choice([2, 2.5, 3])
        spm = rng.choice([5, 6, 7, 8, 9])
        quality, width, error, named = summary(job(seed, int(511 * turns), turns, spm))
        line = f"{seed}: {turns} turns, {spm} spm: {quality}, widest {width:.2f} %, worst error {error:.2f} %"
        if named is None:
            already += quality == "good"
        else:
            told += 1
            q2, w2, e2, _ = summary(job(seed, named, turns, spm))
            good_after += q2 == "good"
            worst = max(worst, e2)
            line += f" -> {named} samples: {q2}, widest {w2:.2f} %, worst error {e2:.2f} %"
        print(line, flush=True)
    print(
        f"told a count: {told} of 30, good at that count: {good_after}, worst error there {worst:.2f} %; "
        f"good already: {already}"
    )


if __name__ == "__main__":
    main()
