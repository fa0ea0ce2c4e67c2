"""The documentation of the ``phong`` BSDF (docs/model.md §3): the plugin page that Mitsuba shows as
the class docstring, with its parameters, the physical model, the energy policy, the sampling and
the classic-mode attributes; :mod:`phong_plugin.bsdf` sets it as ``PhongBSDF.__doc__``."""

DOC = r"""
    .. _bsdf-phong:

    Modified Phong BSDF (:monosp:`phong`)
    -------------------------------------

    .. pluginparameters::

     * - diffuse_reflectance
       - |spectrum| or |texture|
       - Diffuse reflectance kd (bitmap and other textures accepted).
         (Default: 0.5)

     * - specular_reflectance
       - |spectrum| or |texture|
       - Specular reflectance ks. (Default: 0.0)

     * - exponent
       - |float| or |texture|
       - Specular exponent n >= 0 (any size: 1e9 is fine). (Default: 32.0)

     * - lobe
       - |string|
       - ``phong`` (lobe around the mirror direction R(wi)) or ``blinn``
         (lobe of the half vector around the normal). (Default: ``phong``)

     * - two_sided
       - |bool|
       - Shade the back side like the front side (both directions are
         mirrored to the upper hemisphere). Otherwise eval, pdf and sample
         are zero below the horizon. (Default: |false|)

     * - ambient_reflectance
       - |spectrum| or |texture|
       - Classic-mode ambient coefficient ka; not used by eval/sample.
         (Default: the diffuse_reflectance object itself)

     * - emission
       - |spectrum| or |texture|
       - Classic-mode emission e; not used by eval/sample (a BSDF does not
         emit: give the shape an ``area`` emitter in physical mode).
         (Default: 0.0)

    Physical model (docs/model.md §3; Lafortune & Willems 1994), in the
    local shading frame, wi and wo pointing away from the surface:

    .. math::

        f(w_i, w_o) \cos\theta_o = \Big[\frac{k_d}{\pi}
            + k_s\,C(n)\,\max(0, c)^n\Big]\cos\theta_o,
        \qquad \cos\theta_i > 0,\ \cos\theta_o > 0 \text{ (else 0)}

    * phong: c = R(wi).wo with R(wi) = (-wi.x, -wi.y, wi.z),
      C(n) = (n+2)/(2 pi). At normal incidence the specular albedo is
      exactly ks; at other angles it is smaller (part of the lobe lies
      below the horizon and cos(theta_o) < cos(alpha)).
    * blinn: c = N.H, H = normalize(wi + wo), with the *exact*
      normal-incidence normalisation (Giesen 2009)
      C(n) = (n+2)(n+4) / (8 pi (2^(-n/2) + n)), so that the specular
      albedo at normal incidence is exactly ks (the popular (n+8)/(8 pi)
      is its large-n approximation).
    * x^0 = 1 and 0^0 = 1 as in docs/model.md §2: for n = 0 the phong lobe is the
      constant 1 over the upper hemisphere, i.e. a second Lambertian ks/pi.

    What ``eval`` returns is f * cos(theta_o) as every Mitsuba BSDF does.

    Energy policy: per channel, where kd + ks > 1 both kd and ks of that
    channel are scaled by 1/(kd + ks) (evaluated at each point, so it also
    holds for textures). A :class:`PhongEnergyWarning` is issued once per
    object when eval/sample/pdf are first used with constant values (or
    texture maxima) whose sum exceeds 1; not at load time, because classic
    renders use kd and ks as given, where kd + ks > 1 is common. With kd + ks <= 1 the
    BSDF's albedo is <= 1 for every incident direction (tested by a white
    furnace). The classic attributes below return the *unscaled* values.

    Sampling (``sample``, ``pdf``): a mixture of cosine-weighted hemisphere
    sampling (diffuse) and exact inversion of the cos^n lobe
    (cos(alpha) = u^(1/(n+1)), pdf (n+1)/(2 pi) cos^n(alpha)) around R(wi)
    for phong, or of the half vector around N for blinn (pdf divided by
    4 wo.H); directions that land below the horizon are rejected (weight 0,
    the pdf is the density of the accepted ones). The specular lobe is
    chosen with probability lum(ks) / (lum(kd) + lum(ks)), luminance of the
    reflectances evaluated at the shading point (textures included).
    Everything is stable for huge n (1e4..1e9): x^n is exp(n log x) with
    log x taken from 1 - x computed without cancellation.

    Components: 0 = GlossyReflection (the lobe), 1 = DiffuseReflection;
    both FrontSide, plus BackSide when two_sided. A BSDFContext that
    disables one restricts eval, pdf and sample to the other, as Mitsuba's
    built-ins do. Differentiable parameters (``mi.traverse``):
    ``diffuse_reflectance.value``, ``specular_reflectance.value``,
    ``exponent.value`` (names of the child textures' own parameters, e.g.
    ``diffuse_reflectance.data`` for a bitmap), and ``ambient_reflectance.*``
    only when it is a separate object, ``emission.*``.

    Classic interface (read by the ``phong_local`` integrator):
    ``eval_attribute_3(name, si)`` for ambient_reflectance,
    diffuse_reflectance, specular_reflectance and emission (mi.Color3f);
    ``eval_attribute_1(name, si)`` for exponent and lobe (0.0 phong,
    1.0 blinn); ``has_attribute(name)``; Python attributes ``has_ambient``,
    ``has_specular``, ``has_emission`` (False only for a constant 0) and
    ``lobe`` (str). In spectral variants eval_attribute_3 returns the RGB
    value given for constant colours (as loaded; after a ``traverse`` update
    and for textures it is ``texture.eval_3``); in mono variants it is the
    luminance in all three channels, as Mitsuba's mono mode stores colours.

    Not modelled: transmission, Fresnel, anisotropy, polarisation (the
    plugin is not meant for ``*_polarized`` variants).

    .. tabs::

        .. code-tab:: python

            'type': 'phong',
            'diffuse_reflectance': {'type': 'rgb', 'value': [0.2, 0.4, 0.7]},
            'specular_reflectance': 0.3,
            'exponent': 80.0,
            'lobe': 'phong'

        .. code-tab:: xml

            <bsdf type="phong">
                <rgb name="diffuse_reflectance" value="0.2, 0.4, 0.7"/>
                <float name="specular_reflectance" value="0.3"/>
                <float name="exponent" value="80"/>
            </bsdf>
"""
