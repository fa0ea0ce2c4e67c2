"""The ``phong`` BSDF: energy-normalised modified Phong (docs/model.md §3).

One class per Mitsuba variant is built by :func:`_build_class` (it subclasses
that variant's ``mi.BSDF`` and uses that variant's types), and
:func:`register` registers it as ``phong`` for the active variant. Call
``register()`` again after every ``mi.set_variant`` (``phong_plugin.register()``
does this for all plugins).
"""
from __future__ import annotations

import importlib
import math
import warnings

from .bsdf_doc import DOC
from .light_params import bool_param, pow_cos

__all__ = ["register", "get_class", "PhongEnergyWarning", "CLASSIC_ATTRIBUTES_3", "CLASSIC_ATTRIBUTES_1"]

#: Names served by ``eval_attribute_3`` (mi.Color3f) for the classic integrator.
CLASSIC_ATTRIBUTES_3 = ("ambient_reflectance", "diffuse_reflectance", "specular_reflectance", "emission")
#: Names served by ``eval_attribute_1`` (mi.Float): ``lobe`` is 0.0 for phong, 1.0 for blinn.
CLASSIC_ATTRIBUTES_1 = ("exponent", "lobe")

_LOBES = {"phong": 0.0, "blinn": 1.0}
_CLASSES: dict[str, type] = {}


class PhongEnergyWarning(RuntimeWarning):
    """kd + ks > 1 in some channel: the physical BSDF scales that channel down."""


def _build_class(variant: str) -> type:
    """The ``phong`` BSDF class for ``variant`` (one class per variant)."""
    import drjit as dr
    import mitsuba

    mi = importlib.import_module(f"mitsuba.{variant}")
    Flags = mitsuba.BSDFFlags
    ParamFlags = mitsuba.ParamFlags
    Type = mitsuba.Properties.Type
    is_rgb, is_spectral = bool(mi.is_rgb), bool(mi.is_spectral)
    INV_PI = 1.0 / math.pi
    INV_2PI = 0.5 / math.pi
    INV_8PI = 0.125 / math.pi

    def scalar(x) -> float:
        # Texture.mean()/max() give a width-1 array in JIT variants, a float in scalar ones.
        try:
            return float(x)
        except TypeError:
            return float(x[0])

    is_scalar = variant.startswith("scalar")

    def full(T, v, si):
        # A value of type T broadcast to the width of si (ragged-safe: uses si.wi).
        return T(v) if is_scalar else dr.full(T, v, dr.width(si.wi))

    def tex_max(tex) -> float:
        # Texture.max() is not implemented by every texture (bitmap): 0 = unknown.
        try:
            return scalar(tex.max())
        except RuntimeError:
            return 0.0

    def luminance(v, si):
        if is_rgb:
            return mi.luminance(v)
        if is_spectral:
            return mi.luminance(v, si.wavelengths)
        return v[0]

    def expm1(t):
        # exp(t) - 1 for t <= 0 without cancellation: sampling n = 1e9 gives
        # t = log(u)/(n+1) ~ -1e-9, where exp(t) rounds to 1.
        series = t * (1.0 + t * (0.5 + t * (1.0 / 6.0 + t * (1.0 / 24.0 + t * (1.0 / 120.0)))))
        return dr.select(t > -0.1, series, dr.exp(t) - 1.0)

    def pow_lobe(c, d, n):
        """max(0, c)^n, where d = 1 - c is computed without cancellation (a squared norm, >= 0): n up to
        1e9 and c within 1e-9 of 1 (light_params.pow_cos, which the spot factor uses too)."""
        # 0^0 = 1 (docs/model.md §2): n * log(0) would be 0 * -inf = NaN, hence a select.
        return dr.select(n == 0.0, 1.0, pow_cos(c, d, n))

    def lobe_frame_direction(u, n):
        """Direction around +Z with density (n+1)/(2 pi) cos^n(alpha), exact inversion."""
        # cos(alpha) = u.x^(1/(n+1)); d = 1 - cos(alpha) = -expm1(log(u.x)/(n+1)).
        # u.x = 0 gives log = -inf, t = -inf, d = 1 (alpha = 90 degrees): finite.
        t = dr.log(u.x) / (n + 1.0)
        d = dr.clip(-expm1(t), 0.0, 1.0)
        sin_a = dr.safe_sqrt(d * (2.0 - d))
        s, c = dr.sincos(dr.two_pi * u.y)
        return mi.Vector3f(sin_a * c, sin_a * s, 1.0 - d)

    class PhongBSDF(mi.BSDF):
        __doc__ = DOC

        def __init__(self, props: "mi.Properties") -> None:
            mi.BSDF.__init__(self, props)
            self._rgb_const: dict[str, tuple[float, float, float]] = {}
            self._params_changed = False
            self._warned = False

            def reflectance(name: str, default: float, unbounded: bool = False):
                if name in props and props.type(name) in (Type.Float, Type.Color):
                    v = props.get(name)
                    self._rgb_const[name] = (float(v),) * 3 if props.type(name) == Type.Float \
                        else tuple(float(x) for x in v)
                elif name not in props:
                    self._rgb_const[name] = (float(default),) * 3
                if unbounded:
                    return props.get_unbounded_texture(name, default)
                return props.get_texture(name, default)

            self.m_diffuse = reflectance("diffuse_reflectance", 0.5)
            self.m_specular = reflectance("specular_reflectance", 0.0)
            self.m_exponent = props.get_unbounded_texture("exponent", 32.0)
            self.m_emission = reflectance("emission", 0.0, unbounded=True)
            if "ambient_reflectance" in props:
                self.m_ambient = reflectance("ambient_reflectance", 0.5)
            else:
                # Same object, so optimising kd also moves ka (docs/model.md §8).
                self.m_ambient = self.m_diffuse
                if "diffuse_reflectance" in self._rgb_const:
                    self._rgb_const["ambient_reflectance"] = self._rgb_const["diffuse_reflectance"]
            lobe = str(props.get("lobe", "phong")).lower()
            if lobe not in _LOBES:
                raise ValueError(f"phong: lobe must be 'phong' or 'blinn', got {lobe!r}")
            self.lobe: str = lobe
            self.two_sided: bool = bool_param("phong", props, "two_sided", False)
            # light linking (docs/model.md §4.2): the class of the shapes this BSDF is bound to, whose bit
            # in a light's link_mask says whether it lights them (-1: no class, lit by every light)
            # and (shadow linking) the class whose bit in a light's shadow_mask says whether they shadow it
            for name in ("link_class", "shadow_class"):
                c = float(props[name]) if name in props else -1.0
                if not (c == -1.0 or (0.0 <= c < 24.0 and c == int(c))):
                    raise ValueError(f"phong: {name} must be an integer in [0, 24) (got {c})")
                setattr(self, name, c)
            # n >= 0 and finite (docs/model.md §2): a NaN or infinite exponent made eval and pdf NaN
            if not self.m_exponent.is_spatially_varying() and not (0.0 <= scalar(self.m_exponent.mean()) < math.inf):
                raise ValueError(f"phong: exponent must be finite and >= 0, got {scalar(self.m_exponent.mean())}")

            sides = Flags.FrontSide | (Flags.BackSide if self.two_sided else Flags(0))
            varying = any(t.is_spatially_varying() for t in (self.m_diffuse, self.m_specular, self.m_exponent))
            extra = Flags.SpatiallyVarying if varying else Flags(0)
            glossy = Flags.GlossyReflection | sides | extra
            diffuse = Flags.DiffuseReflection | sides | extra
            self.m_components = [glossy, diffuse]
            self.m_flags = glossy | diffuse
            self._update()

        # ---------------------------------------------------------- helpers
        @staticmethod
        def _is_zero(tex) -> bool:
            """True only for a constant 0 that is not being differentiated."""
            if tex.is_spatially_varying() or tex_max(tex) != 0.0:
                return False
            params = mitsuba.traverse(tex)
            return not any(dr.grad_enabled(params[k]) for k in params.keys())

        def _update(self) -> None:
            self.has_specular: bool = not self._is_zero(self.m_specular)
            self.has_ambient: bool = not self._is_zero(self.m_ambient)
            self.has_emission: bool = not self._is_zero(self.m_emission)
            self.has_diffuse: bool = not self._is_zero(self.m_diffuse)
            kd_c = self._rgb_const.get("diffuse_reflectance")
            ks_c = self._rgb_const.get("specular_reflectance")
            if kd_c is not None and ks_c is not None and not self._params_changed:
                worst = max(a + b for a, b in zip(kd_c, ks_c))
                what = f"kd + ks = {worst:g} in some channel"
            else:
                # Textures (or values changed through traverse): sum of the maxima, a bound.
                kd_max, ks_max = tex_max(self.m_diffuse), tex_max(self.m_specular)
                worst = kd_max + ks_max
                what = f"kd + ks may reach {kd_max:g} + {ks_max:g}"
            self._energy_excess = what if worst > 1.0 + 1e-6 else None

        def _warn_energy(self) -> None:
            # Warn when the physical model is first used (traced), not at load time:
            # classic renders (phong_local) use kd, ks as given, where kd + ks > 1 is
            # common and harmless. Once per object, not at every optimiser step.
            if self._energy_excess is not None and not self._warned:
                self._warned = True
                warnings.warn(
                    f"phong: {self._energy_excess} > 1; the physical BSDF scales kd and ks by "
                    f"1/(kd + ks) in each channel where the sum exceeds 1 (energy conservation, docs/model.md §3)",
                    PhongEnergyWarning, stacklevel=3)

        def _coefficients(self, si, active):
            """Physical (energy-scaled) kd, ks and n at si."""
            self._warn_energy()
            kd = self.m_diffuse.eval(si, active)
            if not self.has_specular:
                # Only kd: clamp each channel at 1 (the policy with ks = 0).
                return dr.minimum(kd, 1.0), None, None
            ks = self.m_specular.eval(si, active)
            n = dr.maximum(self.m_exponent.eval_1(si, active), 0.0)
            s = dr.rcp(dr.maximum(kd + ks, 1.0))
            return kd * s, ks * s, n

        def _enabled(self, ctx):
            # A lobe whose coefficient is a constant 0 is left out of the traced code.
            spec = ctx.is_enabled(Flags.GlossyReflection, 0) and self.has_specular
            diff = ctx.is_enabled(Flags.DiffuseReflection, 1) and (self.has_diffuse or not spec)
            return spec, diff

        def _flip(self, si, wo):
            """(wi, wo, cos_i, cos_o, flipped): two-sided mirrors both to the upper side."""
            wi = si.wi
            cos_i, cos_o = wi.z, wo.z
            if not self.two_sided:
                return wi, wo, cos_i, cos_o, None
            flip = cos_i < 0.0
            sgn = dr.select(flip, -1.0, 1.0)
            wi = mi.Vector3f(wi.x, wi.y, wi.z * sgn)
            wo = mi.Vector3f(wo.x, wo.y, wo.z * sgn)
            return wi, wo, cos_i * sgn, cos_o * sgn, flip

        def _lobe(self, wi, wo, n):
            """(lobe value max(0,c)^n, lobe sampling pdf) for wi, wo above the horizon."""
            if self.lobe == "phong":
                r = mi.Vector3f(-wi.x, -wi.y, wi.z)
                c = dr.dot(r, wo)
                # 1 - R.wo = |R - wo|^2 / 2 for unit vectors, free of cancellation.
                d = dr.squared_norm(r - wo) * 0.5
                v = pow_lobe(c, d, n)
                pdf = (n + 1.0) * INV_2PI * v
                # n = 0 is sampled as a Lambertian (the lobe is 1 on the whole hemisphere).
                pdf = dr.select(n == 0.0, wo.z * INV_PI, pdf)
                return v, pdf
            s = wi + wo
            # hard case: grazing wi, wo (z ~ 1e-30) make |s|^2 underflow in float32 (inf/NaN eval and
            # pdf); scale s by its largest component first, and keep every denominator non-zero
            # (scalar variants evaluate both branches of a select).
            m = dr.maximum(dr.maximum(dr.abs(s.x), dr.abs(s.y)), dr.abs(s.z))
            m = dr.select(m > 0.0, m, 1.0)
            t = s * dr.rcp(m)
            lt = dr.norm(t)
            lt_safe = dr.select(lt > 0.0, lt, 1.0)
            # 1 - H.z = (t.x^2 + t.y^2) / (|t| (|t| + t.z)), free of cancellation (scale-free).
            den = lt_safe * (lt_safe + t.z)
            d = (t.x * t.x + t.y * t.y) / dr.select(den > 0.0, den, 1.0)
            v = pow_lobe(t.z / lt_safe, d, n)
            # pdf(h) = (n+1)/(2 pi) (N.H)^n and dwo/dh = 4 (wo.H) = 2 |s|.
            ls = m * lt_safe
            pdf = (n + 1.0) * INV_2PI * v / (2.0 * dr.select(ls > 0.0, ls, 1.0))
            return v, pdf

        def _norm(self, n):
            if self.lobe == "phong":
                return (n + 2.0) * INV_2PI
            return (n + 2.0) * INV_8PI * (n + 4.0) / (n + dr.exp2(-0.5 * n))

        def _eval_pdf(self, ctx, si, wo, active):
            spec_on, diff_on = self._enabled(ctx)
            wi, wo, cos_i, cos_o, _ = self._flip(si, wo)
            active = active & (cos_i > 0.0) & (cos_o > 0.0)
            kd, ks, n = self._coefficients(si, active)
            p_spec = self._p_spec(kd, ks, si, spec_on, diff_on)
            f, pdf = self._mixture(wi, wo, kd, ks, n, p_spec, spec_on, diff_on)
            value = dr.select(active, f * cos_o, 0.0)
            pdf = dr.select(active, pdf, 0.0)
            return value, pdf

        def _mixture(self, wi, wo, kd, ks, n, p_spec, spec_on, diff_on):
            """(f, pdf) of the enabled lobes for wi, wo in the upper hemisphere (f without cos)."""
            f = dr.zeros(mi.Spectrum, dr.width(wo))
            pdf = mi.Float(0.0)
            if diff_on:
                f = kd * INV_PI
                pdf = (1.0 - p_spec) * wo.z * INV_PI if spec_on else wo.z * INV_PI
            if spec_on:
                v, lpdf = self._lobe(wi, wo, n)
                f = f + ks * (self._norm(n) * v)
                pdf = pdf + p_spec * lpdf if diff_on else lpdf
            return f, pdf

        def _p_spec(self, kd, ks, si, spec_on, diff_on):
            if not spec_on:
                return mi.Float(0.0)
            if not diff_on:
                return mi.Float(1.0)
            ls, ld = luminance(ks, si), luminance(kd, si)
            tot = ls + ld
            return dr.select(tot > 0.0, ls / dr.select(tot > 0.0, tot, 1.0), 0.0)

        # ------------------------------------------------------ BSDF interface
        def eval(self, ctx, si, wo, active=True):
            return self._eval_pdf(ctx, si, wo, active)[0]

        def pdf(self, ctx, si, wo, active=True):
            return self._eval_pdf(ctx, si, wo, active)[1]

        def eval_pdf(self, ctx, si, wo, active=True):
            return self._eval_pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            spec_on, diff_on = self._enabled(ctx)
            bs = dr.zeros(mi.BSDFSample3f)
            wi, _, cos_i, _, flip = self._flip(si, si.wi)
            active = active & (cos_i > 0.0)
            if not (spec_on or diff_on):
                return bs, dr.zeros(mi.Spectrum)
            kd, ks, n = self._coefficients(si, active)
            p_spec = self._p_spec(kd, ks, si, spec_on, diff_on)
            wo = mi.warp.square_to_cosine_hemisphere(sample2)
            choose_spec = mi.Bool(False)
            if spec_on:
                local = lobe_frame_direction(sample2, n)
                if self.lobe == "phong":
                    r = mi.Vector3f(-wi.x, -wi.y, wi.z)
                    wo_s = mi.Frame3f(r).to_world(local)
                    wo_s = dr.select(n == 0.0, wo, wo_s)
                else:
                    h = local
                    wi_h = dr.dot(wi, h)
                    wo_s = 2.0 * wi_h * h - wi
                    # A half vector facing away from wi (possible near grazing
                    # incidence) reflects to a wo whose own half vector is -h:
                    # reject it, the pdf only counts h with wi.h > 0.
                    spec_ok = wi_h > 0.0
                choose_spec = sample1 < p_spec
                wo = dr.select(choose_spec, wo_s, wo)
                if self.lobe == "blinn":
                    active = active & dr.select(choose_spec, spec_ok, True)
            # eval/pdf of the whole (enabled) mixture at the sampled direction,
            # in the flipped frame, so that weight = eval / pdf exactly.
            cos_o = wo.z
            f, pdf = self._mixture(wi, wo, kd, ks, n, p_spec, spec_on, diff_on)
            ok = active & (cos_o > 0.0) & (pdf > 0.0)
            # hard case: scalar variants evaluate both branches: never divide by a zero pdf.
            weight = dr.select(ok, f * (cos_o / dr.select(pdf > 0.0, pdf, 1.0)), 0.0)
            if flip is not None:
                wo = mi.Vector3f(wo.x, wo.y, dr.select(flip, -wo.z, wo.z))
            bs.wo = wo
            bs.pdf = dr.select(ok, pdf, 0.0)
            bs.eta = 1.0
            bs.sampled_component = dr.select(choose_spec, mi.UInt32(0), mi.UInt32(1))
            bs.sampled_type = dr.select(choose_spec, mi.UInt32(int(Flags.GlossyReflection)),
                                        mi.UInt32(int(Flags.DiffuseReflection)))
            return bs, weight

        def eval_pdf_sample(self, ctx, si, wo, sample1, sample2, active=True):
            value, pdf = self._eval_pdf(ctx, si, wo, active)
            bs, weight = self.sample(ctx, si, sample1, sample2, active)
            return value, pdf, bs, weight

        def eval_diffuse_reflectance(self, si, active=True):
            return self._coefficients(si, active)[0]

        # ------------------------------------------------ classic attributes
        def has_attribute(self, name, active=True):
            return mi.Bool(name in CLASSIC_ATTRIBUTES_3 or name in CLASSIC_ATTRIBUTES_1)

        def _texture(self, name):
            tex = {"ambient_reflectance": self.m_ambient, "diffuse_reflectance": self.m_diffuse,
                   "specular_reflectance": self.m_specular, "emission": self.m_emission,
                   "exponent": self.m_exponent}.get(name)
            if tex is None:
                raise ValueError(f"phong: no attribute {name!r}; known: "
                                 f"{', '.join(CLASSIC_ATTRIBUTES_3 + CLASSIC_ATTRIBUTES_1)}")
            return tex

        def eval_attribute(self, name, si, active=True):
            if name == "lobe":
                return full(mi.UnpolarizedSpectrum, _LOBES[self.lobe], si)
            return self._texture(name).eval(si, active)

        def eval_attribute_1(self, name, si, active=True):
            if name == "lobe":
                return full(mi.Float, _LOBES[self.lobe], si)
            tex = self._texture(name)
            if name == "exponent":
                return tex.eval_1(si, active)
            return dr.mean(self.eval_attribute_3(name, si, active))

        def eval_attribute_3(self, name, si, active=True):
            tex = self._texture(name)
            if is_spectral and name in self._rgb_const and not tex.is_spatially_varying():
                # eval_3 of an srgb spectrum returns its spectral-model coefficients, not RGB.
                return full(mi.Color3f, self._rgb_const[name], si)
            return tex.eval_3(si, active)

        # ------------------------------------------------------- parameters
        def traverse(self, callback):
            flags = ParamFlags.Differentiable
            callback.put("diffuse_reflectance", self.m_diffuse, flags)
            callback.put("specular_reflectance", self.m_specular, flags)
            callback.put("exponent", self.m_exponent, flags)
            if self.m_ambient is not self.m_diffuse:
                callback.put("ambient_reflectance", self.m_ambient, flags)
            callback.put("emission", self.m_emission, flags)

        def parameters_changed(self, keys=[]):
            self._params_changed = True
            self._rgb_const.clear()  # the constants given at load time may be stale now
            self._update()

        def to_string(self):
            return (f"PhongBSDF[lobe={self.lobe!r}, two_sided={self.two_sided},\n"
                    f"  diffuse_reflectance={self.m_diffuse},\n"
                    f"  specular_reflectance={self.m_specular},\n"
                    f"  exponent={self.m_exponent}]")

    PhongBSDF.__name__ = PhongBSDF.__qualname__ = "PhongBSDF"
    return PhongBSDF


def get_class(variant: str | None = None) -> type:
    """The ``phong`` BSDF class of ``variant`` (default: the active variant)."""
    import mitsuba

    variant = variant or mitsuba.variant()
    if variant is None:
        raise RuntimeError("phong_plugin.bsdf: set a Mitsuba variant first (mi.set_variant)")
    cls = _CLASSES.get(variant)
    if cls is None:
        cls = _CLASSES[variant] = _build_class(variant)
    return cls


def register() -> None:
    """Register the BSDF ``phong`` for the active Mitsuba variant."""
    import mitsuba

    cls = get_class()
    mitsuba.register_bsdf("phong", lambda props: cls(props))
