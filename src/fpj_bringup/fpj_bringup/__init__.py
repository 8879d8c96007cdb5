"""fpj tooling: weld recorder, bag CLI (fpj-bag), in-process graph runner, main job, campaign."""

from __future__ import annotations
