"""A self-signed certificate for ``--https``, made on first use and kept for later runs.

Headsets need a secure context for WebXR; ``http://localhost`` is one, but a headset opening
``http://<pc-address>`` on the LAN is not. The certificate names ``localhost``, ``127.0.0.1`` and
the address being served, and its SHA-256 fingerprint is printed so the user can check what
the headset shows before accepting it.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from pathlib import Path

__all__ = ["ensure_certificate"]


def _names(cert_path: Path) -> set[str]:
    """The DNS names and addresses a certificate file names."""
    from cryptography import x509

    try:
        cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
        alt = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except (ValueError, x509.ExtensionNotFound):
        return set()
    return {*alt.get_values_for_type(x509.DNSName),
            *(str(a) for a in alt.get_values_for_type(x509.IPAddress))}  # fmt: skip


def ensure_certificate(
    folder: Path, host: str, also: list[str] | None = None
) -> tuple[Path, Path, str]:
    """(certificate path, key path, SHA-256 fingerprint); made once, reused afterwards while
    it still names every address served (``host`` and ``also``: a LAN address that came later
    makes it anew)."""
    try:
        from cryptography import x509
        from cryptography.hazmat.primitives import hashes, serialization
        from cryptography.hazmat.primitives.asymmetric import ec
        from cryptography.x509.oid import NameOID
    except ImportError:
        raise RuntimeError(
            "--https needs the server extra: pip install 'skelfix[server]'"
        ) from None
    folder.mkdir(parents=True, exist_ok=True)
    cert_path, key_path = folder / "skelfix-cert.pem", folder / "skelfix-key.pem"
    wanted = {h for h in [host, *(also or [])] if h not in ("", "0.0.0.0", "::")}
    if cert_path.is_file() and key_path.is_file() and not wanted <= _names(cert_path):
        cert_path.unlink()  # made for other addresses: make it again, naming these too
    if not (cert_path.is_file() and key_path.is_file()):
        key = ec.generate_private_key(ec.SECP256R1())
        name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "skelfix serve")])
        alt: list[x509.GeneralName] = [
            x509.DNSName("localhost"),
            x509.IPAddress(ipaddress.ip_address("127.0.0.1")),
        ]
        for h in sorted(wanted - {"localhost", "127.0.0.1"}):
            try:
                alt.append(x509.IPAddress(ipaddress.ip_address(h)))
            except ValueError:
                alt.append(x509.DNSName(h))
        now = datetime.datetime.now(datetime.UTC)
        cert = (
            x509.CertificateBuilder()
            .subject_name(name)
            .issuer_name(name)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=825))
            .add_extension(x509.SubjectAlternativeName(alt), critical=False)
            .sign(key, hashes.SHA256())
        )
        pem = key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
        # Created private: never readable by others, not even between a write and a chmod.
        fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(pem)
        cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
    fingerprint = cert.fingerprint(hashes.SHA256()).hex(":").upper()
    return cert_path, key_path, fingerprint
