"""MAVLink2 signing keys: from a file or a passphrase, and the timestamps signing uses.

A key is 32 bytes. A passphrase becomes SHA-256(passphrase), as MAVProxy's
``signing setup PASSPHRASE`` and Mission Planner do, so the same words give the same
key in every tool. A key file holds either the 32 raw bytes or 64 hexadecimal digits
(whitespace ignored). Signing timestamps count 10-microsecond units since
2015-01-01T00:00:00Z (the MAVLink signing specification).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

KEY_BYTES = 32
_EPOCH_2015_UNIX_S = 1_420_070_400


class SigningKeyError(ValueError):
    """A key that cannot be used: names the file and the fix."""


@dataclass(frozen=True)
class SigningKey:
    """A 32-byte MAVLink2 signing secret (never printed)."""

    secret: bytes

    def __post_init__(self) -> None:
        if len(self.secret) != KEY_BYTES:
            raise SigningKeyError(f"a MAVLink2 signing key is {KEY_BYTES} bytes, got {len(self.secret)}")

    def __repr__(self) -> str:
        return f"SigningKey(fingerprint={self.fingerprint})"

    @property
    def fingerprint(self) -> str:
        """First 8 hex digits of SHA-256(key): safe to print, enough to tell keys apart."""
        return hashlib.sha256(self.secret).hexdigest()[:8]

    @property
    def is_disable(self) -> bool:
        """The all-zero key, which SETUP_SIGNING uses to switch signing off."""
        return not any(self.secret)

    @classmethod
    def from_passphrase(cls, passphrase: str) -> "SigningKey":
        """SHA-256 of the passphrase (MAVProxy's and Mission Planner's convention)."""
        if not passphrase:
            raise SigningKeyError("an empty passphrase is not a key; give some words, or a key file")
        return cls(hashlib.sha256(passphrase.encode("utf-8")).digest())

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> "SigningKey":
        """Read 32 raw bytes or 64 hex digits from ``path``."""
        path = Path(path)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise SigningKeyError(f"{path}: cannot read the signing key ({exc.strerror or exc})") from None
        if len(data) == KEY_BYTES:
            return cls(data)
        text = b"".join(data.split()).decode("ascii", errors="replace")
        try:
            secret = bytes.fromhex(text)
        except ValueError:
            secret = b""
        if len(secret) != KEY_BYTES:
            raise SigningKeyError(
                f"{path}: a signing key file holds 32 raw bytes or 64 hex digits; "
                f"write one with e.g. `python -c \"import os;print(os.urandom(32).hex())\" > {path.name}`"
            )
        return cls(secret)

    @classmethod
    def disabled(cls) -> "SigningKey":
        """The all-zero key: SETUP_SIGNING with it (and timestamp 0) turns signing off."""
        return cls(bytes(KEY_BYTES))


def signing_timestamp(unix_time_s: float) -> int:
    """MAVLink2 signing timestamp (10 us units since 2015-01-01) of a UNIX time."""
    return max(0, int((unix_time_s - _EPOCH_2015_UNIX_S) * 100_000))
