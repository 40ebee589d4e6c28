//! Options and helpers shared by several subcommands.

use std::path::PathBuf;
use std::time::Duration;

use crate::config::{BackendKind, ServerConfig};

/// Parses a backend name for clap (the library has no clap).
pub fn backend(s: &str) -> Result<BackendKind, String> {
    s.parse().map_err(|e: crate::ConfigError| e.to_string())
}

/// Reads `--config FILE`, or the defaults.
pub fn load_config(path: Option<&PathBuf>) -> Result<ServerConfig, String> {
    match path {
        Some(p) => ServerConfig::from_file(p).map_err(|e| e.to_string()),
        None => Ok(ServerConfig::default()),
    }
}

/// `--duration SECONDS`: positive and finite, or none.
pub fn duration(duration: Option<f64>) -> Result<Option<Duration>, String> {
    match duration {
        Some(d) if d.is_finite() && d > 0.0 => Ok(Some(Duration::from_secs_f64(d))),
        Some(d) => Err(format!(
            "--duration {d} must be a positive number of seconds"
        )),
        None => Ok(None),
    }
}

/// Options of the console gateway.
#[derive(clap::Args, Clone)]
pub struct ConsoleArgs {
    /// Address to listen on; anything but localhost requires the access token printed in the URL.
    #[arg(long, default_value = "127.0.0.1:8080")]
    bind: std::net::SocketAddr,
    /// Directory of the built page (default: web/dist of this checkout).
    #[arg(long)]
    web: Option<PathBuf>,
    /// Access token to require (default: generated when binding off localhost, none on localhost).
    #[arg(long)]
    token: Option<String>,
    /// Serve HTTPS/WSS (WebXR needs it off localhost) with a self-signed certificate generated on
    /// first use and kept in ~/.config/selfmotion (or with --cert/--key).
    #[arg(long)]
    tls: bool,
    /// Your own certificate chain (PEM) for --tls.
    #[arg(long, requires = "key", value_name = "PEM")]
    cert: Option<PathBuf>,
    /// The private key (PEM) of --cert.
    #[arg(long, requires = "cert", value_name = "PEM")]
    key: Option<PathBuf>,
}

impl ConsoleArgs {
    /// Starts the gateway on its own threads and prints the URL to open.
    pub fn start(&self, config: &ServerConfig) -> Result<crate::console::Console, String> {
        use crate::console::{CertificateSource, tls};
        let certificate = match (&self.cert, &self.key) {
            (Some(cert), Some(key)) => Some(CertificateSource::Files {
                cert: cert.clone(),
                key: key.clone(),
            }),
            _ if self.tls => Some(CertificateSource::Generated {
                dir: tls::default_certificate_dir()
                    .ok_or_else(|| tls::TlsError::NoConfigDir.to_string())?,
            }),
            _ => None,
        };
        let options = crate::console::ConsoleOptions {
            bind: self.bind,
            web: self.web.clone(),
            token: self.token.clone(),
            tls: certificate,
            ..Default::default()
        };
        let console =
            crate::console::Console::spawn(config, &options).map_err(|e| e.to_string())?;
        let url = console.url();
        if let Some(t) = console.tls() {
            let origin = if t.generated { "generated" } else { "kept" };
            println!(
                "console: certificate {} ({origin}), SHA-256 {}",
                t.cert_path.display(),
                t.fingerprint
            );
            if let Some(pin) = &t.spki_pin {
                println!("console: certificate public key pin (sha256/base64) {pin}");
            }
            if let Some(qr) = tls::qr_code(&url) {
                println!("{qr}");
            }
        }
        println!("console: open {url}");
        Ok(console)
    }
}
