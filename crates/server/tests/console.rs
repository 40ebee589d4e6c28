//! The console gateway: frame validation, state frames, and the HTTP/WebSocket rules of a
//! running gateway with no server behind it (page, URDF, path traversal, token, `no_server`).

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;

use selfmotion_server::config::ServerConfig;
use selfmotion_server::console::messages::{
    MAX_MESSAGE_BYTES, MessageError, PageMessage, Role, parse,
};
use selfmotion_server::console::{Console, ConsoleOptions};

#[test]
fn valid_frames_parse() {
    assert_eq!(
        parse(r#"{"type":"hello","role":"watch"}"#, 4).unwrap(),
        PageMessage::Hello(Role::Watch)
    );
    assert_eq!(
        parse(r#"{"type":"release"}"#, 4).unwrap(),
        PageMessage::Release
    );
    let input = parse(
        r#"{"type":"input","seq":3,"right":{"position":[0.1,0.2,0.3],"orientation":[0,0,0,1],"trigger":1},"left":null,"group":2}"#,
        4,
    )
    .unwrap();
    let PageMessage::Input(i) = input else {
        panic!("not an input: {input:?}")
    };
    assert_eq!((i.seq, i.group), (3, Some(2)));
    let r = i.right.unwrap();
    assert_eq!(r.position, [0.1, 0.2, 0.3]);
    assert_eq!(r.trigger, 1.0);
    assert!(r.tracked && i.left.is_none());
}

#[test]
fn malformed_frames_are_refused_with_a_code() {
    let hand = r#"{"position":[0,0,1],"orientation":[0,0,0,1],"trigger":0.5}"#;
    let cases = [
        ("nope".to_owned(), "malformed"),
        (r#"{"type":"input"}"#.to_owned(), "malformed"),
        (r#"{"type":"input","seq":0}"#.to_owned(), "malformed"),
        (r#"{"type":"fly"}"#.to_owned(), "malformed"),
        (r#"{"type":"hello","role":"admin"}"#.to_owned(), "malformed"),
        (
            format!(r#"{{"type":"input","seq":1,"right":{hand},"group":4}}"#),
            "malformed",
        ),
        (
            r#"{"type":"input","seq":1,"right":{"position":[0,0],"orientation":[0,0,0,1]}}"#
                .to_owned(),
            "malformed",
        ),
        (
            r#"{"type":"input","seq":1,"right":{"position":[0,0,1],"orientation":[0,0,0,1],"trigger":1.5}}"#
                .to_owned(),
            "malformed",
        ),
        (
            r#"{"type":"input","seq":1,"right":{"position":[0,0,1e999],"orientation":[0,0,0,1]}}"#
                .to_owned(),
            "malformed",
        ),
        (
            format!(
                r#"{{"type":"input","seq":1,"right":{hand},"x":"{}"}}"#,
                "a".repeat(MAX_MESSAGE_BYTES)
            ),
            "oversized",
        ),
    ];
    for (text, code) in cases {
        let err = parse(&text, 4).unwrap_err();
        assert_eq!(err.code(), code, "{text:.80}: {err}");
        let frame: serde_json::Value = serde_json::from_str(&err.to_json()).unwrap();
        assert_eq!(frame["type"], "error");
        assert_eq!(frame["code"], code);
    }
    assert_eq!(
        MessageError::OutOfOrder { last: 5, got: 5 }.code(),
        "out_of_order"
    );
}

/// A page directory of the test `tag`'s own: tests run in parallel threads, and one directory
/// rewritten by every test would hand a reader a half-written file.
fn web_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "selfmotion-console-web-{}-{tag}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("index.html"), "<title>selfmotion console</title>").unwrap();
    std::fs::write(dir.join("main.js"), "console.log(1)").unwrap();
    std::fs::write(dir.join("main.js.map"), "{\"version\":3}").unwrap();
    dir
}

fn isolated_config(tag: &str) -> ServerConfig {
    let mut c = ServerConfig::default();
    let p = format!("console-test-{}-{tag}", std::process::id());
    c.services.input = format!("{p}/input");
    c.services.state = format!("{p}/state");
    c.services.feedback = format!("{p}/feedback");
    c
}

/// A gateway on `bind` (port 0: any) for `config`'s services, serving a [`web_dir`] of its own.
fn spawn(config: &ServerConfig, bind: &str) -> Console {
    // The input service's name is unique per test: it names the page directory too.
    let tag = config.services.input.replace('/', "-");
    Console::spawn(
        config,
        &ConsoleOptions {
            bind: bind.parse().unwrap(),
            web: Some(web_dir(&tag)),
            ..Default::default()
        },
    )
    .unwrap()
}

/// The loopback address of a gateway bound to every address.
fn loopback(console: &Console) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], console.addr().port()))
}

/// Sends one raw request (asking the server to close after it) and reads the whole answer.
fn get(addr: SocketAddr, request: &str) -> String {
    let request = request.replacen("\r\n", "\r\nConnection: close\r\n", 1);
    let mut s = TcpStream::connect(addr).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    out
}

#[test]
fn gateway_serves_the_page_and_refuses_traversal() {
    let console = spawn(&isolated_config("http"), "127.0.0.1:0");
    assert!(console.token().is_none());
    let addr = console.addr();
    let page = get(addr, "GET / HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(page.starts_with("HTTP/1.1 200") && page.contains("selfmotion console"));
    let js = get(addr, "GET /main.js HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(js.contains("text/javascript"));
    let urdf = get(addr, "GET /robot.urdf HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(urdf.contains("<robot"));
    for bad in [
        "/../Cargo.toml",
        "/a/../../etc/passwd",
        "/.hidden/x",
        "/missing.js",
    ] {
        let r = get(addr, &format!("GET {bad} HTTP/1.1\r\nHost: x\r\n\r\n"));
        assert!(r.starts_with("HTTP/1.1 404"), "{bad}: {r:.40}");
    }
    let post = get(
        addr,
        "POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n",
    );
    assert!(post.starts_with("HTTP/1.1 405"));
}

#[test]
fn off_localhost_the_token_guards_every_resource() {
    let console = spawn(&isolated_config("guard"), "0.0.0.0:0");
    let token = console.token().expect("generated").to_owned();
    let addr = loopback(&console);
    let upgrade = "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
    for path in [
        "/",
        "/index.html",
        "/main.js",
        "/main.js.map",
        "/robot.urdf",
    ] {
        let bare = get(addr, &format!("GET {path} HTTP/1.1\r\nHost: x\r\n\r\n"));
        assert!(bare.starts_with("HTTP/1.1 401"), "{path}: {bare:.60}");
        let first = if token.starts_with('0') { '1' } else { '0' };
        let wrong = get(
            addr,
            &format!(
                "GET {path}?token={first}{} HTTP/1.1\r\nHost: x\r\n\r\n",
                &token[1..]
            ),
        );
        assert!(wrong.starts_with("HTTP/1.1 401"), "{path}: {wrong:.60}");
        let queried = get(
            addr,
            &format!("GET {path}?token={token} HTTP/1.1\r\nHost: x\r\n\r\n"),
        );
        assert!(queried.starts_with("HTTP/1.1 200"), "{path}: {queried:.60}");
        assert!(
            queried.contains(&format!(
                "set-cookie: selfmotion_token={token}; Path=/; HttpOnly"
            )),
            "{queried:.400}"
        );
        let cookie = get(
            addr,
            &format!(
                "GET {path} HTTP/1.1\r\nHost: x\r\nCookie: a=b; selfmotion_token={token}\r\n\r\n"
            ),
        );
        assert!(cookie.starts_with("HTTP/1.1 200"), "{path}: {cookie:.60}");
        let bad_cookie = get(
            addr,
            &format!("GET {path} HTTP/1.1\r\nHost: x\r\nCookie: selfmotion_token=nope\r\n\r\n"),
        );
        assert!(
            bad_cookie.starts_with("HTTP/1.1 401"),
            "{path}: {bad_cookie:.60}"
        );
    }
    // The WebSocket upgrade too, before any handshake.
    let ws = get(
        addr,
        &format!("GET /ws HTTP/1.1\r\nHost: x\r\n{upgrade}\r\n"),
    );
    assert!(ws.starts_with("HTTP/1.1 401"), "{ws:.60}");
    // A request head over 8 KiB is refused without reaching a handler.
    let huge = format!(
        "GET /?token={token} HTTP/1.1\r\nHost: x\r\nX-Pad: {}\r\n\r\n",
        "a".repeat(10_000)
    );
    let refused = get(addr, &huge);
    assert!(refused.starts_with("HTTP/1.1 431"), "{refused:.60}");
}

#[test]
fn gateway_off_localhost_requires_the_token_and_reports_no_server() {
    // With an obstacle in the configuration: the page gets it to draw.
    let mut config = isolated_config("token");
    config.obstacles = ServerConfig::from_toml(
        "[[obstacles]]\nname = \"pole\"\nshape = \"cylinder\"\nradius = 0.05\nlength = 1.0\nposition = [0.6, 0.3, 0.5]",
    )
    .unwrap()
    .obstacles;
    let console = spawn(&config, "0.0.0.0:0");
    let token = console.token().expect("generated").to_owned();
    assert_eq!(token.len(), 32);
    assert!(console.url().ends_with(&format!("?token={token}")));
    let addr = loopback(&console);
    let refused = tungstenite::connect(format!("ws://{addr}/ws?token=nope"));
    match refused {
        Err(tungstenite::Error::Http(r)) => assert_eq!(r.status(), 401),
        other => panic!("expected a 401, got {other:?}"),
    }
    let (mut ws, _) = tungstenite::connect(format!("ws://{addr}/ws?token={token}")).unwrap();
    let welcome: serde_json::Value =
        serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
    assert_eq!(welcome["type"], "welcome");
    assert_eq!(welcome["robot"]["joints"].as_array().unwrap().len(), 7);
    let pole = &welcome["obstacles"][0];
    assert_eq!(pole["name"], "pole");
    assert_eq!(pole["shape"], "cylinder");
    assert_eq!(pole["position"][1].as_f64(), Some(0.3));
    assert_eq!(pole["orientation"][3].as_f64(), Some(1.0));
    assert_eq!(welcome["clearance"]["stop_distance"].as_f64(), Some(0.01));
    // The page's status texts come from Rust, one for every status code.
    for code in selfmotion_server::StatusCode::ALL {
        assert_eq!(welcome["statuses"][code.as_str()], code.describe());
    }
    let next: serde_json::Value =
        serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
    assert_eq!(next["code"], "no_server");
}
