"""``ros2msg`` schema text of a message type, as foxglove_bridge and the rosbag2 MCAP writer make it.

The text is the type's own ``.msg`` definition followed by the definition of every message
type it depends on (depth first, each once), each introduced by a line of 80 ``=`` and
``MSG: pkg/Name``. A client (the Foxglove app, mcap-ros2-support) decodes CDR with it and
needs no generated code. Definitions are read from the installed ``share/<pkg>/msg/*.msg``
(ament index); no ROS client library is imported.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path
from typing import Callable

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
                        "uint32", "int64", "uint64", "string", "wstring"})

ReadDefinition = Callable[[str, str], str]
"""(package, message name) -> the text of its .msg file."""


class SchemaError(ValueError):
    """A message definition that cannot be found or parsed."""


def split_type(type_name: str) -> tuple[str, str]:
    """('pkg', 'Name') of 'pkg/msg/Name' or 'pkg/Name'."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise SchemaError(f"{type_name!r} is not a message type name (pkg/msg/Name)")


def installed_definition(package: str, name: str) -> str:
    """The installed ``share/<package>/msg/<name>.msg``."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        path = Path(get_package_share_directory(package)) / "msg" / f"{name}.msg"
    except PackageNotFoundError as err:
        raise SchemaError(f"message package {package!r} is not installed") from err
    if not path.is_file():
        raise SchemaError(f"{package}/msg/{name}: no definition at {path}")
    return path.read_text()


_BASE_TYPE = re.compile(r"^([A-Za-z0-9_/]+)")


def field_types(definition: str, package: str) -> list[str]:
    """The non-primitive field types ('pkg/Name') of a .msg text, in order (constants skipped)."""
    out = []
    for line in definition.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue    # a constant (TYPE NAME=VALUE) or not a field
        match = _BASE_TYPE.match(tokens[0])
        if match is None:
            raise SchemaError(f"{package}: cannot parse the field {line!r}")
        base = match.group(1)
        if base in PRIMITIVES:
            continue
        pkg, name = split_type(base) if "/" in base else (package, base)
        out.append(f"{pkg}/{name}")
    return out


def schema_text(type_name: str, read: ReadDefinition = installed_definition) -> str:
    """The ros2msg schema of ``type_name`` ('pkg/msg/Name'): its definition, then its dependencies'."""
    package, name = split_type(type_name)
    main = read(package, name)
    parts = [main.rstrip("\n")]
    seen = {f"{package}/{name}"}

    def visit(definition: str, pkg: str) -> None:
        for dep in field_types(definition, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, dep_name = split_type(dep)
            text = read(dep_pkg, dep_name)
            parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip()}")
            visit(text, dep_pkg)
    visit(main, package)
    return "\n".join(parts) + "\n"


@lru_cache(maxsize=None)
def installed_schema_text(type_name: str) -> str:
    """``schema_text`` from the installed definitions (cached: they do not change while running)."""
    return schema_text(type_name)
