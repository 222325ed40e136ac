"""The raw run's one allowance: the rules of bpu-ssp that JSON Schema
cannot state.

The raw run fuzzes the API from its OpenAPI document with no hooks that
change a case, as an integrator's fuzzer would. A schema-valid case is then
refused, rightly, when it breaks a rule between values that the document
can only state in words: schemathesis' positive_data_acceptance would call
that a valid case refused. This module replaces that check
(`--exclude-checks positive_data_acceptance`) with the same check, which
passes over a refusal only when the answer names one of the rules below,
each with the reason JSON Schema cannot state it. Any other refusal of a
schema-valid case still fails the run: a single-value rule that the
document states wrong (a range, a length, a pattern, an enum) is one.
Every other check runs as it is.
"""

import re

import schemathesis
from schemathesis.openapi.checks import RejectedPositiveData
from schemathesis.specs.openapi.checks import positive_data_acceptance

PAIRS = r"options\.(bounds_m|bounds_ratio|inertia|cognitive|social)"

# (operation, status, error code, field, message, why JSON Schema cannot
# state it). Fields and messages are regular expressions matched whole
# (field) and from the start (message).
RULES = [
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"cycle\.(crank_angle_deg|displacement_m|stroke)",
        r"cycle\.\w+: must have as many samples as cycle\.beam_angle_deg",
        "arrays of one length: no keyword ties one array's length to another's",
    ),
    (
        "POST /v1/kinematics",
        422,
        "invalid_field",
        r"stroke",
        r"stroke: must have as many entries as beam_angle_deg",
        "arrays of one length, as above",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"cycle\.beam_angle_deg",
        r"cycle\.beam_angle_deg: must swing by at least",
        "a record that swings: a bound on the spread of the items (max - min), not on each",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"cycle\.crank_angle_deg",
        r"cycle\.crank_angle_deg: must cover a whole crank turn",
        "a record that covers the turn: a bound on the largest gap between the sorted items",
    ),
    (
        "POST /v1/(simulate|kinematics|torque|torque/plot.svg)",
        422,
        "invalid_field",
        r"ssp|api_11e_in",
        r"(ssp|api_11e_in): the crank cannot turn a full circle",
        "a linkage that turns (Grashof): inequalities between sums of four lengths",
    ),
    (
        "POST /v1/(simulate|kinematics|torque|torque/plot.svg)",
        422,
        "invalid_field",
        r"ssp(\.height_m)?|api_11e_in(\.H_minus_G)?",
        r"(ssp|api_11e_in)(\.\w+)?: .*H < P",
        "a height below the base rod, H < P (H - G < K): one value bounded by another",
    ),
    (
        "POST /v1/(simulate|kinematics|torque|torque/plot.svg)",
        422,
        "invalid_field",
        r"api_11e_in\.I",
        r"api_11e_in\.I: must agree with sqrt",
        "I with K and H - G, one unit's letters: I = sqrt(K^2 - (H - G)^2) within 0.5 %",
    ),
    (
        "POST /v1/(simulate|kinematics|torque|torque/plot.svg)",
        422,
        "invalid_field",
        r"api_11e_in\.I",
        # The range of K (in metres), named I when K comes from it; I's own
        # range, in inches, is in the document.
        r"api_11e_in\.I: must be at least [0-9.]+ m and at most",
        "K from I alone, K = sqrt(I^2 + (H - G)^2): a bound on two letters together",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"crank_radius_std_m",
        r"crank_radius_std_m: must be at least 0 and at most [0-9.]+ x crank_radius_m",
        "an uncertainty bounded by a fraction of another field",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"options\.\w+",
        r"options\.\w+: (applies to (preset|algorithm) |the (paper|field) preset )",
        "options of the other preset or algorithm, or a bound that depends on the preset: the "
        "preset and the algorithm may come from the query as well as the body, which no one "
        "schema sees together",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        PAIRS,
        PAIRS + r": min must be less than max",
        "min < max: one value bounded by another",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"spikes\.size_deg",
        r"spikes\.size_deg: must satisfy 0 <= min <= max",
        "min <= max, as above (the range of each is in the document)",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"spikes\.count",
        r"spikes\.count: must be at most a tenth of the samples",
        "a count bounded by a tenth of another field (samples, default 511)",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"ssp|api_11e_in",
        r"(ssp|api_11e_in): the beam of this unit tilts to",
        "a record within +-80 deg: the beam's tilt at the dead centres, a function of five lengths",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"ssp\.front_arm_m|api_11e_in\.A",
        r"(ssp\.front_arm_m|api_11e_in\.A): the polished rod of this unit travels",
        "a displacement within 50 m: the front arm times the beam's swing",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"spikes\.size_deg|noise\.(beam_angle_deg|displacement_m)",
        r"(spikes\.size_deg|noise\.\w+): carries a simulated sample to",
        "a record within its ranges: the unit's tilt plus spikes and noise",
    ),
    (
        "POST /v1/jobs",
        422,
        "job_too_large",
        r"options",
        r"the job could take up to",
        "the work of a job: a product of several options and the record's length",
    ),
    (
        "POST /v1/jobs",
        422,
        "idempotency_key_reused",
        r"Idempotency-Key",
        r"this Idempotency-Key was used",
        "one key names one request: a rule across requests, not on one",
    ),
]

# A CSV body is a string in the document; its grammar (a header row naming
# known columns in any order, then rows of as many numbers) ties each row's
# width to the header, which a pattern cannot, and `crank_radius_m` is a
# query parameter required only with it, while a parameter's `required`
# cannot depend on the body's media type.
RULES.append(
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"callback_url",
        r"callback_url: the service has no --callback-secret",
        "a setting of the service, not a rule on the value: the fuzzed instance runs without a "
        "--callback-secret, so that no callback it takes goes anywhere, and refuses every callback_url",
    )
)

# The torque analysis of a known unit: its card and the unit's data.
TORQUE = "POST /v1/(torque|torque/plot.svg)"
RULES += [
    (
        TORQUE,
        422,
        "invalid_field",
        r"cycle\.(polished_rod_load_n|polished_rod_load_lbf|time_s|motor_power_w)",
        r"cycle\.\w+: must have (as many samples as cycle\.crank_angle_deg|one power per sample|one value per "
        r"sample of cycle\.crank_angle_deg)",
        "arrays of one length: no keyword ties one array's length to another's",
    ),
    (
        TORQUE,
        422,
        "invalid_field",
        r"cycle\.(crank_angle_deg|time_s)(\[\d+\])?",
        r"cycle\.(crank_angle_deg|time_s)(\[\d+\])?: must (advance by at most|increase|cover at least one whole turn)",
        "a card that turns once or more, forward: a bound on each step between items and on their span",
    ),
    (
        TORQUE,
        422,
        "invalid_field",
        r"counterbalance|cycle\.time_s|gearbox_rating_n_m",
        r"(counterbalance: is (required|needed) with(out)?|cycle\.time_s: is needed with|gearbox_rating_n_m: is needed)",
        "one field or another: the counterbalance or motor power with times, a rating or a designation",
    ),
    (
        "POST /v1/(torque|torque/plot.svg|simulate)",
        422,
        "invalid_field",
        r"(load\.)?api_designation",
        r"(load\.)?api_designation: ",
        "API 11E's designation: a grammar of parts with numeric ranges a pattern cannot bound, and a class "
        "that must agree with unit_class",
    ),
    (
        "GET /v1/jobs",
        400,
        "invalid_query",
        r"owner",
        r"owner: only an admin API key may list",
        "a setting of the service, not a rule on the value: the fuzzed instance's key is a tenant's, which "
        "may list only its own jobs",
    ),
]

# A job's load channel and the unit's data for its torque.
RULES += [
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"cycle\.(polished_rod_load_n|polished_rod_load_lbf|time_s|motor_power_w|motor_speed_rpm)",
        r"cycle\.\w+: must have one value per sample of cycle\.(crank_angle_deg|beam_angle_deg)",
        "arrays of one length: no keyword ties one array's length to another's",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"cycle\.time_s(\[\d+\])?",
        r"cycle\.time_s(\[\d+\])?: must increase strictly",
        "times that increase: a bound on each step between items",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"cycle\.time_s\[\d+\]",
        r"cycle\.time_s\[\d+\]: must follow the sample before it within",
        "times without a gap, where they give the crank angle: a bound on each step relative to the items' span",
    ),
    (
        "POST /v1/(jobs|torque|torque/plot.svg)",
        422,
        "invalid_field",
        r"cycle\.time_s",
        r"cycle\.time_s: must run at a pumping unit's pace",
        "times at a pumping unit's pace: the beam angle's period in them, a relation between two arrays",
    ),
    (
        "POST /v1/jobs|POST /v1/torque",
        422,
        "invalid_field",
        r"cycle\.(polished_rod_load_n|polished_rod_load_lbf|motor_power_w)",
        r"cycle\.\w+: must vary over the record",
        "a channel that moves: a bound on the spread of the items (max - min), not on each",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"cycle\.displacement_m|counterbalance|cycle\.time_s|gearbox_rating_n_m",
        r"(cycle\.displacement_m|counterbalance|cycle\.time_s|gearbox_rating_n_m): is needed with",
        "one field needs another: the load needs the displacement, a rating and a counterbalance (or motor "
        "power with times)",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"[a-z_0-9]+|cycle\.motor_power_w",
        r"([a-z_0-9]+|cycle\.motor_power_w): is for the gearbox torque, which needs the load channel",
        "one field needs another: the unit's data and motor power are for the load channel's torque",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"api_designation",
        r"api_designation: ",
        "API 11E's designation: a grammar of parts with numeric ranges a pattern cannot bound",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"cycle\.crank_angle_deg",
        r"cycle\.crank_angle_deg: is required, or cycle\.time_s",
        "one field or another: the crank angle, or the times it is found from; an anyOf of the two in the "
        "document makes openapi-typescript's Cycle an intersection that /v1/simulate's answer no longer "
        "fits as a job's body",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"motor\.(synchronous_rpm|rated_rpm|rated_power_w)",
        r"motor\.\w+: is required",
        "three query parameters that go together (motor_synchronous_rpm, motor_rated_rpm and "
        "motor_rated_power_w make one nameplate): a parameter's `required` cannot depend on another's presence",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"motor\.rated_rpm",
        r"motor\.rated_rpm: must be at least half the synchronous speed and below it",
        "a bound that is another field's value: the rated speed lies between half the synchronous speed "
        "and the synchronous speed",
    ),
    (
        "POST /v1/jobs",
        422,
        "invalid_field",
        r"counterbalance\.(max_moment_n_m|offset_deg)",
        r"counterbalance\.\w+: is required",
        "two query parameters that go together (counterbalance_max_moment_n_m and counterbalance_offset_deg "
        "make one counterbalance): a parameter's `required` cannot depend on another's presence",
    ),
    (
        "POST /v1/(jobs|torque|torque/plot.svg)",
        422,
        "invalid_field",
        r"counterweights\.weights(\[\d+\])?",
        r"counterweights\.weights(\[\d+\])?: must sit between 0 and",
        "a counterweight's position bounded by the crank's scale, max_position_m: one value bounded by another",
    ),
]

# The rod-string model of a simulated load.
RULES += [
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"load\.rods",
        r"load\.rods: must be at most [0-9.]+ m long in all",
        "a string's length: a bound on the sum of the sections' lengths",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"load\.well\.fluid_level_m",
        r"load\.well\.fluid_level_m: must be between 0 and (the pump's depth|[0-9.]+, got)",
        "a fluid level above the pump: one value bounded by the sum of the rod sections' lengths",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"load\.well\.casing_head_pressure_pa",
        r"load\.well\.casing_head_pressure_pa: leaves a negative fluid load",
        "a column the pressures do not lift: the casing's pressure against the tubing's and the column's",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"load\.well\.fluid_density_kg_m3",
        r"load\.well\.fluid_density_kg_m3: must be below every rod section's density",
        "rods that sink: the liquid's density against the rods'",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"load",
        r"load: makes a simulated sample of .* beyond the .* of a record's channel",
        "a record within its ranges: the load and the motor's power of the string, the well, the unit and "
        "the counterbalance together",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"load\.counterbalance",
        r"load\.counterbalance: the default .* makes no counterbalance on this unit",
        "the default counterbalance against the unbalance: half the fluid load and the rods' weight, a "
        "function of the string, the well and the unit, against SU",
    ),
]

# The drive of a simulated record and its sensor set.
RULES += [
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"sensors",
        r"sensors: \w+ needs drive",
        "one field needs another: every sensor set but crank_encoder needs a drive",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"speed_variation|crank_angle_from_time|load\.motor_efficiency",
        r"(speed_variation|crank_angle_from_time|load\.motor_efficiency): goes without drive",
        "one field excludes another: a drive sets the crank's speed and the efficiencies",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"drive\.rated_rpm",
        r"drive\.rated_rpm: give either rated_slip or rated_rpm, not both",
        "one field or the other: the rated slip or the rated speed",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"drive\.(rated_rpm|rated_slip)",
        r"drive\.\w+: must be at least half the synchronous speed and below it",
        "a bound that is another field's value: the rated speed lies between half the synchronous speed "
        "and the synchronous speed",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"drive\.drive_ratio",
        r"drive\.drive_ratio: (give either drive\.drive_ratio or load\.strokes_per_minute|turns the crank at|the default)",
        "one field or the other, and a speed within range: N and the strokes per minute set the same speed, "
        "the synchronous speed over N",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"drive\.inertia_kg_m2",
        r"drive\.inertia_kg_m2: is too small for this motor and drive ratio",
        "a bound on the work: J against the slope of the drive's torque, a function of the motor, N and the "
        "efficiency",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"drive\.rated_power_w",
        r"drive\.rated_power_w: the crank stalled",
        "a motor that turns its load: the rated power against the net torque of the unit, the string, the "
        "well and the counterbalance",
    ),
    (
        "POST /v1/simulate",
        422,
        "invalid_field",
        r"drive",
        r"drive: makes a simulated sample of .* beyond the .* of a record's channel",
        "a record within its ranges: the motor's speed and power of the drive, the unit and the load together",
    ),
]

CSV_RULES = [
    (400, "malformed_csv", None, "", "the CSV grammar"),
    (422, "invalid_field", r"crank_radius_m", r"crank_radius_m: is required", "crank_radius_m with a CSV body"),
]


def _pair_reversed(case, field):
    """Whether the case's pair at `field` (e.g. spikes.size_deg) has min > max."""
    value = case.body
    for key in field.split("."):
        value = value.get(key) if isinstance(value, dict) else None
    return isinstance(value, dict) and value.get("min", 0) > value.get("max", 0)


def cross_field_rule(case, response):
    """The reason of the rule the answer names, if it is one of the above."""
    try:
        error = response.json()["error"]
    except (ValueError, KeyError, TypeError):
        return None
    code, field, message = error.get("code"), error.get("field") or "", error.get("message") or ""
    label = case.operation.label
    if case.media_type == "text/csv":
        for status, c, f, m, why in CSV_RULES:
            if response.status_code == status and code == c and (f is None or re.fullmatch(f, field)):
                if re.match(m, message):
                    return why
    for operation, status, c, f, m, why in RULES:
        if (
            re.fullmatch(operation, label)
            and response.status_code == status
            and code == c
            and re.fullmatch(f, field)
            and re.match(m, message)
        ):
            if message.startswith("spikes.size_deg: must satisfy") and not _pair_reversed(case, field):
                # The message also covers each value's range, which is in
                # the document: only a reversed pair is the rule between.
                return None
            return why
    return None


@schemathesis.check
def positive_data_acceptance_beyond_json_schema(ctx, response, case):
    """positive_data_acceptance, passing over the rules listed above."""
    try:
        return positive_data_acceptance(ctx, response, case)
    except RejectedPositiveData:
        if cross_field_rule(case, response) is None:
            raise
        return None
