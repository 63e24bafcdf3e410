//! `airloop serve [--port 8080]`: the browser playground (issue 12) on 127.0.0.1, from the
//! binary alone. The page's files are embedded at build time (`build.rs`: everything under
//! `crates/web/www/`, and the WebAssembly package when `cargo xtask web` has built it); the
//! same compute the wasm module runs in the browser is served as a JSON API
//! (`airloop_web::api`, contract in docs/web-api.md), which the page falls back to without the
//! module.
//!
//! HTTP is tiny_http's (a small synchronous server: request parsing, keep-alive and chunked
//! bodies are its job, not this file's). Only loopback is bound: the API runs simulations for
//! whoever can reach it.

use std::borrow::Cow;
use std::io::Read;
use std::net::{Ipv4Addr, SocketAddr};

use airloop_web::api;
use clap::Args;

use super::Result;

include!(concat!(env!("OUT_DIR"), "/web_assets.rs"));

/// Largest request body read, bytes: a system file is a few kB; 1 MiB leaves room for a
/// pasted table-heavy one while bounding what a request can make the server hold.
pub const MAX_BODY_BYTES: usize = 1 << 20;

/// Requests handled at once: each runs at most one simulation (a compare runs its
/// mechanisms in parallel on rayon's pool), so a few suffice for one page.
const WORKERS: usize = 4;

const EXAMPLES: &str = "\
Examples:
  airloop serve                    the playground on http://127.0.0.1:8080/
  airloop serve --port 0           any free port (printed)

The page runs the model in the browser (WebAssembly) when this binary was built after
`cargo xtask web`; otherwise it computes through this server's JSON API (/api/...).";

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct ServeArgs {
    /// Port on 127.0.0.1 (0: any free port)
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
}

pub fn run(args: &ServeArgs) -> Result<()> {
    let (server, addr) = bind(args.port)?;
    let engine = if WASM_PKG.is_some() {
        "WebAssembly in the browser, the JSON API as fallback"
    } else {
        "this server's JSON API (built without the wasm package: run `cargo xtask web`, then build again)"
    };
    println!("airloop playground on http://{addr}/ (engine: {engine}); Ctrl-C stops");
    serve(&server);
    Ok(())
}

/// A server on 127.0.0.1:`port` and the address it got (the port chosen when `port` is 0).
pub fn bind(port: u16) -> Result<(tiny_http::Server, SocketAddr)> {
    let server = tiny_http::Server::http((Ipv4Addr::LOCALHOST, port))
        .map_err(|e| format!("--port {port}: cannot listen on 127.0.0.1:{port}: {e}"))?;
    let addr = server
        .server_addr()
        .to_ip()
        .ok_or_else(|| "the server has no IP address".to_string())?;
    Ok((server, addr))
}

/// Answers requests on `server` until the process ends.
pub fn serve(server: &tiny_http::Server) {
    std::thread::scope(|s| {
        for _ in 0..WORKERS {
            s.spawn(|| {
                loop {
                    match server.recv() {
                        Ok(rq) => handle(rq),
                        Err(e) => eprintln!("airloop serve: {e}"),
                    }
                }
            });
        }
    });
}

/// An answer: status, content type, body.
#[derive(Debug)]
pub struct Reply {
    pub status: u16,
    pub content_type: &'static str,
    pub body: Cow<'static, [u8]>,
}

impl Reply {
    fn json(status: u16, text: String) -> Reply {
        Reply {
            status,
            content_type: "application/json",
            body: Cow::Owned(text.into_bytes()),
        }
    }

    /// An error of the request in the API's shape (`{"ok": false, "error": {...}}`).
    fn error(status: u16, message: &str) -> Reply {
        let error = serde_json::json!({"message": message, "path": null, "line": null, "column": null});
        Reply::json(status, format!(r#"{{"ok":false,"error":{error}}}"#))
    }

    /// An API answer: 200, or `status` when it is an error object.
    fn api(answer: String, status: u16) -> Reply {
        let code = if api::is_error(&answer) { status } else { 200 };
        Reply::json(code, answer)
    }
}

/// Whether a `Host` header names this machine's loopback. A page on another site can point a
/// name of its own at 127.0.0.1 (DNS rebinding) and then read this server as same-origin; its
/// requests carry that name, and are refused.
fn loopback_host(host: &str) -> bool {
    let name = match host.strip_prefix('[') {
        Some(v6) => v6.split(']').next().unwrap_or(""),
        None => host.rsplit_once(':').map_or(host, |(n, _)| n),
    };
    matches!(name.to_ascii_lowercase().as_str(), "127.0.0.1" | "localhost" | "::1")
}

fn handle(mut rq: tiny_http::Request) {
    let method = rq.method().as_str().to_ascii_uppercase();
    let url = rq.url().to_string();
    let host = rq
        .headers()
        .iter()
        .find(|h| h.field.equiv("Host"))
        .map(|h| h.value.as_str().to_string());
    let body = match host {
        Some(h) if !loopback_host(&h) => Err(Reply::error(
            403,
            &format!(
                "Host '{h}' is not this machine's loopback: open http://127.0.0.1:PORT/ or http://localhost:PORT/"
            ),
        )),
        _ if method == "POST" => read_body(&mut rq),
        _ => Ok(String::new()),
    };
    let reply = match body {
        Ok(b) => respond(&method, &url, &b),
        Err(r) => r,
    };
    let mut response = tiny_http::Response::from_data(reply.body.into_owned()).with_status_code(reply.status);
    for (k, v) in [
        ("Content-Type", reply.content_type),
        // A rebuilt binary serves a new page: never let the browser keep an old one.
        ("Cache-Control", "no-cache"),
        ("X-Content-Type-Options", "nosniff"),
    ] {
        if let Ok(h) = tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes()) {
            response.add_header(h);
        }
    }
    // The client may have gone; nothing to tell it then.
    let _ = rq.respond(response);
}

/// The request's body as text, at most [`MAX_BODY_BYTES`] (refused from its declared length
/// before reading, and while reading a chunked one).
fn read_body(rq: &mut tiny_http::Request) -> std::result::Result<String, Reply> {
    let too_large = || {
        Reply::error(
            413,
            &format!("the request body is larger than {MAX_BODY_BYTES} bytes (1 MiB), the most this server reads"),
        )
    };
    if rq.body_length().is_some_and(|n| n > MAX_BODY_BYTES) {
        return Err(too_large());
    }
    let mut buf = Vec::new();
    rq.as_reader()
        .take(MAX_BODY_BYTES as u64 + 1)
        .read_to_end(&mut buf)
        .map_err(|e| Reply::error(400, &format!("cannot read the request body: {e}")))?;
    if buf.len() > MAX_BODY_BYTES {
        return Err(too_large());
    }
    String::from_utf8(buf).map_err(|_| Reply::error(400, "the request body is not UTF-8 text"))
}

fn content_type(path: &str) -> &'static str {
    match path.rsplit_once('.').map_or("", |(_, ext)| ext) {
        "html" => "text/html; charset=utf-8",
        "js" | "mjs" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        // instantiateStreaming requires exactly this type.
        "wasm" => "application/wasm",
        "json" => "application/json",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "toml" | "txt" | "md" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

fn asset(path: &str, body: &'static [u8]) -> Reply {
    Reply {
        status: 200,
        content_type: content_type(path),
        body: Cow::Borrowed(body),
    }
}

/// The answer to `method url` with `body` (routes of docs/web-api.md).
pub fn respond(method: &str, url: &str, body: &str) -> Reply {
    let (path, query) = url.split_once('?').unwrap_or((url, ""));
    let post = |f: &dyn Fn() -> Reply| {
        if method == "POST" {
            f()
        } else {
            Reply::error(405, &format!("{path} takes POST with a JSON body, not {method}"))
        }
    };
    let get = |f: &dyn Fn() -> Reply| {
        if method == "GET" || method == "HEAD" {
            f()
        } else {
            Reply::error(405, &format!("{path} takes GET, not {method}"))
        }
    };
    match path {
        "/api/engine" => get(&|| Reply::json(200, serde_json::json!({"wasm": WASM_PKG.is_some()}).to_string())),
        "/api/systems" => get(&|| Reply::json(200, api::systems())),
        "/api/simulate" => post(&|| Reply::api(api::simulate(body), 400)),
        "/api/sweep_size" => post(&|| Reply::api(api::sweep_size(body), 400)),
        "/api/sweep_point" => post(&|| match sweep_index(query) {
            Ok(i) => Reply::api(api::sweep_point(body, i), 400),
            Err(e) => Reply::error(400, &e),
        }),
        _ => {
            if let Some(name) = path.strip_prefix("/api/system/") {
                return get(&|| Reply::api(api::system_toml(name), 404));
            }
            if path.starts_with("/api/") {
                return Reply::error(404, &format!("no API call {path}; see docs/web-api.md"));
            }
            get(&|| static_file(path))
        }
    }
}

/// `i=N` of `/api/sweep_point?i=N`.
fn sweep_index(query: &str) -> std::result::Result<usize, String> {
    let v = query
        .split('&')
        .find_map(|kv| kv.strip_prefix("i="))
        .ok_or_else(|| "/api/sweep_point needs the run's index: /api/sweep_point?i=N (from 0)".to_string())?;
    v.parse::<usize>()
        .map_err(|_| format!("/api/sweep_point?i={v}: the index must be a whole number from 0"))
}

/// The page's files and, when embedded, the wasm package.
fn static_file(path: &str) -> Reply {
    let rel = path.trim_start_matches('/');
    let rel = if rel.is_empty() { "index.html" } else { rel };
    if let Some(file) = rel.strip_prefix("pkg/") {
        return match (WASM_PKG, file) {
            (Some((js, _)), "airloop_web.js") => asset(file, js),
            (Some((_, wasm)), "airloop_web_bg.wasm") => asset(file, wasm),
            _ => Reply::error(
                404,
                &format!("{path}: this binary has no wasm package (see /api/engine)"),
            ),
        };
    }
    match ASSETS.iter().find(|(name, _)| *name == rel) {
        Some((name, data)) => asset(name, data),
        None => Reply::error(404, &format!("{path}: no such file")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::net::TcpStream;

    fn json(r: &Reply) -> serde_json::Value {
        serde_json::from_slice(&r.body).expect("a JSON body")
    }

    #[test]
    fn the_page_and_its_assets_are_served_from_the_binary() {
        let r = respond("GET", "/", "");
        assert_eq!((r.status, r.content_type), (200, "text/html; charset=utf-8"));
        assert!(String::from_utf8_lossy(&r.body).contains("<html"));
        assert!(ASSETS.iter().any(|(n, _)| *n == "index.html"));
        for (name, data) in ASSETS {
            let r = respond("GET", &format!("/{name}?v=2"), "");
            assert_eq!(r.status, 200, "{name}");
            assert_eq!(&r.body[..], *data, "{name}");
        }
        assert_eq!(respond("GET", "/nope.js", "").status, 404);
        assert_eq!(respond("GET", "/../Cargo.toml", "").status, 404);
        let engine = json(&respond("GET", "/api/engine", ""));
        assert_eq!(engine["wasm"], WASM_PKG.is_some());
        let wasm = respond("GET", "/pkg/airloop_web_bg.wasm", "");
        match WASM_PKG {
            Some(_) => assert_eq!((wasm.status, wasm.content_type), (200, "application/wasm")),
            None => assert_eq!(wasm.status, 404),
        }
    }

    #[test]
    fn the_api_answers_with_the_library_s_json_and_errors_are_4xx() {
        let systems = json(&respond("GET", "/api/systems", ""));
        assert_eq!(systems[0]["name"], "double_bellows");
        let t = respond("GET", "/api/system/double_bellows", "");
        assert_eq!(t.status, 200);
        assert_eq!(json(&t)["toml"], airloop_config::embedded()[0].1);
        assert_eq!(respond("GET", "/api/system/nope", "").status, 404);
        let bad = respond("POST", "/api/simulate", r#"{"toml": "x = "}"#);
        assert_eq!(bad.status, 400);
        assert_eq!(json(&bad)["error"]["line"], 1);
        assert_eq!(respond("GET", "/api/simulate", "").status, 405);
        assert_eq!(respond("POST", "/api/nothing", "").status, 404);
        let req = serde_json::json!({"toml": airloop_config::embedded()[0].1, "mechanisms": ["dido"],
                                     "duration_s": 30, "p_high": ["70 kPa", "80 kPa"]})
        .to_string();
        let size = respond("POST", "/api/sweep_size", &req);
        assert_eq!(json(&size), serde_json::json!({"ok": true, "runs": 2}));
        let missing = respond("POST", "/api/sweep_point", &req);
        assert_eq!(missing.status, 400);
        assert!(json(&missing)["error"]["message"].as_str().unwrap().contains("?i=N"));
        assert_eq!(respond("POST", "/api/sweep_point?i=x", &req).status, 400);
        let point = respond("POST", "/api/sweep_point?i=1", &req);
        assert_eq!(point.status, 200);
        assert_eq!(
            &point.body[..],
            api::sweep_point(&req, 1).as_bytes(),
            "the server's answer is the library's"
        );
    }

    #[test]
    fn only_loopback_host_names_are_answered() {
        for h in [
            "127.0.0.1:8080",
            "localhost:8080",
            "LOCALHOST",
            "[::1]:8080",
            "127.0.0.1",
        ] {
            assert!(loopback_host(h), "{h}");
        }
        for h in ["evil.example:8080", "127.0.0.1.evil.example", "10.0.0.1:8080", ""] {
            assert!(!loopback_host(h), "{h}");
        }
    }

    /// Sends raw HTTP and returns the status line.
    fn status_of(addr: SocketAddr, request: &[u8]) -> String {
        let mut s = TcpStream::connect(addr).unwrap();
        // The server may answer (and close) before the whole oversized body is sent.
        let _ = s.write_all(request);
        let mut out = Vec::new();
        let _ = s.read_to_end(&mut out);
        String::from_utf8_lossy(&out).lines().next().unwrap_or("").to_string()
    }

    #[test]
    fn the_server_listens_on_loopback_and_bounds_bodies() {
        let (server, addr) = bind(0).unwrap();
        assert!(addr.ip().is_loopback() && addr.port() != 0, "{addr}");
        std::thread::spawn(move || serve(&server));
        let get = |host: &str| {
            status_of(
                addr,
                format!("GET /api/engine HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").as_bytes(),
            )
        };
        let ok = get("localhost");
        assert!(ok.starts_with("HTTP/1.1 200"), "{ok}");
        // DNS rebinding: another site's name pointed at 127.0.0.1
        let rebound = get("x.example");
        assert!(rebound.starts_with("HTTP/1.1 403"), "{rebound}");
        let big = status_of(
            addr,
            format!(
                "POST /api/simulate HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\nContent-Length: {}\r\n\r\n",
                MAX_BODY_BYTES + 1
            )
            .as_bytes(),
        );
        assert!(big.starts_with("HTTP/1.1 413"), "{big}");
        // A chunked body is cut at the bound while it is read.
        let mut chunked =
            b"POST /api/simulate HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\nTransfer-Encoding: chunked\r\n\r\n"
                .to_vec();
        let chunk = vec![b'a'; 64 * 1024];
        for _ in 0..17 {
            chunked.extend_from_slice(format!("{:x}\r\n", chunk.len()).as_bytes());
            chunked.extend_from_slice(&chunk);
            chunked.extend_from_slice(b"\r\n");
        }
        chunked.extend_from_slice(b"0\r\n\r\n");
        let r = status_of(addr, &chunked);
        assert!(r.starts_with("HTTP/1.1 413"), "{r}");
    }
}
