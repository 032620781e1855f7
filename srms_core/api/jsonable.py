"""JSON without invalid tokens: the one conversion every JSON output goes through (stdlib
only, so that a client such as ``srms-query`` prints JSON without loading the solvers)."""
from __future__ import annotations

import math

__all__ = ["json_safe"]


def json_safe(doc):
    """A copy of a JSON-ready document with non-finite floats as None (JSON has no
    NaN or Infinity; ``json.dumps`` would write the invalid tokens)."""
    if isinstance(doc, float):
        return doc if math.isfinite(doc) else None
    if isinstance(doc, dict):
        return {k: json_safe(v) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [json_safe(v) for v in doc]
    return doc
