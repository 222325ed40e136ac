"""A typed consumer of the Python client generated from openapi/openapi.json.

It does what an integrator's code does, through the generated models only
(no dicts): simulates a record of a unit given in metres and one given by
its API 11E letters, submits a job, polls it, reads its result, lists the
well's jobs, reads the gearbox torque of a record with its load channel,
cancels a long job and deletes them. `mypy --strict` checks it
against the generated package, so a field the document loses, or one it
calls optional though every answer carries it, fails CI here; running it
against the service checks that the models read what the service sends.

    python consumer.py BASE_URL API_KEY
"""

import sys
import time
from uuid import UUID

from bpu_ssp_client import AuthenticatedClient
from bpu_ssp_client.api.jobs import cancel_job, delete_job, get_job, list_jobs, submit_job
from bpu_ssp_client.api.operations import healthz
from bpu_ssp_client.api.tools import simulate
from bpu_ssp_client.models import (
    Api11EIn,
    ErrorBody,
    ErrorCode,
    GearboxReport,
    Job,
    JobList,
    JobOptions,
    JobRequest,
    JobStatusName,
    MinMax,
    NoiseSpec,
    PresetName,
    CounterbalanceSourceName,
    QualityName,
    SimulatedLoad,
    SimulateRequest,
    Ssp,
)

WELL = "W-CI-PY"
FINAL = (JobStatusName.SUCCEEDED, JobStatusName.FAILED, JobStatusName.CANCELLED)


def record(client: AuthenticatedClient, request: SimulateRequest) -> JobRequest:
    answer = simulate.sync_detailed(client=client, body=request)
    assert answer.status_code == 200 and isinstance(answer.parsed, JobRequest), answer.content
    return answer.parsed


def submit(client: AuthenticatedClient, body: JobRequest) -> Job:
    answer = submit_job.sync_detailed(client=client, body=body)
    assert answer.status_code == 202 and isinstance(answer.parsed, Job), answer.content
    assert answer.headers["location"] == f"/v1/jobs/{answer.parsed.id}"
    return answer.parsed


def job(client: AuthenticatedClient, id: UUID) -> Job:
    answer = get_job.sync(id=id, client=client)
    assert isinstance(answer, Job), answer
    return answer


def finished(client: AuthenticatedClient, queued: Job) -> Job:
    deadline = time.monotonic() + 60
    done = queued
    while done.status not in FINAL:
        assert time.monotonic() < deadline, "the job did not finish within 60 s"
        time.sleep(0.1)
        done = job(client, queued.id)
    return done


def main(base_url: str, key: str) -> None:
    client = AuthenticatedClient(base_url=base_url, token=key, raise_on_unexpected_status=True)
    assert healthz.sync(client=client) is not None

    # The paper's Table 1 unit in metres, and a conventional unit by its
    # API 11E letters (in), every letter given.
    table1 = Ssp(
        crank_radius_m=1.12,
        link_length_m=3.4,
        base_length_m=4.424,
        height_m=3.47,
        rear_arm_m=2.745,
        front_arm_m=3.64,
    )
    noise = NoiseSpec(beam_angle_deg=0.05, crank_angle_deg=0.2, displacement_m=0.005)
    metres = record(client, SimulateRequest(ssp=table1, samples=128, noise=noise, seed=7, well_id=WELL))
    letters = Api11EIn(a=155.0, c=111.06, p=132.01, r=42.01, h_minus_g=135.99, k=175.55, i=111.02)
    by_letters = record(client, SimulateRequest(api_11e_in=letters, samples=96, turns=1.5, seed=3))
    assert len(by_letters.cycle.beam_angle_deg) == 96

    # Submit, poll, read the result.
    metres.options = JobOptions(population=12, max_iterations=15, max_restarts=0, seed=1)
    queued = submit(client, metres)
    assert queued.status in (JobStatusName.QUEUED, JobStatusName.RUNNING)
    assert queued.result is None and queued.error is None and queued.well_id == WELL
    done = finished(client, queued)
    assert done.status == JobStatusName.SUCCEEDED, done.error
    assert done.started_at is not None and done.finished_at is not None
    result = done.result
    assert result is not None
    link: float = result.ssp.link_length_m
    front_arm: float | None = result.ssp.front_arm_m
    assert abs(link - 3.4) < 0.3 and front_arm is not None, result.to_dict()
    assert result.quality in (QualityName.GOOD, QualityName.QUESTIONABLE, QualityName.POOR)
    if result.ssp_interval_95 is not None:
        low, high = result.ssp_interval_95.link_length_m
        assert low <= link <= high
    assert result.api_11e_in.k > result.api_11e_in.h_minus_g
    print(f"python: job {done.id} {result.quality}: L = {link:.3f} m, K = {result.api_11e_in.k:.1f} in")

    # The well's jobs.
    page = list_jobs.sync(client=client, well_id=WELL, limit=10)
    assert isinstance(page, JobList)
    assert [j.id for j in page.jobs] == [done.id] and page.next_cursor is None

    # A long job (the paper preset, no early stop), cancelled.
    long = metres
    long.options = JobOptions(
        preset=PresetName.PAPER,
        population=1000,
        max_iterations=3000,
        max_restarts=0,
        bounds_m=MinMax(min_=0.0, max_=10.0),
        seed=2,
    )
    started = submit(client, long)
    cancelled = cancel_job.sync(id=started.id, client=client)
    assert isinstance(cancelled, Job) and cancelled.status == JobStatusName.CANCELLED, cancelled

    # The gearbox torque of a record with its load channel and motor power.
    loaded = record(
        client,
        SimulateRequest(
            ssp=table1, samples=360, turns=2.0, noise=noise, load=SimulatedLoad(noise_n=200.0), seed=7,
            well_id=WELL + "-TORQUE",
        ),
    )
    assert loaded.cycle.polished_rod_load_n is not None and loaded.cycle.motor_power_w is not None
    loaded.options = JobOptions(seed=1)
    torque_job = finished(client, submit(client, loaded))
    assert torque_job.result is not None, torque_job.error
    torque = torque_job.result.torque
    assert torque is not None, torque_job.result.torque_unavailable
    assert torque.samples is not None and len(torque.samples) == 360
    peak: float = torque.peak.net_torque_n_m
    assert torque.peak.std_error_n_m > 0 and torque.counterbalance.source == CounterbalanceSourceName.ESTIMATED
    # The gearbox is null without a rating; this record's simulation gives one.
    gearbox = torque.gearbox
    assert isinstance(gearbox, GearboxReport), gearbox
    print(f"python: torque job {torque_job.id}: peak {peak / 1000:.1f} kN m, {gearbox.loading_percent:.0f} %")
    assert delete_job.sync_detailed(id=torque_job.id, client=client).status_code == 204

    # Delete both; a deleted job is an error answer with its code.
    for id in (done.id, started.id):
        deleted = delete_job.sync_detailed(id=id, client=client)
        assert deleted.status_code == 204, deleted.content
    gone = get_job.sync_detailed(id=done.id, client=client)
    assert gone.status_code == 404 and isinstance(gone.parsed, ErrorBody)
    assert gone.parsed.error.code == ErrorCode.JOB_NOT_FOUND
    print("python: submit, poll, result, list, cancel and delete through the generated client")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
