"""fpj shop tools without the simulator: fpj-bag, fpj-replay, fpj-sysid."""

from __future__ import annotations
