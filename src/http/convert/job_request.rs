//! `POST /v1/jobs` bodies to the job model: the record through
//! [`Measurements`]' rules, the options through [`Settings`] and
//! [`IdentifyConfig`]'s setters, and the request's fingerprint for
//! idempotent retries.

use bpu_ssp_core::crank_angle::coarse_period;
use bpu_ssp_core::identify::input::MAX_CRANK_GAP_DEG;
use bpu_ssp_core::identify::{
    readings_tried, FrameSpec, FrontArmMethod, GlobalObjective, IdentifyConfig, LeverSpec, Measurements,
    Preset, Settings,
};
use bpu_ssp_core::model::Stroke;
use bpu_ssp_core::torque::card::off_pace;
use sha2::{Digest, Sha256};
use url::{Host, Url};

use bpu_ssp_core::crank_reading::{counterbalance_fallback, Method};
use bpu_ssp_core::torque::{CounterbalanceFallback, RecordTorque};

use super::record_torque::record_torque as record_torque_of;
use crate::channels;
use crate::http::error::ApiError;
use crate::http::wire::{Cycle, FrontArmMethodName, GlobalObjectiveName, JobOptions, JobRequest, PresetName};
use crate::jobs::callback::{check_target, CallbackPolicy, MAX_CALLBACK_URL_LEN};
use crate::jobs::model::{CrankInput, Fingerprint, Job, JobInput, NewJob, STAND_IN_TURN_DEG};
use crate::options::{self, Draw, OPTIONS};
use bpu_ssp_core::crank_reading::{DEFAULT_MOTOR_EFFICIENCY, MAX_DRIVE_RATIO, MIN_DRIVE_RATIO};
use bpu_ssp_core::drive::{DriveError, InductionMotor};
use bpu_ssp_core::shown::Shown;

/// Longest accepted `well_id` (characters).
pub const MAX_WELL_ID_CHARS: usize = 128;

/// Checks a well id: 1 to [`MAX_WELL_ID_CHARS`] characters, none a control
/// character.
pub fn check_well_id(well_id: Option<&str>, field: &str) -> Result<(), ApiError> {
    match well_id.map(well_id_rule) {
        Some(Err(message)) => Err(ApiError::invalid(field, message)),
        _ => Ok(()),
    }
}

/// The rule of a well id, wherever it is given (a body, a query, a path):
/// the message of a breach.
pub fn well_id_rule(w: &str) -> Result<(), String> {
    let n = w.chars().count();
    if n == 0 || n > MAX_WELL_ID_CHARS || w.chars().any(char::is_control) {
        return Err(format!(
            "must be 1 to {MAX_WELL_ID_CHARS} characters without control characters, got {w:?}"
        ));
    }
    Ok(())
}

/// Checks a callback URL: at most [`MAX_CALLBACK_URL_LEN`] characters, an
/// absolute `http` or `https` URL with a host, the service able to sign
/// deliveries, and (unless `policy` allows private targets) not naming a
/// loopback, private or link-local address. A host name is checked where it
/// matters, at each attempt, after resolving it.
pub fn check_callback_url(url: &str, policy: CallbackPolicy) -> Result<(), ApiError> {
    const FIELD: &str = "callback_url";
    let n = url.chars().count();
    if n > MAX_CALLBACK_URL_LEN {
        return Err(ApiError::invalid(
            FIELD,
            format!("must be at most {MAX_CALLBACK_URL_LEN} characters, got {n}"),
        ));
    }
    // Quoted, and cut short: the URL may be long.
    let shown = match url.char_indices().nth(80) {
        Some((at, _)) => format!("{:?}...", &url[..at]),
        None => format!("{url:?}"),
    };
    let parsed = Url::parse(url).map_err(|e| match e {
        // The build carries no Unicode tables for host names (see
        // Cargo.toml on idna_adapter).
        url::ParseError::IdnaError => ApiError::invalid(
            FIELD,
            format!("must name its host in ASCII (an internationalised name in its xn-- form), got {shown}"),
        ),
        e => ApiError::invalid(
            FIELD,
            format!(
                "must be an absolute http or https URL such as https://example.com/hook, got {shown} ({e})"
            ),
        ),
    })?;
    if !matches!(parsed.scheme(), "http" | "https") {
        return Err(ApiError::invalid(
            FIELD,
            format!("must use http or https, got the scheme {:?}", parsed.scheme()),
        ));
    }
    let Some(host) = parsed.host() else {
        return Err(ApiError::invalid(FIELD, format!("must name a host, got {shown}")));
    };
    if !policy.signing {
        return Err(ApiError::invalid(
            FIELD,
            "the service has no --callback-secret to sign deliveries with, so it takes no callbacks; \
             poll GET /v1/jobs/{id} instead, or ask its operator to configure one",
        ));
    }
    let literal = match host {
        Host::Ipv4(ip) => Some(ip.into()),
        Host::Ipv6(ip) => Some(ip.into()),
        Host::Domain(_) => None,
    };
    if let Some(ip) = literal {
        check_target(parsed.host_str().unwrap_or(""), ip, policy.allow_private)
            .map_err(|e| ApiError::invalid(FIELD, format!("must not name this address: it {e}")))?;
    }
    Ok(())
}

/// A seed below 2^53 (exact in a JavaScript number), from the OS's random
/// source via a v4 UUID.
pub fn draw_seed() -> u64 {
    uuid::Uuid::new_v4().as_u64_pair().0 & ((1u64 << 53) - 1)
}

pub use crate::options::MAX_SEED;

/// Checks a seed: at most [`MAX_SEED`].
pub fn check_seed(seed: u64, field: &str) -> Result<u64, ApiError> {
    if seed > MAX_SEED {
        return Err(ApiError::invalid(
            field,
            format!("must be at most 2^53 - 1 = {MAX_SEED} (exact in a JavaScript number), got {seed}"),
        ));
    }
    Ok(seed)
}

/// The digest of a request's canonical JSON.
pub fn fingerprint(request: &JobRequest) -> Fingerprint {
    let bytes = serde_json::to_vec(request).expect("a request serialises");
    Fingerprint(Sha256::digest(bytes).into())
}

impl From<PresetName> for Preset {
    fn from(p: PresetName) -> Self {
        match p {
            PresetName::Field => Preset::Field,
            PresetName::Paper => Preset::Paper,
        }
    }
}

impl From<Preset> for PresetName {
    fn from(p: Preset) -> Self {
        match p {
            Preset::Field => PresetName::Field,
            Preset::Paper => PresetName::Paper,
        }
    }
}

impl From<FrontArmMethodName> for FrontArmMethod {
    fn from(m: FrontArmMethodName) -> Self {
        match m {
            FrontArmMethodName::LeastSquares => FrontArmMethod::LeastSquares,
            FrontArmMethodName::Chauvenet => FrontArmMethod::Chauvenet,
        }
    }
}

impl From<FrontArmMethod> for FrontArmMethodName {
    fn from(m: FrontArmMethod) -> Self {
        match m {
            FrontArmMethod::LeastSquares => FrontArmMethodName::LeastSquares,
            FrontArmMethod::Chauvenet => FrontArmMethodName::Chauvenet,
        }
    }
}

impl From<GlobalObjectiveName> for GlobalObjective {
    fn from(g: GlobalObjectiveName) -> Self {
        match g {
            GlobalObjectiveName::BeamAngle => GlobalObjective::BeamAngle,
            GlobalObjectiveName::CrankAngle => GlobalObjective::CrankAngle,
        }
    }
}

impl From<GlobalObjective> for GlobalObjectiveName {
    fn from(g: GlobalObjective) -> Self {
        match g {
            GlobalObjective::BeamAngle => GlobalObjectiveName::BeamAngle,
            GlobalObjective::CrankAngle => GlobalObjectiveName::CrankAngle,
        }
    }
}

/// The settings `o` asks for: the preset's defaults with the given options
/// over them, each checked by its declaration (see [`options`]); a seed
/// not given is drawn.
pub fn settings(o: &JobOptions) -> Result<Settings, ApiError> {
    options::resolve(OPTIONS, o, Draw::Fresh(draw_seed))
        .map_err(|e| ApiError::invalid(format!("options.{}", e.field), e.rule.to_string()))
}

/// The options as the job runs them, every applicable field filled.
pub fn effective_options(s: &Settings) -> JobOptions {
    options::effective(OPTIONS, s)
}

/// The samples of a request's record: the crank angle's, else the beam
/// angle's.
pub fn samples(cycle: &Cycle) -> usize {
    cycle
        .crank_angle_deg
        .as_ref()
        .map_or(cycle.beam_angle_deg.len(), Vec::len)
}

/// The field whose length [`samples`] is (a wire name).
fn samples_field(cycle: &Cycle) -> &'static str {
    match cycle.crank_angle_deg {
        Some(_) => "cycle.crank_angle_deg",
        None => "cycle.beam_angle_deg",
    }
}

/// The cycle's channels resolved and, with `checked`, checked by their
/// declarations against its samples; a length error names the field that
/// sets them.
fn cycle_channels(cycle: &Cycle, checked: bool) -> Result<channels::Channels, ApiError> {
    let n = samples(cycle);
    let of = samples_field(cycle);
    let mut given = cycle.channels.resolve(n).map_err(|e| e.counted_by(of))?;
    if checked {
        channels::check(&given, n).map_err(|e| e.counted_by(of))?;
    }
    given.time_from_first_sample();
    Ok(given)
}

/// The record of a request, checked by [`Measurements`]' rules.
pub fn measurements(request: &JobRequest) -> Result<Measurements, ApiError> {
    let cycle = &request.cycle;
    let crank_angle_deg =
        match &cycle.crank_angle_deg {
            Some(c) => c.clone(),
            None => {
                let given = cycle_channels(cycle, false)?;
                match given.get(TIME).filter(|t| t.len() >= 2) {
                    Some(t) => {
                        cycle_channels(cycle, true)?;
                        CrankInput {
                            time_s: t.to_vec(),
                            motor_speed_rpm: None,
                            motor_power_w: None,
                            crank_switch_times_s: None,
                            motor: None,
                            drive_ratio: None,
                        }
                        .stand_in_crank_angle()
                    }
                    None => return Err(ApiError::invalid(
                        "cycle.crank_angle_deg",
                        "is required, or cycle.time_s (the time of each sample) would do: the crank angle \
                         is then found from cycle.motor_speed_rpm, else cycle.motor_power_w with motor, else \
                         at constant speed (cycle.crank_switch_times_s)",
                    )),
                }
            }
        };
    if let Some(e) = pace_error(cycle) {
        return Err(e);
    }
    let Cycle {
        beam_angle_deg,
        displacement_m,
        stroke,
        crank_angle_at_bdc_deg,
        rotation,
        beam_angle_positive,
        ..
    } = request.cycle.clone();
    let m = Measurements::new(
        beam_angle_deg,
        crank_angle_deg,
        displacement_m,
        stroke.map(|s| s.into_iter().map(Stroke::from).collect()),
        request.crank_radius_m,
    )
    .map_err(|e| match (&request.cycle.crank_angle_deg, e.field) {
        // The crank angle checked is the stand-in made from the time
        // stamps: the user sent no crank angle, so the rule is theirs.
        (None, "cycle.crank_angle_deg") => time_gap_error(&request.cycle).unwrap_or_else(|| e.into()),
        _ => e.into(),
    })?
    .with_crank_radius_std(request.crank_radius_std_m.unwrap_or(0.0))?
    .with_frame(FrameSpec {
        bdc_reading_deg: crank_angle_at_bdc_deg,
        rotation: rotation.map(Into::into),
    })?
    .with_lever(LeverSpec {
        unit_type: request.unit_class.map(Into::into),
        tilt: beam_angle_positive.map(Into::into),
    });
    Ok(m)
}

/// The time stamps checked against the pace of a pumping unit
/// ([`off_pace`]) by the beam angle's period in them ([`coarse_period`],
/// its mid-level crossings). Time stamps in milliseconds or minutes put a
/// working unit a thousand or sixty times off, and the crank angle found
/// from them, the crank's speed and the torque's inertia term with it.
fn pace_error(cycle: &Cycle) -> Option<ApiError> {
    let given = cycle_channels(cycle, false).ok()?;
    let t = given.get(TIME)?;
    // Stamps out of order are the increasing rule's to name.
    if t.windows(2).any(|w| w[1] <= w[0]) {
        return None;
    }
    let period = coarse_period(t, &cycle.beam_angle_deg)?;
    let what = format!("the beam angle, repeating every {period:.4} s,");
    off_pace(60.0 / period, &what).map(|rule| ApiError::invalid("cycle.time_s", rule))
}

/// The coverage rule of [`Measurements::new`] (no gap over
/// [`MAX_CRANK_GAP_DEG`] of the turn) said of the time stamps, for a cycle
/// whose crank angle is to be found: the stand-in crank angle turns once
/// over the record at constant speed, so a gap of more than that share of
/// the record is one the found crank angle would have too.
fn time_gap_error(cycle: &Cycle) -> Option<ApiError> {
    let given = cycle_channels(cycle, false).ok()?;
    let t = given.get(TIME)?;
    let span = t.last()? - t.first()?;
    let (i, gap) = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let share = MAX_CRANK_GAP_DEG / STAND_IN_TURN_DEG;
    Some(ApiError::invalid(
        format!("cycle.time_s[{}]", i + 1),
        format!(
            "must follow the sample before it within {:.3} s ({:.0} % of the record's {span:.3} s), so that \
             the crank angle found from the time stamps covers a whole turn; got {gap:.3} s after \
             cycle.time_s[{i}]",
            share * span,
            100.0 * share
        ),
    ))
}

/// The torque analysis a request asks for: its load channels and the
/// unit's data by [`RecordTorque::new`]'s rules, none without a load
/// channel. The torque needs the front arm, so the displacement; the
/// unit's data and motor power without a load are refused, as they would
/// be silently unused; times alone are welcome (historians export them)
/// and unused.
/// The channel the gearbox torque cannot do without.
const LOAD: &str = "polished_rod_load_n";

pub fn record_torque(request: &JobRequest) -> Result<Option<RecordTorque>, ApiError> {
    let cycle = &request.cycle;
    let n = samples(cycle);
    let data = &request.unit;
    let given = cycle_channels(cycle, false)?;
    let field_given = |f: &str| f == "motor" && request.motor.is_some();
    if let Some(c) = channels::spec(LOAD).filter(|_| !given.has(LOAD)) {
        if let Some(field) = data.given().first() {
            return Err(ApiError::invalid(*field, channels::unused_rule(c.used_by, c)));
        }
        if let Some(e) = channels::unused(&given, &field_given) {
            return Err(e.into());
        }
        return Ok(None);
    }
    if let Some(e) =
        channels::unused(&given, &field_given).or_else(|| channels::missing_field(&given, |f| cycle.given(f)))
    {
        return Err(e.into());
    }
    record_torque_of(n, &given, data, fallback(request, &given))
}

/// The channel of the time stamps.
const TIME: &str = "time_s";

/// What the request sent that only finds a crank angle, beside a
/// measured one (used as it is), as wire names: the channels declared
/// [`channels::Requires::CrankAngleSource`], `cycle.motor_power_w` where
/// no load takes it for the torque, `motor` and `drive_ratio`. The job
/// runs, and its warnings name them: controllers export every channel
/// they have, and a crank sensor's record is better than any of them.
fn unused_beside_measured_crank(request: &JobRequest) -> Result<Vec<String>, ApiError> {
    if request.cycle.crank_angle_deg.is_none() {
        return Ok(Vec::new());
    }
    let given = cycle_channels(&request.cycle, false)?;
    let mut out: Vec<String> = channels::table()
        .iter()
        .filter(|s| given.has(s.name))
        .filter(|s| {
            s.requires.contains(&channels::Requires::CrankAngleSource)
                || (s.name == "motor_power_w" && !given.has(LOAD))
        })
        .map(|s| format!("cycle.{}", s.name))
        .collect();
    for (field, sent) in [
        ("motor", request.motor.is_some()),
        ("drive_ratio", request.drive_ratio.is_some()),
    ] {
        if sent {
            out.push(field.to_string());
        }
    }
    Ok(out)
}

/// What a record without a crank angle has to find it from, checked:
/// the motor's speeds above 0, the switch's firings within the record,
/// the nameplate by [`InductionMotor::check`] and every power reading on
/// its slip line, the drive ratio within its bounds; none for a record
/// with a crank angle (whose own is used, whatever else it has).
pub fn crank_input(request: &JobRequest) -> Result<Option<CrankInput>, ApiError> {
    let cycle = &request.cycle;
    let motor = match request.motor {
        Some(m) => {
            let motor = InductionMotor {
                synchronous_rpm: m.synchronous_rpm,
                rated_rpm: m.rated_rpm,
                rated_power_w: m.rated_power_w,
                efficiency: m.efficiency.unwrap_or(DEFAULT_MOTOR_EFFICIENCY),
            };
            motor.check().map_err(|e| match e {
                DriveError::Invalid { field, rule } => ApiError::invalid(field, rule),
                other => ApiError::invalid("motor", other.to_string()),
            })?;
            Some(motor)
        }
        None => None,
    };
    if let Some(r) = request.drive_ratio {
        if !(r.is_finite() && (MIN_DRIVE_RATIO..=MAX_DRIVE_RATIO).contains(&r)) {
            return Err(ApiError::invalid(
                "drive_ratio",
                format!(
                    "must be between {MIN_DRIVE_RATIO} and {MAX_DRIVE_RATIO} motor turns per crank turn, got {}", Shown(r)
                ),
            ));
        }
    }
    if cycle.crank_angle_deg.is_some() {
        return Ok(None);
    }
    let given = cycle_channels(cycle, true)?;
    let owned = |name: &str| given.get(name).map(<[f64]>::to_vec);
    let time_s = owned(TIME).unwrap_or_default();
    let motor_speed_rpm = owned("motor_speed_rpm");
    if let Some((i, v)) = motor_speed_rpm
        .iter()
        .flatten()
        .enumerate()
        .find(|(_, v)| **v <= 0.0)
    {
        return Err(ApiError::invalid(
            format!("cycle.motor_speed_rpm[{i}]"),
            format!("must be above 0 rpm (a turning motor), got {}", Shown(*v)),
        ));
    }
    let crank_switch_times_s = owned("crank_switch_times_s");
    let span = time_s.last().copied().unwrap_or(0.0) - time_s.first().copied().unwrap_or(0.0);
    if let Some((i, v)) = crank_switch_times_s
        .iter()
        .flatten()
        .enumerate()
        .find(|(_, v)| !(0.0..=span).contains(*v))
    {
        return Err(ApiError::invalid(
            format!("cycle.crank_switch_times_s[{i}]"),
            format!(
                "must be within the record, 0 to {span} s from the first time stamp, got {}",
                Shown(*v)
            ),
        ));
    }
    let motor_power_w = owned("motor_power_w");
    if let (Some(power), Some(motor), None) = (&motor_power_w, &motor, &motor_speed_rpm) {
        if let Some(i) = power.iter().position(|p| motor.speed_from_power(*p).is_none()) {
            return Err(ApiError::invalid(
                format!("cycle.motor_power_w[{i}]"),
                format!(
                    "is beyond what the nameplate's slip line can draw (got {} W): check motor.rated_rpm \
                     and motor.rated_power_w",
                    Shown(power[i])
                ),
            ));
        }
    }
    if request.drive_ratio.is_some() {
        let by_motor = motor_speed_rpm.is_some() || (motor_power_w.is_some() && motor.is_some());
        if !by_motor {
            return Err(ApiError::invalid(
                "drive_ratio",
                "is for the crank angle from the motor's speed or power, which needs cycle.motor_speed_rpm, \
                 or cycle.motor_power_w with motor: give one, or leave it out",
            ));
        }
    }
    Ok(Some(CrankInput {
        time_s,
        motor_speed_rpm,
        motor_power_w,
        crank_switch_times_s,
        motor,
        drive_ratio: request.drive_ratio,
    }))
}

/// Where a record's counterbalance may come from besides its unit data
/// and the motor's power: the `load` method's fit, for a record whose
/// crank angle it will find (no crank angle, and no motor channel a
/// better method takes).
fn fallback(request: &JobRequest, given: &channels::Channels) -> CounterbalanceFallback {
    counterbalance_fallback(request.cycle.crank_angle_deg.is_none().then(|| {
        Method::allowed(
            given.has("motor_speed_rpm"),
            given.has("motor_power_w") && request.motor.is_some(),
            true,
        )
    }))
}

/// A validated submission and the options it will run with.
#[derive(Debug, Clone, PartialEq)]
pub struct Submission {
    /// The job to accept.
    pub new: NewJob,
    /// Its effective options.
    pub effective: JobOptions,
}

/// Validates a request and builds the job to accept; `callbacks` says what
/// a `callback_url` may be.
pub fn submission(
    request: &JobRequest,
    idempotency_key: Option<String>,
    callbacks: CallbackPolicy,
) -> Result<Submission, ApiError> {
    check_well_id(request.well_id.as_deref(), "well_id")?;
    if let Some(url) = &request.callback_url {
        check_callback_url(url, callbacks)?;
    }
    let measurements = measurements(request)?;
    let torque = record_torque(request)?;
    let crank = crank_input(request)?;
    let crank_unused = unused_beside_measured_crank(request)?;
    // A measured crank angle's times without a load: kept for the
    // crank-speed plot (with a load, or with a crank angle to find, the
    // times are kept with those).
    let time_s = match (&crank, &torque) {
        (None, None) => cycle_channels(&request.cycle, false)?
            .get(TIME)
            .map(<[f64]>::to_vec),
        _ => None,
    };
    let settings = settings(&request.options.clone().unwrap_or_default())?;
    let config = IdentifyConfig::try_from(&settings)?;
    config
        .check_work(measurements.len(), readings_tried(&measurements, config.preset()))
        .map_err(|e| ApiError::JobTooLarge(e.to_string()))?;
    let mut job = Job::queued(request.well_id.clone(), config, fingerprint(request));
    if let Some(url) = &request.callback_url {
        job = job.with_callback(url.clone());
    }
    Ok(Submission {
        new: NewJob {
            job,
            input: JobInput {
                measurements,
                torque,
                crank,
                crank_unused,
                time_s,
            },
            idempotency_key,
        },
        effective: effective_options(&settings),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::http::wire::Cycle;

    fn request(options: JobOptions) -> JobRequest {
        let n = 64;
        let crank: Vec<f64> = (0..n).map(|i| 360.0 * i as f64 / n as f64).collect();
        JobRequest {
            well_id: Some("W".into()),
            crank_radius_m: 1.12,
            crank_radius_std_m: None,
            unit_class: None,
            cycle: Cycle {
                beam_angle_deg: crank.iter().map(|p| 20.0 * p.to_radians().cos()).collect(),
                crank_angle_deg: Some(crank),
                displacement_m: None,
                stroke: None,
                crank_angle_at_bdc_deg: None,
                rotation: None,
                beam_angle_positive: None,
                ..Cycle::default()
            },
            options: Some(options),
            callback_url: None,
            ..JobRequest::default()
        }
    }

    fn options(o: serde_json::Value) -> JobOptions {
        serde_json::from_value(o).unwrap()
    }

    #[test]
    fn effective_options_posted_back_give_the_same_settings() {
        for preset in ["field", "paper"] {
            for (algorithm, extra) in [
                ("cepso", serde_json::json!({})),
                ("pso", serde_json::json!({})),
                (
                    "pso",
                    serde_json::json!({"inertia_schedule": "linear_decreasing"}),
                ),
            ] {
                let mut given = serde_json::json!({"preset": preset, "algorithm": algorithm, "seed": 5});
                given
                    .as_object_mut()
                    .unwrap()
                    .extend(extra.as_object().unwrap().clone());
                let s = settings(&options(given)).unwrap();
                let again = settings(&effective_options(&s)).unwrap();
                assert_eq!(s, again, "{preset} {algorithm}");
            }
        }
    }

    #[test]
    fn options_of_the_other_preset_or_algorithm_are_refused_by_name() {
        let e = |o: serde_json::Value| {
            submission(&request(options(o)), None, CallbackPolicy::default()).unwrap_err()
        };
        let field = |err: ApiError| match err {
            ApiError::InvalidField { field, .. } => field.unwrap(),
            other => panic!("{other:?}"),
        };
        let cases = [
            (
                serde_json::json!({"preset": "paper", "refine": true}),
                "options.refine",
            ),
            (
                serde_json::json!({"algorithm": "pso", "inertia": {"min": 0.1, "max": 0.2}}),
                "options.inertia",
            ),
            (
                serde_json::json!({"inertia_schedule": "linear_decreasing"}),
                "options.inertia_schedule",
            ),
            (
                serde_json::json!({"bounds_m": {"min": 0.0, "max": 5.0}}),
                "options.bounds_m",
            ),
            (serde_json::json!({"seed": 1u64 << 60}), "options.seed"),
            (serde_json::json!({"population": 1}), "options.population"),
        ];
        for (o, name) in cases {
            assert_eq!(field(e(o.clone())), name, "{o}");
        }
        let huge = serde_json::json!({"preset": "paper", "population": 1000, "max_iterations": 5000,
            "max_restarts": 50});
        assert!(matches!(e(huge), ApiError::JobTooLarge(_)));
    }

    #[test]
    fn the_fingerprint_follows_the_request_not_the_drawn_seed() {
        let policy = CallbackPolicy {
            signing: true,
            allow_private: false,
        };
        let a = submission(&request(JobOptions::default()), None, policy).unwrap();
        let b = submission(&request(JobOptions::default()), None, policy).unwrap();
        assert_eq!(a.new.job.fingerprint, b.new.job.fingerprint);
        let mut other = request(JobOptions::default());
        other.crank_radius_m = 1.13;
        assert_ne!(
            submission(&other, None, policy).unwrap().new.job.fingerprint,
            a.new.job.fingerprint
        );
        let mut called = request(JobOptions::default());
        called.callback_url = Some("https://example.com/hook".into());
        let with_callback = submission(&called, None, policy).unwrap().new.job;
        assert_ne!(
            with_callback.fingerprint, a.new.job.fingerprint,
            "the callback is part of it"
        );
        assert_eq!(with_callback.callback.unwrap().url, "https://example.com/hook");
    }

    fn callback_error(url: &str, policy: CallbackPolicy) -> String {
        match check_callback_url(url, policy).unwrap_err() {
            ApiError::InvalidField { field, message } => {
                assert_eq!(field.as_deref(), Some("callback_url"), "{message}");
                message
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_callback_url_is_an_http_or_https_url_with_a_host_of_at_most_2048_characters() {
        let policy = CallbackPolicy {
            signing: true,
            allow_private: false,
        };
        for good in [
            "https://example.com/hook",
            "http://hooks.example.com:8443/bpu-ssp?token=abc",
            "https://93.184.215.14/x",
        ] {
            assert_eq!(check_callback_url(good, policy), Ok(()), "{good}");
        }
        let long = format!("https://example.com/{}", "a".repeat(MAX_CALLBACK_URL_LEN));
        assert!(callback_error(&long, policy).contains("at most 2048 characters"));
        assert!(callback_error("example.com/hook", policy).contains("absolute http or https URL"));
        assert!(callback_error("ftp://example.com/hook", policy).contains("http or https"));
        assert!(callback_error("mailto:ops@example.com", policy).contains("http or https"));
        assert!(callback_error("http://", policy).contains("absolute"));
        assert!(callback_error("https://bücher.example/hook", policy).contains("xn-- form"));
        assert_eq!(
            check_callback_url("https://xn--bcher-kva.example/hook", policy),
            Ok(())
        );
    }

    #[test]
    fn loopback_private_and_link_local_addresses_are_refused_without_the_flag() {
        let strict = CallbackPolicy {
            signing: true,
            allow_private: false,
        };
        let open = CallbackPolicy {
            signing: true,
            allow_private: true,
        };
        for url in [
            "http://127.0.0.1:9000/hook",
            "http://10.0.0.1/hook",
            "http://169.254.169.254/latest/meta-data/",
            "http://[::1]:8080/hook",
            "http://[fc00::1]/hook",
            // The same addresses written otherwise are the same addresses.
            "http://2130706433/hook",
            "http://0x7f.1/hook",
            "http://[::ffff:10.0.0.1]/hook",
        ] {
            let message = callback_error(url, strict);
            assert!(message.contains("--allow-private-callbacks"), "{url}: {message}");
            assert_eq!(check_callback_url(url, open), Ok(()), "{url}");
        }
    }

    #[test]
    fn without_a_secret_a_callback_url_is_refused_by_name() {
        let message = callback_error("https://example.com/hook", CallbackPolicy::default());
        assert!(message.contains("no --callback-secret"), "{message}");
    }
}
