"""The per-rig key of the authenticated link (layout version 2), and the command that makes one.

    ros2 run hb_plant make_link_key /etc/hbrig/rig1.key     # 32 random bytes, hex, mode 0600

The key file holds the secret as hexadecimal text (at least 32 hex digits, 16 bytes;
``make_link_key`` writes 64). It must be a regular file that neither its group nor
others may read or write (``chmod 600``): a node refuses to start otherwise, naming the
parameter. The same key goes into the I/O target's model (docs/io_target_protocol.md).
"""

from __future__ import annotations

import argparse
import os
import secrets
import stat
from pathlib import Path
from typing import Any, Mapping

from hb_model.errors import ParameterError

from hb_plant.io_layout import AUTHENTICATED_LAYOUT_VERSION, LinkKey

__all__ = ["link_key_from_parameters", "load_link_key", "main", "write_link_key"]

KEY_BYTES = 32


def load_link_key(path: Path | str) -> LinkKey:
    """The key in ``path``.

    Raises:
        ValueError: no such regular file, not readable, readable or writable by group or
            others, or not at least 16 bytes of hexadecimal.
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError as err:
        raise ValueError(f"{p}: cannot read the link key: {err.strerror}") from err
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{p}: the link key must be a regular file")
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ValueError(f"{p}: the link key is accessible to others (mode {stat.S_IMODE(st.st_mode):04o}); "
                         "chmod 600 it")
    try:
        text = p.read_text().strip()
    except OSError as err:          # e.g. mode 0200: the owner may not read it either
        raise ValueError(f"{p}: cannot read the link key: {err.strerror}") from err
    try:
        secret = bytes.fromhex(text)
    except ValueError as err:       # a UnicodeDecodeError (binary content) included
        raise ValueError(f"{p}: the link key must be hexadecimal text") from err
    return LinkKey(secret)


def link_key_from_parameters(p: Mapping[str, Any]) -> LinkKey | None:
    """The key for ``link_layout_version`` 2 from ``link_key_file``; None for version 1.

    Raises:
        ParameterError: naming ``link_key_file`` when version 2 has no usable key.
    """
    if p["link_layout_version"] != AUTHENTICATED_LAYOUT_VERSION:
        return None
    if not p["link_key_file"]:
        raise ParameterError("link_key_file", "", "the path of the rig's key (link_layout_version 2 needs one; "
                             "ros2 run hb_plant make_link_key writes one)")
    try:
        return load_link_key(p["link_key_file"])
    except ValueError as err:
        raise ParameterError("link_key_file", p["link_key_file"], f"a readable key file only its owner may access "
                             f"({err})") from err


def write_link_key(path: Path | str) -> None:
    """Write a new random key to ``path`` (must not exist), mode 0600."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(KEY_BYTES) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="make_link_key", description="Write a new per-rig link key (mode 0600).")
    parser.add_argument("path", type=Path, help="key file to create (must not exist)")
    args = parser.parse_args(argv)
    try:
        write_link_key(args.path)
    except FileExistsError:
        parser.error(f"{args.path} exists already, not overwriting")
    print(f"make_link_key: wrote {args.path} (32 bytes, hex, mode 0600); give it to hardware_plant and to the "
          f"I/O target as link_key_file")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
