"""`dytem sweep --scheduler tls://...` with the --tls-* options against a real TLS Dask
cluster (issue 15: the reported TypeError; before this test only the option checks were
tested): certificates are generated here (a CA and one certificate for 127.0.0.1 and
localhost, signed by it), a LocalCluster listens on tls:// and requires encryption, and
the sweep's rows equal a local threads run bit for bit. A client without the right CA
is refused with one error line.

Needs `cryptography` (in the `test` extra; dask's TLS support uses it too): skipped
with that reason where it is not installed.
"""

from __future__ import annotations

import datetime
import ipaddress
import logging
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")
pytest.importorskip("cryptography", reason="TLS certificates are generated with `cryptography` "
                    "(pip install cryptography, or .[test])")

from typer.testing import CliRunner  # noqa: E402

from dytem_fast.cli import app  # noqa: E402
from dytem_fast.results import read_results  # noqa: E402

from test_store import same_rows, write_sweep  # noqa: E402

runner = CliRunner()


def _certificate(subject: str, issuer_key, issuer_name, public_key, *, ca: bool):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import NameOID

    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, subject)])
    now = datetime.datetime.now(datetime.timezone.utc)
    builder = (x509.CertificateBuilder().subject_name(name).issuer_name(issuer_name or name)
               .public_key(public_key).serial_number(x509.random_serial_number())
               .not_valid_before(now - datetime.timedelta(minutes=5))
               .not_valid_after(now + datetime.timedelta(days=1))
               .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))
    if not ca:
        builder = builder.add_extension(x509.SubjectAlternativeName(
            [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
            critical=False)
    return builder.sign(issuer_key, hashes.SHA256())


def write_certificates(folder: Path, tag: str = "") -> dict:
    """PEM files: a CA (ca.pem) and a certificate (cert.pem, key.pem) it signed."""
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = _certificate(f"dytem test CA{tag}", ca_key, None, ca_key.public_key(), ca=True)
    key = ec.generate_private_key(ec.SECP256R1())
    cert = _certificate("127.0.0.1", ca_key, ca.subject, key.public_key(), ca=False)
    pem = serialization.Encoding.PEM
    files = {"ca": folder / f"ca{tag}.pem", "cert": folder / f"cert{tag}.pem", "key": folder / f"key{tag}.pem"}
    files["ca"].write_bytes(ca.public_bytes(pem))
    files["cert"].write_bytes(cert.public_bytes(pem))
    files["key"].write_bytes(key.private_bytes(pem, serialization.PrivateFormat.PKCS8,
                                               serialization.NoEncryption()))
    return files


@pytest.fixture(scope="module")
def tls_cluster(tmp_path_factory):
    from distributed.security import Security

    files = write_certificates(tmp_path_factory.mktemp("tls"))
    ca, cert, key = (str(files[k]) for k in ("ca", "cert", "key"))
    security = Security(tls_ca_file=ca, tls_scheduler_cert=cert, tls_scheduler_key=key,
                        tls_worker_cert=cert, tls_worker_key=key, tls_client_cert=cert,
                        tls_client_key=key, require_encryption=True)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tls://", host="127.0.0.1", security=security,
                                  dashboard_address=":0", silence_logs=logging.ERROR) as cluster:
        assert cluster.scheduler_address.startswith("tls://")
        yield cluster, files


def test_a_sweep_through_a_tls_scheduler_equals_a_threads_run(tmp_path, tls_cluster):
    cluster, files = tls_cluster
    path = write_sweep(tmp_path, settle=2)
    res = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "threads.parquet"), "--threads", "1"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "tls.parquet"),
                              "--scheduler", cluster.scheduler_address, "--chunk-points", "4",
                              "--tls-ca-file", str(files["ca"]), "--tls-cert", str(files["cert"]),
                              "--tls-key", str(files["key"])])
    assert res.exit_code == 0, res.output
    assert "warning" not in res.stderr  # 127.0.0.1 is this machine
    same_rows(read_results(tmp_path / "tls.parquet"), read_results(tmp_path / "threads.parquet"))


def test_a_tls_client_with_a_foreign_ca_is_one_error_line(tmp_path, tls_cluster):
    """Certificates from another CA: the handshake fails; one `error:` line naming the
    scheduler, exit 2, no traceback, nothing written."""
    cluster, _ = tls_cluster
    other = write_certificates(tmp_path, tag="-other")
    path = write_sweep(tmp_path, settle=2)
    out = tmp_path / "never.parquet"
    res = runner.invoke(app, ["sweep", str(path), "-o", str(out), "--scheduler", cluster.scheduler_address,
                              "--tls-ca-file", str(other["ca"]), "--tls-cert", str(other["cert"]),
                              "--tls-key", str(other["key"])])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "scheduler" in errors[0], res.stderr
    assert not out.exists()
