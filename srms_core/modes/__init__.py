"""Modes and fits: exact mode shapes (Section 3), generalised mass (Section 4), polynomial fits
(Section 6.2), the Link-1 correction (Section 6.4), and the Ritz and Craig-Bampton bases of
the reduced model.

The names below load on first use (:mod:`srms_core.exports`)."""
from ..exports import lazy_exports

#: submodule -> its public names
PUBLIC = {
    "shapes": ("ModeSet", "compute_modes", "poly_fit"),
    "ritz_basis": ("ModeBasis", "mode_basis"),
    "craig_bampton": ("craig_bampton_basis",),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
