"""Signing keys from passphrases and files."""

import hashlib

import pytest

from hardware.signing import SigningKey, SigningKeyError, signing_timestamp


def test_passphrase_is_sha256_as_mavproxy_does():
    assert SigningKey.from_passphrase("coral reef").secret == hashlib.sha256(b"coral reef").digest()


def test_key_files_raw_or_hex(tmp_path):
    raw = bytes(range(32))
    (tmp_path / "raw.key").write_bytes(raw)
    (tmp_path / "hex.key").write_text(raw.hex()[:32] + "\n" + raw.hex()[32:] + "\n")
    assert SigningKey.from_file(tmp_path / "raw.key").secret == raw
    assert SigningKey.from_file(tmp_path / "hex.key").secret == raw


def test_bad_key_files_name_the_file_and_the_fix(tmp_path):
    (tmp_path / "short.key").write_text("abcd")
    with pytest.raises(SigningKeyError, match="short.key.*32 raw bytes or 64 hex"):
        SigningKey.from_file(tmp_path / "short.key")
    with pytest.raises(SigningKeyError, match="missing.key"):
        SigningKey.from_file(tmp_path / "missing.key")
    with pytest.raises(SigningKeyError):
        SigningKey.from_passphrase("")


def test_the_key_is_never_printed():
    key = SigningKey.from_passphrase("secret words")
    assert key.secret.hex() not in repr(key) and key.fingerprint in repr(key)


def test_timestamps_count_10_us_since_2015():
    assert signing_timestamp(1_420_070_400) == 0
    assert signing_timestamp(1_420_070_401.5) == 150_000
    assert SigningKey.disabled().is_disable
