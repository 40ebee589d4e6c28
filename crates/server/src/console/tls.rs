//! HTTPS and WSS for the console: WebXR runs only in a secure context, so a headset on the
//! network needs TLS. The certificate is the user's own (`--cert`/`--key`) or a self-signed one
//! generated on first use (rcgen, ECDSA P-256) and kept in the user's configuration directory, so
//! a headset accepts it once. Its SHA-256 fingerprint is what the browser's certificate warning
//! shows; the SPKI pin is what Chromium's `--ignore-certificate-errors-spki-list` takes.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use base64::Engine;
use sha2::{Digest, Sha256};
use thiserror::Error;
use tokio_rustls::TlsAcceptor;
use tokio_rustls::rustls::{self, pki_types};

use pki_types::pem::PemObject;
use pki_types::{CertificateDer, PrivateKeyDer};

/// Where the certificate comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum CertificateSource {
    /// A self-signed certificate in `dir` (`console-cert.pem`, `console-key.pem`), generated if
    /// missing.
    Generated {
        /// The directory (default: [`default_certificate_dir`]).
        dir: PathBuf,
    },
    /// The user's own certificate chain and private key (PEM files).
    Files {
        /// The certificate chain, leaf first.
        cert: PathBuf,
        /// The private key (PKCS#8, PKCS#1 or SEC1).
        key: PathBuf,
    },
}

/// Why TLS could not be set up.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum TlsError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A PEM file holds no usable certificate or key.
    #[error("{path}: {reason}")]
    Pem {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The certificate could not be generated.
    #[error("cannot generate a certificate: {0}")]
    Generate(#[from] rcgen::Error),
    /// rustls refused the certificate and key (for example, a key that does not match).
    #[error("the certificate and key cannot be used: {0}")]
    Rustls(#[from] rustls::Error),
    /// No directory to keep a generated certificate in.
    #[error("no configuration directory ($XDG_CONFIG_HOME or $HOME) to keep the certificate in")]
    NoConfigDir,
}

/// The gateway's TLS side, ready to accept connections.
#[derive(Clone)]
#[non_exhaustive]
pub struct Tls {
    /// The acceptor for connections.
    pub acceptor: TlsAcceptor,
    /// The leaf certificate's SHA-256 fingerprint, `AB:CD:…` (as browsers show it).
    pub fingerprint: String,
    /// The leaf's public key pin, base64 of the SHA-256 of its SubjectPublicKeyInfo, when the
    /// key could be read (always for a generated certificate).
    pub spki_pin: Option<String>,
    /// The certificate file.
    pub cert_path: PathBuf,
    /// Whether the certificate was generated just now.
    pub generated: bool,
}

impl std::fmt::Debug for Tls {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tls")
            .field("fingerprint", &self.fingerprint)
            .field("cert_path", &self.cert_path)
            .finish_non_exhaustive()
    }
}

/// `$XDG_CONFIG_HOME/selfmotion`, else `~/.config/selfmotion`.
pub fn default_certificate_dir() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME")
                .filter(|v| !v.is_empty())
                .map(|h| PathBuf::from(h).join(".config"))
        })?;
    Some(base.join("selfmotion"))
}

/// Loads (or generates, for [`CertificateSource::Generated`]) the certificate; `names` are the
/// host names and addresses a generated certificate is for.
pub fn load(source: &CertificateSource, names: &[String]) -> Result<Tls, TlsError> {
    let (cert_path, key_path, generated) = match source {
        CertificateSource::Files { cert, key } => (cert.clone(), key.clone(), false),
        CertificateSource::Generated { dir } => {
            let cert = dir.join("console-cert.pem");
            let key = dir.join("console-key.pem");
            let missing = !(cert.is_file() && key.is_file());
            if missing {
                generate(dir, &cert, &key, names)?;
            }
            (cert, key, missing)
        }
    };
    let cert_pem = std::fs::read(&cert_path).map_err(io(&cert_path))?;
    let key_pem = std::fs::read(&key_path).map_err(io(&key_path))?;
    let chain: Vec<CertificateDer<'static>> = CertificateDer::pem_slice_iter(&cert_pem)
        .collect::<Result<_, _>>()
        .map_err(|e| TlsError::Pem {
            path: cert_path.clone(),
            reason: e.to_string(),
        })?;
    let Some(leaf) = chain.first() else {
        return Err(TlsError::Pem {
            path: cert_path,
            reason: "no certificate in it".into(),
        });
    };
    let fingerprint = colon_hex(&Sha256::digest(leaf.as_ref()));
    let key = PrivateKeyDer::from_pem_slice(&key_pem).map_err(|e| TlsError::Pem {
        path: key_path.clone(),
        reason: e.to_string(),
    })?;
    let spki_pin = std::str::from_utf8(&key_pem)
        .ok()
        .and_then(|pem| rcgen::KeyPair::from_pem(pem).ok())
        .map(|pair| {
            use rcgen::PublicKeyData;
            base64::engine::general_purpose::STANDARD
                .encode(Sha256::digest(pair.subject_public_key_info()))
        });
    // ring, not aws-lc-rs: no C toolchain beyond ring's own for a pip sdist build. rustls
    // deprecated it for lacking post-quantum key exchange, which a lab network can do without.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()?
        .with_no_client_auth()
        .with_single_cert(chain, key)?;
    Ok(Tls {
        acceptor: TlsAcceptor::from(Arc::new(config)),
        fingerprint,
        spki_pin,
        cert_path,
        generated,
    })
}

/// A self-signed certificate for `names`, valid from yesterday for two years (Apple's devices
/// refuse longer-lived server certificates), the key readable by the user only.
fn generate(dir: &Path, cert: &Path, key: &Path, names: &[String]) -> Result<(), TlsError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut params = rcgen::CertificateParams::new(names.to_vec())?;
    params
        .distinguished_name
        .push(rcgen::DnType::CommonName, "selfmotion console");
    let days = unix_days();
    let (y, m, d) = civil_date(days - 1);
    params.not_before = rcgen::date_time_ymd(y, m, d);
    let (y, m, d) = civil_date(days + 730);
    params.not_after = rcgen::date_time_ymd(y, m, d);
    let pair = rcgen::KeyPair::generate()?;
    let certificate = params.self_signed(&pair)?;
    write_private(key, pair.serialize_pem().as_bytes()).map_err(io(key))?;
    std::fs::write(cert, certificate.pem()).map_err(io(cert))?;
    Ok(())
}

/// Maps an I/O error on `path` to [`TlsError::Io`].
fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TlsError {
    let path = path.to_owned();
    move |source| TlsError::Io { path, source }
}

fn write_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)?;
    f.write_all(bytes)
}

fn unix_days() -> i64 {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    (secs / 86_400) as i64
}

/// The proleptic Gregorian date of a day number since 1970-01-01 (Howard Hinnant's algorithm).
pub fn civil_date(days: i64) -> (i32, u8, u8) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    let y = (yoe + era * 400 + i64::from(m <= 2)) as i32;
    (y, m, d)
}

fn colon_hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(":")
}

/// The URL as a QR code of text block characters, for a headset's camera.
pub fn qr_code(url: &str) -> Option<String> {
    let code = qrcode::QrCode::new(url.as_bytes()).ok()?;
    Some(
        code.render::<qrcode::render::unicode::Dense1x2>()
            .dark_color(qrcode::render::unicode::Dense1x2::Light)
            .light_color(qrcode::render::unicode::Dense1x2::Dark)
            .build(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates_of_known_days() {
        assert_eq!(civil_date(0), (1970, 1, 1));
        assert_eq!(civil_date(-1), (1969, 12, 31));
        assert_eq!(civil_date(11_016), (2000, 2, 29));
        assert_eq!(civil_date(20_804), (2026, 12, 17));
    }

    #[test]
    fn a_generated_certificate_is_kept_and_reused_with_the_same_fingerprint() {
        let dir = std::env::temp_dir().join(format!("selfmotion-tls-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let source = CertificateSource::Generated { dir: dir.clone() };
        let names = ["localhost".to_owned(), "127.0.0.1".to_owned()];
        let first = load(&source, &names).unwrap();
        assert!(first.generated && first.spki_pin.is_some());
        assert_eq!(first.fingerprint.len(), 32 * 3 - 1);
        let again = load(&source, &names).unwrap();
        assert!(!again.generated);
        assert_eq!(again.fingerprint, first.fingerprint);
        assert_eq!(again.spki_pin, first.spki_pin);
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(dir.join("console-key.pem"))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600);
        // The user's own files: the same pair given as files is the same certificate.
        let own = load(
            &CertificateSource::Files {
                cert: dir.join("console-cert.pem"),
                key: dir.join("console-key.pem"),
            },
            &[],
        )
        .unwrap();
        assert_eq!(own.fingerprint, first.fingerprint);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_certificate_file_without_a_certificate_is_a_typed_error() {
        let dir = std::env::temp_dir().join(format!("selfmotion-tls-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("c.pem"), "not a certificate").unwrap();
        std::fs::write(dir.join("k.pem"), "not a key").unwrap();
        let err = load(
            &CertificateSource::Files {
                cert: dir.join("c.pem"),
                key: dir.join("k.pem"),
            },
            &[],
        )
        .unwrap_err();
        assert!(matches!(err, TlsError::Pem { .. }), "{err}");
        let missing = load(
            &CertificateSource::Files {
                cert: dir.join("none.pem"),
                key: dir.join("k.pem"),
            },
            &[],
        )
        .unwrap_err();
        assert!(matches!(missing, TlsError::Io { .. }), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
