//! Who may call the service, as the operator configures it: the API keys
//! and the tenants they belong to (`--api-key`, `--admin-api-key`), and the
//! web origins allowed to call it from a browser (`--cors-allow-origin`).
//! The configuration reads these values and the HTTP layer's key check
//! (`http::auth`) and CORS layer (`http::cors`) use them: both import this
//! module, which imports neither.

use std::ffi::OsStr;
use std::fmt;

/// Fewest characters of a key.
pub const MIN_KEY_LEN: usize = 16;
/// Most characters of a key.
pub const MAX_KEY_LEN: usize = 1024;
/// Most characters of a tenant's name.
pub const MAX_TENANT_LEN: usize = 64;

/// The rule of a tenant's name, for messages and the docs.
pub const TENANT_RULE: &str =
    "1 to 64 lowercase ASCII letters, digits, `-`, `_` or `.`, starting with a letter or a digit";

/// The name of a tenant: the operator that owns the jobs its keys submit.
/// Jobs are stored under this name, never under a key, so that a tenant's
/// keys can be replaced without losing its jobs.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Tenant(String);

impl Tenant {
    /// A name of [`TENANT_RULE`]'s form. It cannot contain a space, which
    /// the HTTP layer's scoped idempotency keys rely on.
    pub fn new(name: impl Into<String>) -> Result<Self, String> {
        let name = name.into();
        let first_ok = name
            .bytes()
            .next()
            .is_some_and(|b| b.is_ascii_lowercase() || b.is_ascii_digit());
        let rest_ok = name
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || matches!(b, b'-' | b'_' | b'.'));
        if !first_ok || !rest_ok || name.len() > MAX_TENANT_LEN {
            return Err(format!("a tenant's name must be {TENANT_RULE}, got {name:?}"));
        }
        Ok(Tenant(name))
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for Tenant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// One configured API key, with the tenant it belongs to (none: the
/// default tenant). Its `Debug` output never shows the key.
#[derive(Clone, PartialEq, Eq)]
pub struct ApiKey {
    pub(crate) tenant: Option<Tenant>,
    pub(crate) key: String,
}

impl ApiKey {
    /// A key of the default tenant: [`MIN_KEY_LEN`] to [`MAX_KEY_LEN`]
    /// visible ASCII characters other than `,` (the separator of
    /// `BPU_SSP_API_KEYS`). The error says which rule the key breaks, never
    /// the key.
    pub fn new(key: impl Into<String>) -> Result<Self, String> {
        let key = key.into();
        if !key.bytes().all(|b| b.is_ascii_graphic() && b != b',') {
            return Err("must consist of visible ASCII characters other than `,` (no spaces)".into());
        }
        if key.len() < MIN_KEY_LEN {
            return Err(format!(
                "must be at least {MIN_KEY_LEN} characters long, e.g. `openssl rand -hex 32`"
            ));
        }
        if key.len() > MAX_KEY_LEN {
            return Err(format!("must be at most {MAX_KEY_LEN} characters long"));
        }
        Ok(ApiKey { tenant: None, key })
    }

    /// A key of `tenant`, by the rules of [`ApiKey::new`].
    pub fn for_tenant(tenant: Tenant, key: impl Into<String>) -> Result<Self, String> {
        Ok(ApiKey {
            tenant: Some(tenant),
            ..ApiKey::new(key)?
        })
    }

    /// A key as `--api-key` takes it: `NAME=KEY` when the text before the
    /// first `=` is a tenant's name ([`TENANT_RULE`]), else a plain key of
    /// the default tenant. Keys from `openssl rand -hex 32` or `-base64 32`
    /// read as plain keys: hex has no `=`, and base64 before its padding
    /// has capitals, `+` or `/`, which no name has.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.split_once('=').map(|(name, key)| (Tenant::new(name), key)) {
            Some((Ok(tenant), key)) => ApiKey::for_tenant(tenant, key),
            _ => ApiKey::new(s),
        }
    }

    /// The tenant the key belongs to; none for the default tenant.
    pub fn tenant(&self) -> Option<&Tenant> {
        self.tenant.as_ref()
    }
}

impl fmt::Debug for ApiKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.tenant {
            Some(t) => write!(f, "ApiKey({t}=<redacted>)"),
            None => f.write_str("ApiKey(<redacted>)"),
        }
    }
}

/// Parses `--api-key` and `BPU_SSP_API_KEYS` ([`ApiKey::parse`], `NAME=KEY`
/// or a plain key), or with [`ApiKeyParser::ADMIN`] `--admin-api-key` and
/// `BPU_SSP_ADMIN_API_KEYS` (plain keys only). Unlike a plain value parser,
/// whose error would quote the value, its error names the rule only.
#[derive(Debug, Clone, Copy, Default)]
pub struct ApiKeyParser {
    admin: bool,
}

impl ApiKeyParser {
    /// The parser of admin keys, which belong to no tenant: the whole
    /// value is the key.
    pub const ADMIN: ApiKeyParser = ApiKeyParser { admin: true };
}

impl clap::builder::TypedValueParser for ApiKeyParser {
    type Value = ApiKey;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        _arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<ApiKey, clap::Error> {
        let parsed = match value.to_str() {
            Some(s) if self.admin => ApiKey::new(s),
            Some(s) => ApiKey::parse(s),
            None => Err("must consist of visible ASCII characters".into()),
        };
        let what = if self.admin {
            "an admin API key (--admin-api-key or BPU_SSP_ADMIN_API_KEYS)"
        } else {
            "an API key (--api-key or BPU_SSP_API_KEYS)"
        };
        parsed.map_err(|rule| {
            clap::Error::raw(
                clap::error::ErrorKind::ValueValidation,
                format!("{what} {rule}; the value is not shown\n"),
            )
            .with_cmd(cmd)
        })
    }
}

/// One allowed origin: `scheme://host[:port]` as a browser sends it in
/// `Origin`, or `*` for any origin.
#[derive(Clone, PartialEq, Eq)]
pub struct CorsOrigin(String);

impl CorsOrigin {
    /// Parses an origin: `http://` or `https://`, a host and an optional
    /// port, no path, query or trailing slash (a browser's `Origin` has
    /// none, so such a value would never match); or `*`. Hosts are
    /// compared in lower case, as browsers send them.
    pub fn parse(value: &str) -> Result<Self, String> {
        let value = value.trim();
        if value == "*" {
            return Ok(CorsOrigin(value.into()));
        }
        let rule = || {
            format!(
                "{value:?}: an origin is scheme://host[:port] with no path or trailing slash, \
                 e.g. https://scada.example.com or http://localhost:3000, or * for any origin"
            )
        };
        let host = value
            .strip_prefix("https://")
            .or_else(|| value.strip_prefix("http://"))
            .ok_or_else(rule)?;
        let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | ':' | '[' | ']');
        if host.is_empty() || !host.chars().all(allowed) {
            return Err(rule());
        }
        Ok(CorsOrigin(value.to_ascii_lowercase()))
    }

    /// Whether this is `*`, any origin.
    pub fn is_any(&self) -> bool {
        self.0 == "*"
    }

    /// The origin as sent in `Origin`.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Debug for CorsOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CorsOrigin({})", self.0)
    }
}
