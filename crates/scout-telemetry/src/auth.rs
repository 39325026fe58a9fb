//! The dashboard's shared token. With a token, every HTTP request and WebSocket upgrade must
//! carry it as `Authorization: Bearer <token>` or `?token=<token>` (browsers cannot set
//! headers on a WebSocket); anything else gets 401 and changes nothing.

use axum::http::{HeaderMap, Uri, header};
use std::net::SocketAddr;

/// Whether `addr` only accepts connections from this machine.
pub fn is_loopback(addr: &SocketAddr) -> bool {
    addr.ip().is_loopback()
}

/// A fresh random token: 128 bits, hex.
pub fn generate_token() -> String {
    let bytes: [u8; 16] = rand::random();
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The token in force for a server bound to `bind`: the configured one; none on loopback
/// without one; a generated one (and `true`) on any other address without one.
pub fn effective_token(bind: &SocketAddr, configured: Option<&str>) -> (Option<String>, bool) {
    match configured.filter(|t| !t.is_empty()) {
        Some(t) => (Some(t.to_owned()), false),
        None if is_loopback(bind) => (None, false),
        None => (Some(generate_token()), true),
    }
}

/// The token a request carries, from the `Authorization` header or the `token` query field.
pub fn presented_token<'a>(headers: &'a HeaderMap, uri: &'a Uri) -> Option<&'a str> {
    if let Some(v) = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        && let Some(t) = v
            .strip_prefix("Bearer ")
            .or_else(|| v.strip_prefix("bearer "))
    {
        return Some(t.trim());
    }
    uri.query()?
        .split('&')
        .find_map(|kv| kv.strip_prefix("token="))
}

/// Whether a request with `headers`/`uri` may pass when `expected` is required.
pub fn authorised(expected: Option<&str>, headers: &HeaderMap, uri: &Uri) -> bool {
    match expected {
        None => true,
        Some(expected) => presented_token(headers, uri)
            .is_some_and(|t| constant_time_eq(t.as_bytes(), expected.as_bytes())),
    }
}

/// Why a browser request from another site is refused, if it is: a request that carries an
/// `Origin` (browsers always send one on WebSocket handshakes and cross-site POSTs) must come
/// from the page's own origin. Without this, any web page the user visits could drive the
/// robot through a token-less loopback dashboard (cross-site request forgery).
pub fn cross_site(headers: &HeaderMap) -> Option<String> {
    let origin = headers.get(header::ORIGIN)?.to_str().unwrap_or("?");
    let host = headers
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .unwrap_or("");
    let origin_host = origin
        .split_once("://")
        .map(|(_, rest)| rest.trim_end_matches('/'))
        .unwrap_or("");
    if !host.is_empty() && origin_host.eq_ignore_ascii_case(host) {
        None
    } else {
        Some(format!("origin {origin} is not this dashboard ({host})"))
    }
}

/// Whether the `Host` a request names is this machine (`localhost`, `127.x.x.x`, `[::1]`).
/// A token-less dashboard answers only those, so a DNS-rebinding site cannot reach it.
pub fn loopback_host(headers: &HeaderMap) -> bool {
    let Some(host) = headers.get(header::HOST).and_then(|h| h.to_str().ok()) else {
        // HTTP/1.0 clients may omit Host; they are not browsers.
        return true;
    };
    let name = match host.rsplit_once(':') {
        Some((name, port)) if port.chars().all(|c| c.is_ascii_digit()) => name,
        _ => host,
    };
    let name = name.trim_start_matches('[').trim_end_matches(']');
    name.eq_ignore_ascii_case("localhost")
        || name
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// Compares without an early exit, so the time taken does not reveal how much matched.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    #[test]
    fn tokens_from_header_or_query() {
        let mut h = HeaderMap::new();
        let uri: Uri = "/api/state?x=1&token=abc".parse().unwrap();
        assert!(authorised(Some("abc"), &h, &uri));
        assert!(!authorised(Some("abd"), &h, &uri));
        assert!(!authorised(Some("abc"), &h, &"/api/state".parse().unwrap()));
        h.insert(
            header::AUTHORIZATION,
            HeaderValue::from_static("Bearer s3cret"),
        );
        assert!(authorised(Some("s3cret"), &h, &"/".parse().unwrap()));
        assert!(authorised(None, &HeaderMap::new(), &"/".parse().unwrap()));
    }

    #[test]
    fn cross_site_requests_are_refused() {
        let mut h = HeaderMap::new();
        assert_eq!(cross_site(&h), None, "no Origin: not a browser, allowed");
        h.insert(header::HOST, HeaderValue::from_static("127.0.0.1:8080"));
        h.insert(
            header::ORIGIN,
            HeaderValue::from_static("http://127.0.0.1:8080"),
        );
        assert_eq!(cross_site(&h), None);
        h.insert(
            header::ORIGIN,
            HeaderValue::from_static("https://evil.example"),
        );
        assert!(cross_site(&h).unwrap().contains("evil.example"));
        h.insert(header::ORIGIN, HeaderValue::from_static("null"));
        assert!(cross_site(&h).is_some());
    }

    #[test]
    fn loopback_hosts() {
        let host = |v: &'static str| {
            let mut h = HeaderMap::new();
            h.insert(header::HOST, HeaderValue::from_static(v));
            loopback_host(&h)
        };
        assert!(
            host("127.0.0.1:8080") && host("localhost:1") && host("[::1]:80") && host("localhost")
        );
        assert!(!host("evil.example:8080") && !host("192.168.1.5:8080"));
    }

    #[test]
    fn a_lan_bind_without_a_token_gets_one() {
        let lan: SocketAddr = "0.0.0.0:8080".parse().unwrap();
        let lo: SocketAddr = "127.0.0.1:8080".parse().unwrap();
        let (t, generated) = effective_token(&lan, None);
        assert!(generated);
        assert_eq!(t.as_deref().map(str::len), Some(32));
        assert_eq!(effective_token(&lo, None), (None, false));
        assert_eq!(effective_token(&lan, Some("x")), (Some("x".into()), false));
        assert_ne!(generate_token(), generate_token());
    }
}
