// A typed consumer of the TypeScript types generated from
// openapi/openapi.json (openapi-typescript, into api.d.ts) with
// openapi-fetch, which types every path, parameter, body and answer from
// them. It does what an integrator's code does: simulates a record of a
// unit in metres and one by its API 11E letters, submits a job, polls it,
// reads its result, lists the well's jobs, reads the gearbox torque of a
// record with its load channel, cancels a long job and deletes them. `tsc --strict` checks it against the generated types, so a field
// the document loses or calls optional when every answer carries it fails
// CI here; running it checks the types against what the service sends.
//
//     node out/consumer.js BASE_URL API_KEY

import createClient from "openapi-fetch";
import type { components, paths } from "./api.js";

type Schemas = components["schemas"];
type Job = Schemas["Job"];
type JobRequest = Schemas["JobRequest"];

const [baseUrl, key] = process.argv.slice(2);
if (baseUrl === undefined || key === undefined) {
    throw new Error("usage: node out/consumer.js BASE_URL API_KEY");
}
const client = createClient<paths>({ baseUrl, headers: { Authorization: `Bearer ${key}` } });
const WELL = "W-CI-TS";
const FINAL: Job["status"][] = ["succeeded", "failed", "cancelled"];

function check(condition: boolean, what: string): asserts condition {
    if (!condition) {
        throw new Error(what);
    }
}

async function simulate(body: Schemas["SimulateRequest"]): Promise<JobRequest> {
    const { data, error, response } = await client.POST("/v1/simulate", { body });
    check(data !== undefined, `simulate: ${response.status} ${JSON.stringify(error)}`);
    return data;
}

async function submit(body: JobRequest): Promise<Job> {
    const { data, error, response } = await client.POST("/v1/jobs", { body });
    check(data !== undefined && response.status === 202, `submit: ${response.status} ${JSON.stringify(error)}`);
    check(response.headers.get("location") === `/v1/jobs/${data.id}`, "submit: Location");
    return data;
}

async function job(id: string): Promise<Job> {
    const { data, error } = await client.GET("/v1/jobs/{id}", { params: { path: { id } } });
    check(data !== undefined, `job ${id}: ${JSON.stringify(error)}`);
    return data;
}

const table1: Schemas["Ssp"] = {
    crank_radius_m: 1.12,
    link_length_m: 3.4,
    base_length_m: 4.424,
    height_m: 3.47,
    rear_arm_m: 2.745,
    front_arm_m: 3.64,
};
const noise: Schemas["NoiseSpec"] = { beam_angle_deg: 0.05, crank_angle_deg: 0.2, displacement_m: 0.005 };
const metres = await simulate({ ssp: table1, samples: 128, noise, seed: 7, well_id: WELL });
const letters: Schemas["Api11eIn"] = { A: 155, C: 111.06, P: 132.01, R: 42.01, H_minus_G: 135.99, K: 175.55, I: 111.02 };
const byLetters = await simulate({ api_11e_in: letters, samples: 96, turns: 1.5, seed: 3 });
// What the types refuse, as the service does: letters without A, C, P, R
// and H - G, and a unit given neither way.
// @ts-expect-error K alone is not a unit's letters
export const notLetters: Schemas["Api11eIn"] = { K: 175.55 };
// @ts-expect-error a record of no unit
export const noUnit: Schemas["SimulateRequest"] = { samples: 64 };
check(byLetters.cycle.beam_angle_deg.length === 96, "96 samples");

// Submit, poll, read the result.
const queued = await submit({ ...metres, options: { population: 12, max_iterations: 15, max_restarts: 0, seed: 1 } });
check(queued.status === "queued" || queued.status === "running", queued.status);
check(queued.result === null && queued.error === null && queued.well_id === WELL, "a queued job's nulls");
const deadline = Date.now() + 60_000;
let done = queued;
while (!FINAL.includes(done.status)) {
    check(Date.now() < deadline, "the job did not finish within 60 s");
    await new Promise((resolve) => setTimeout(resolve, 100));
    done = await job(queued.id);
}
check(done.status === "succeeded", JSON.stringify(done.error));
check(done.started_at !== null && done.finished_at !== null, "timestamps");
const result = done.result;
check(result !== null, "a succeeded job has a result");
const link: number = result.ssp.link_length_m;
const frontArm: number | null = result.ssp.front_arm_m;
check(Math.abs(link - 3.4) < 0.3 && frontArm !== null, JSON.stringify(result.ssp));
const quality: "good" | "questionable" | "poor" = result.quality;
if (result.ssp_interval_95 !== null) {
    const [low, high] = result.ssp_interval_95.link_length_m;
    check(low !== undefined && high !== undefined && low <= link && link <= high, "interval");
}
check(result.api_11e_in.K > result.api_11e_in.H_minus_G, "K > H - G");
console.log(`typescript: job ${done.id} ${quality}: L = ${link.toFixed(3)} m, K = ${result.api_11e_in.K.toFixed(1)} in`);

// The well's jobs.
const page = await client.GET("/v1/jobs", { params: { query: { well_id: WELL, limit: 10 } } });
check(page.data !== undefined, JSON.stringify(page.error));
check(page.data.jobs.length === 1 && page.data.jobs[0]?.id === done.id && page.data.next_cursor === null, "the list");

// A long job (the paper preset, no early stop), cancelled.
const long = await submit({
    ...metres,
    options: {
        preset: "paper",
        population: 1000,
        max_iterations: 3000,
        max_restarts: 0,
        bounds_m: { min: 0, max: 10 },
        seed: 2,
    },
});
const cancelled = await client.POST("/v1/jobs/{id}/cancel", { params: { path: { id: long.id } } });
check(cancelled.data?.status === "cancelled", JSON.stringify(cancelled.error));

// The gearbox torque of a record with its load channel and motor power.
const load: Schemas["SimulatedLoad"] = { noise_n: 200 };
const loaded = await simulate({ ssp: table1, samples: 360, turns: 2, noise, load, seed: 7, well_id: `${WELL}-TORQUE` });
check(loaded.cycle.polished_rod_load_n != null && loaded.cycle.motor_power_w != null, "the load channels");
let torqueJob = await submit({ ...loaded, options: { seed: 1 } });
while (!FINAL.includes(torqueJob.status)) {
    await new Promise((resolve) => setTimeout(resolve, 100));
    torqueJob = await job(torqueJob.id);
}
const torque = torqueJob.result?.torque;
check(torque != null, JSON.stringify(torqueJob.result?.torque_unavailable));
check(torque.samples != null && torque.samples.length === 360, "a torque per sample");
const peak: number = torque.peak.net_torque_n_m;
const source: "declared" | "estimated" | "implied" = torque.counterbalance.source;
check(torque.peak.std_error_n_m > 0 && source === "estimated", JSON.stringify(torque.counterbalance));
// The gearbox is null without a rating; this record's simulation gives one.
const gearbox = torque.gearbox;
check(gearbox != null, "the gearbox loading of a rated unit");
console.log(`typescript: torque job ${torqueJob.id}: peak ${(peak / 1000).toFixed(1)} kN m, ${gearbox.loading_percent.toFixed(0)} %`);
const removed = await client.DELETE("/v1/jobs/{id}", { params: { path: { id: torqueJob.id } } });
check(removed.response.status === 204, `delete ${torqueJob.id}`);

// Delete both; a deleted job is an error answer with its code.
for (const id of [done.id, long.id]) {
    const deleted = await client.DELETE("/v1/jobs/{id}", { params: { path: { id } } });
    check(deleted.response.status === 204, `delete ${id}: ${deleted.response.status}`);
}
const gone = await client.GET("/v1/jobs/{id}", { params: { path: { id: done.id } } });
const code: Schemas["ErrorCode"] | undefined = gone.error?.error.code;
check(gone.response.status === 404 && code === "job_not_found", JSON.stringify(gone.error));
console.log("typescript: submit, poll, result, list, cancel and delete through the generated types");
