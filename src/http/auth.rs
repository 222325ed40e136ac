//! API keys. When at least one is configured (`--api-key`,
//! `BPU_SSP_API_KEYS`), every `/v1` route needs `Authorization: Bearer
//! <key>` and answers 401 ([`ApiError::Unauthorized`]) without a valid one;
//! the probes, the docs and `/metrics` stay open. With none configured the
//! API is open, which suits local use only.
//!
//! Keys are kept as SHA-256 digests and a presented key is compared with
//! each of them in constant time (the digests have one length, so neither
//! a key's content nor its length shows in the timing). A key never appears
//! in a log line, a span, a `Debug` output or an error message.
//!
//! Tenants: a key belongs to a named tenant (`--api-key NAME=KEY`) or, as a
//! plain key, to the default tenant; a job belongs to the tenant whose key
//! submitted it, and other tenants' keys see no trace of it (404, as for no
//! job). Admin keys (`--admin-api-key`) see and manage every job. Without
//! any key configured, everyone is one tenant that sees every job.

use std::fmt;
use std::sync::Arc;

use axum::extract::{FromRequestParts, Request, State};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use subtle::{Choice, ConditionallySelectable, ConstantTimeEq};

use super::error::{ApiError, AuthFailure};
// The keys themselves are configuration, read by `config` as well: they
// live outside the HTTP layer, which uses them.
pub use crate::access::{
    ApiKey, ApiKeyParser, Tenant, MAX_KEY_LEN, MAX_TENANT_LEN, MIN_KEY_LEN, TENANT_RULE,
};

/// The `Idempotency-Key` as stored for a job of `owner`: a named tenant's
/// keys are prefixed with its name and a space, which neither a key nor a
/// name can contain, so that two tenants using the same key get two jobs.
/// Keys of the default tenant are stored as sent, as earlier builds stored
/// them, so that a retry across an upgrade still finds its job.
pub fn scoped_idempotency_key(owner: Option<&str>, key: &str) -> String {
    match owner {
        Some(tenant) => format!("{tenant} {key}"),
        None => key.to_string(),
    }
}

/// Who a request comes from, as its key says; the `/v1` middleware puts it
/// in the request's extensions, where handlers take it from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Caller {
    /// No key is configured: everyone is one tenant, which sees every job.
    Open,
    /// An admin key: sees and manages every job; the jobs it submits
    /// belong to the default tenant.
    Admin,
    /// A tenant's key: its own jobs only. `None` is the default tenant, of
    /// the plain keys, which also owns the jobs stored without an owner
    /// (those of builds before tenants).
    Tenant(Option<Tenant>),
}

impl Caller {
    /// The owner of the jobs it submits (none: the default tenant).
    pub fn owner(&self) -> Option<&str> {
        match self {
            Caller::Tenant(Some(t)) => Some(t.as_str()),
            _ => None,
        }
    }

    /// Whether it sees every job (and may filter the list by owner).
    pub fn sees_all(&self) -> bool {
        matches!(self, Caller::Open | Caller::Admin)
    }

    /// Whether it may see and manage a job of `owner`.
    pub fn may_access(&self, owner: Option<&str>) -> bool {
        self.sees_all() || self.owner() == owner
    }

    /// Whose jobs its list shows: all (none), or only those of one owner.
    pub fn list_scope(&self) -> Option<Option<String>> {
        (!self.sees_all()).then(|| self.owner().map(str::to_string))
    }
}

impl<S: Send + Sync> FromRequestParts<S> for Caller {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, Self::Rejection> {
        parts
            .extensions
            .get::<Caller>()
            .cloned()
            .ok_or_else(|| ApiError::Internal("a /v1 route without the API key middleware".into()))
    }
}

/// The same key configured for two callers: which one a request is from
/// would be undefined, so the service does not start.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("one API key is configured as {first} and as {second}; a key must belong to one tenant (or be an admin key)")]
pub struct KeyConflict {
    first: String,
    second: String,
}

fn describe(caller: &Caller) -> String {
    match caller {
        Caller::Tenant(Some(t)) => format!("a key of tenant {t:?}"),
        Caller::Tenant(None) => "a plain key".into(),
        Caller::Admin | Caller::Open => "an admin key".into(),
    }
}

/// The configured keys, as digests with the caller each stands for; cheap
/// to clone.
#[derive(Clone, Default)]
pub struct ApiKeys {
    digests: Arc<[[u8; 32]]>,
    callers: Arc<[Caller]>,
}

fn digest(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

impl ApiKeys {
    /// The checker for tenants' `keys` and `admin` keys; with none, every
    /// request passes as [`Caller::Open`]. A key given twice for one caller
    /// counts once; one given for two callers is a [`KeyConflict`].
    pub fn new(keys: &[ApiKey], admin: &[ApiKey]) -> Result<Self, KeyConflict> {
        let mut digests: Vec<[u8; 32]> = Vec::new();
        let mut callers: Vec<Caller> = Vec::new();
        let all = keys
            .iter()
            .map(|k| (k, Caller::Tenant(k.tenant.clone())))
            .chain(admin.iter().map(|k| (k, Caller::Admin)));
        for (key, caller) in all {
            let d = digest(key.key.as_bytes());
            match digests.iter().position(|known| *known == d) {
                Some(i) if callers[i] == caller => {}
                Some(i) => {
                    return Err(KeyConflict {
                        first: describe(&callers[i]),
                        second: describe(&caller),
                    })
                }
                None => {
                    digests.push(d);
                    callers.push(caller);
                }
            }
        }
        Ok(ApiKeys {
            digests: digests.into(),
            callers: callers.into(),
        })
    }

    /// Whether any key is configured (and so `/v1` routes need one).
    pub fn required(&self) -> bool {
        !self.digests.is_empty()
    }

    /// Who `headers` come from: the caller of the configured key in their
    /// `Authorization: Bearer <key>` ([`Caller::Open`] when none is
    /// configured). The scheme is case-insensitive (RFC 7235).
    pub fn check(&self, headers: &HeaderMap) -> Result<Caller, AuthFailure> {
        if !self.required() {
            return Ok(Caller::Open);
        }
        let value = headers.get(header::AUTHORIZATION).ok_or(AuthFailure::Missing)?;
        let value = value.to_str().map_err(|_| AuthFailure::Malformed)?;
        let (scheme, token) = value.split_once(' ').ok_or(AuthFailure::Malformed)?;
        let token = token.trim_matches(' ');
        if !scheme.eq_ignore_ascii_case("bearer") || token.is_empty() {
            return Err(AuthFailure::Malformed);
        }
        let presented = digest(token.as_bytes());
        // Every digest is compared, with no early exit, and the match is
        // picked without a branch on it: the timing shows neither whether
        // nor which key matched.
        let mut matched = Choice::from(0);
        let mut index = 0u32;
        for (i, d) in self.digests.iter().enumerate() {
            let eq = d.ct_eq(&presented);
            index.conditional_assign(&(i as u32), eq);
            matched |= eq;
        }
        if bool::from(matched) {
            Ok(self.callers[index as usize].clone())
        } else {
            Err(AuthFailure::Invalid)
        }
    }
}

impl fmt::Debug for ApiKeys {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ApiKeys")
            .field("count", &self.digests.len())
            .finish()
    }
}

/// Middleware of the `/v1` routes: passes a request with a valid key (or
/// any request, when no key is configured) with its [`Caller`] in its
/// extensions, answers 401 otherwise, before the body is read.
pub async fn require_api_key(State(keys): State<ApiKeys>, mut request: Request, next: Next) -> Response {
    match keys.check(request.headers()) {
        Ok(caller) => {
            request.extensions_mut().insert(caller);
            next.run(request).await
        }
        Err(failure) => ApiError::Unauthorized(failure).into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    const KEY: &str = "k-0123456789abcdef";
    const OTHER: &str = "k-fedcba9876543210";

    fn with_auth(value: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::AUTHORIZATION, HeaderValue::from_str(value).unwrap());
        h
    }

    #[test]
    fn a_configured_key_passes_in_any_case_of_the_scheme_and_others_fail() {
        let keys = ApiKeys::new(&[ApiKey::new(KEY).unwrap(), ApiKey::new(OTHER).unwrap()], &[]).unwrap();
        assert!(keys.required());
        assert_eq!(
            keys.check(&with_auth(&format!("Bearer {KEY}"))),
            Ok(Caller::Tenant(None))
        );
        assert_eq!(
            keys.check(&with_auth(&format!("bearer {OTHER}"))),
            Ok(Caller::Tenant(None))
        );
        assert_eq!(keys.check(&HeaderMap::new()), Err(AuthFailure::Missing));
        assert_eq!(
            keys.check(&with_auth(&format!("Bearer {KEY}x"))),
            Err(AuthFailure::Invalid)
        );
        assert_eq!(
            keys.check(&with_auth(&KEY[..KEY.len() - 1])),
            Err(AuthFailure::Malformed)
        );
        assert_eq!(
            keys.check(&with_auth(&format!("Basic {KEY}"))),
            Err(AuthFailure::Malformed)
        );
        assert_eq!(keys.check(&with_auth("Bearer ")), Err(AuthFailure::Malformed));
    }

    #[test]
    fn without_keys_every_request_passes() {
        let keys = ApiKeys::new(&[], &[]).unwrap();
        assert!(!keys.required());
        assert_eq!(keys.check(&HeaderMap::new()), Ok(Caller::Open));
        assert_eq!(keys.check(&with_auth("Bearer whatever")), Ok(Caller::Open));
    }

    #[test]
    fn short_or_spaced_keys_are_refused_without_quoting_them() {
        for bad in [
            "short",
            "has a space in it here",
            "comma,separated,value",
            "tab\tin-the-key-here",
        ] {
            let rule = ApiKey::new(bad).unwrap_err();
            assert!(!rule.contains(bad), "{rule}");
        }
        assert!(ApiKey::new("x".repeat(MAX_KEY_LEN + 1)).is_err());
        assert!(ApiKey::new(KEY).is_ok());
    }

    #[test]
    fn debug_output_shows_no_key() {
        let key = ApiKey::new(KEY).unwrap();
        let named = ApiKey::parse(&format!("ops-north={OTHER}")).unwrap();
        let keys = ApiKeys::new(std::slice::from_ref(&key), &[]).unwrap();
        let shown = format!("{key:?} {keys:?} {named:?}");
        assert!(!shown.contains(KEY) && !shown.contains(OTHER), "{shown}");
        assert!(shown.contains("ops-north="), "{shown}");
        assert!(shown.contains("count: 1"), "{shown}");
    }

    #[test]
    fn a_key_names_its_tenant_before_an_equals_sign_and_plain_keys_stay_plain() {
        let named = ApiKey::parse(&format!("ops-north={KEY}")).unwrap();
        assert_eq!(named.tenant().map(Tenant::as_str), Some("ops-north"));
        assert_eq!(named.key, KEY);
        assert_eq!(ApiKey::parse(KEY).unwrap().tenant(), None);
        // base64 with its padding, and text before `=` that is no name.
        for plain in [
            "Q2hhbmdlIG1lIHBsZWFzZSE=",
            "Ops=k-0123456789abcdef",
            "=k-0123456789abcdef",
        ] {
            let key = ApiKey::parse(plain).unwrap();
            assert_eq!((key.tenant(), key.key.as_str()), (None, plain));
        }
        let rule = ApiKey::parse("ops-north=short").unwrap_err();
        assert!(rule.contains("at least 16") && !rule.contains("short"), "{rule}");
        for bad in ["", "-ops", "Ops", "ops north", &"a".repeat(MAX_TENANT_LEN + 1)] {
            assert!(Tenant::new(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn each_key_stands_for_its_tenant_or_for_an_admin() {
        let north = Tenant::new("ops-north").unwrap();
        let rotated = "k-rotated-0123456789";
        let admin = "k-admin-0123456789ab";
        let keys = ApiKeys::new(
            &[
                ApiKey::for_tenant(north.clone(), KEY).unwrap(),
                ApiKey::for_tenant(north.clone(), rotated).unwrap(),
                ApiKey::new(OTHER).unwrap(),
            ],
            &[ApiKey::new(admin).unwrap()],
        )
        .unwrap();
        let caller = |k: &str| keys.check(&with_auth(&format!("Bearer {k}"))).unwrap();
        assert_eq!(caller(KEY), Caller::Tenant(Some(north.clone())));
        assert_eq!(caller(rotated), Caller::Tenant(Some(north)));
        assert_eq!(caller(OTHER), Caller::Tenant(None));
        assert_eq!(caller(admin), Caller::Admin);
        assert!(caller(admin).may_access(Some("ops-north")) && caller(admin).list_scope().is_none());
        assert!(!caller(OTHER).may_access(Some("ops-north")));
        assert!(caller(OTHER).may_access(None));
        assert_eq!(caller(KEY).list_scope(), Some(Some("ops-north".to_string())));
    }

    #[test]
    fn one_key_for_two_tenants_or_for_a_tenant_and_an_admin_is_refused_without_showing_it() {
        let a = ApiKey::parse(&format!("a={KEY}")).unwrap();
        let b = ApiKey::parse(&format!("b={KEY}")).unwrap();
        let e = ApiKeys::new(&[a.clone(), b], &[]).unwrap_err().to_string();
        assert!(
            e.contains("\"a\"") && e.contains("\"b\"") && !e.contains(KEY),
            "{e}"
        );
        let e = ApiKeys::new(std::slice::from_ref(&a), &[ApiKey::new(KEY).unwrap()]).unwrap_err();
        assert!(e.to_string().contains("admin"), "{e}");
        assert!(
            ApiKeys::new(&[a.clone(), a], &[]).is_ok(),
            "the same key twice for one tenant"
        );
    }
}
