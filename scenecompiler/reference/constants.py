"""The reference's shared numbers (docs/model.md §2, §7): the shadow-ray offset, the d = 0 rule's
distance and the float32 ceiling of an unclamped colour.  Imports nothing, so every module of the
reference can use them."""
from __future__ import annotations

#: The default shadow-ray offset eps as a fraction of the scene's scale (:mod:`.shading`'s docstring; also
#: :mod:`.visibility`'s float32-origin rays).
SHADOW_EPS_REL = 1e-5
#: below this distance (metres) a light is at the shading point (docs/model.md §7)
D_ZERO = 1e-12
#: float32's largest finite value: the ceiling of an unclamped I (docs/model.md §7)
FLOAT32_MAX = 3.4028234663852886e38
