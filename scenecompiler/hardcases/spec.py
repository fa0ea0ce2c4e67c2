"""What a hard case states: the property it checks, its per-pixel tolerance and the plugin guard
(docs/model.md §7); :mod:`.cases` fills :data:`.cases.CASES` with these records.

Tolerance per pixel (``Tol``)::

    |render - reference| <= atol + rtol * |reference| + spread

- rtol (relative): float32 rounding through the model's few dozen operations; default 2^-16
  (~1.5e-5 = 256 ulps of the value; measured worst is below 2^-19).
- atol (absolute): a floor for values near 0, default 2^-22 (2.4e-7).
- spread (``sens=True``, the condition of the model at that pixel): the largest change of the
  float64 reference when its inputs move by float32-sized errors -- each normal component by
  +-2^-20 and the point by +-2^-20 of its distance to the eye along each axis (16 float32 ulps of a
  unit vector; a float32 R.E, N.H, L.N or -L.A_s carries a few ulps).  This is what makes
  x^n with n = 1e4 tolerate ~n * 2^-20 * ks (n amplifies the relative error of x by n) and n = 1e9
  tolerate ks (n * 2^-24 = 60 >> 1: float32 cannot resolve the lobe at all; only finiteness and
  the range [0, ks*Cs] are checked there).  Cases whose edge values are exact in float32 (L.N = +-1e-7,
  d = 0, the cutoff cosine 0, R.E = 1) use sens=False: those must agree to rtol.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass(frozen=True)
class Tol:
    rtol: float = 2.0 ** -16
    atol: float = 2.0 ** -22
    sens: bool = False
    why: str = "float32 rounding only"

    def text(self) -> str:
        s = f"rel {self.rtol:.2g} + abs {self.atol:.2g}"
        if self.sens:
            s += " + spread(16 ulp)"
        return f"{s}: {self.why}"


EXACT = Tol(why="the edge values are exact in float32: only rounding allowed")
SENS = Tol(sens=True, why="rounding plus the model's own spread")


@dataclass(frozen=True)
class Case:
    name: str
    prop: str                       # the property checked, one sentence
    body: str                       # USD prims under /World (lights, shapes, looks)
    tol: Tol = EXACT
    guard: str = "-"                # the plugin guard exercised ('-': none needed)
    res: int = 5
    half: float = 1.5               # orthographic half-width (scene units)
    camera: Optional[str] = None    # a whole Camera prim instead of the default orthographic one
    mpu: float = 1.0
    clamp: bool = True
    local: bool = True
    two_sided: bool = False
    extra: dict = field(default_factory=dict)   # closed-form checks read by the test: {"centre": (r, g, b)}
