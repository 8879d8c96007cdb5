"""Message classes by type name, and messages as plain dicts."""

from __future__ import annotations

import importlib
from typing import Any


def message_class(msgtype: str) -> Any:
    """The message class of ``pkg/msg/Type`` (raises ImportError / AttributeError if unknown)."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def message_dict(msg: Any) -> dict[str, Any]:
    """Flat JSON-safe dict of a message's fields (arrays as lists)."""
    out: dict[str, Any] = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        is_array = hasattr(value, "__len__") and not isinstance(value, str)
        out[name] = list(value) if is_array else value
    return out
