"""``phong_local``'s render pass at one sample per pixel through a box filter: the film written by the render kernel.

Mitsuba's ``SamplingIntegrator.render`` puts every sample into an image block (a
zeroed buffer of R, G, B, [A], W and the AOVs, one scatter-add per channel), hands
the block to the film, and develops the film in a second kernel (one lane per output
channel: two gathers and a division by W).  With one sample per pixel and a box
filter each pixel receives exactly one sample, of weight 1, so:

- the film's storage is the sample's values ``v`` as ``0 + v`` makes them (the same
  bits, except that -0 becomes +0);
- the developed image is the same values without W (``v / 1 = v``).

:func:`render` writes both from the render kernel itself, and hands the storage to
the film as its block: Mitsuba's ``ImageBlock.put_block`` adopts a block of the
film's own size while the film's storage is still the cleared literal, without a
copy.  The returned image, the film's storage and what ``film.develop()`` or
``film.bitmap()`` give afterwards are therefore bitwise those of Mitsuba's pass: the
same sampler calls in the same order, the same camera ray, the same ``sample()``
(tests/plugin/test_film_pass.py compares them on every shipped scene).  While differentiating (a
stored value carries derivatives) the values are added to cleared buffers, as in Mitsuba's block, so
forward and backward derivatives are Mitsuba's too (a value of 0 passes its derivative).  What goes
away is the zeroed buffer, the scatter-adds and the develop kernel: at 1 MP with the
many-lights bench's 8 lights, 41 ms -> 35 ms in one process (docs/performance.md, "Many lights").

Functions:

- :func:`unsupported`: why this pass does not apply to a render (None: it does);
- :func:`render`: the pass.

It applies only where every condition holds (JIT variant, Mitsuba's ``hdrfilm`` in
``rgb`` or ``rgba``, box filter, no sample border, one sample per pixel as the sampler counts
it (``ldsampler`` and ``orthogonal`` make 4 of 1), a developed result); anywhere else
``phong_local`` calls Mitsuba's own ``render``.
"""
from __future__ import annotations

import re
from typing import Any, Optional

import drjit as dr
import mitsuba as mi

__all__ = ["ENABLED", "unsupported", "render"]

#: False: every render goes through Mitsuba's own pass (the same bits): for tests and for timing
#: both forms in one process.
ENABLED = True

# HDRFilm does not expose its pixel format to Python but prints it; only these two are developed
# as plain copies of the stored colour (luminance and XYZ are converted by develop()).
_PIXEL_FORMAT = re.compile(r"^\s*pixel_format = (\w+),?\s*$", re.M)
_COPIED_FORMATS = ("rgb", "rgba")


def unsupported(sensor: Any, spp: int, develop: bool) -> Optional[str]:
    """Why the one-sample pass does not apply to ``render(scene, sensor, spp=spp, develop=develop)``;
    None where it does (``spp`` 0 means the sensor's sampler's count, as in Mitsuba)."""
    if not ENABLED:
        return "switched off (film_pass.ENABLED)"
    if not dr.is_jit_v(mi.Float):
        return "a scalar variant"
    if not develop:
        return "develop=False"
    film = sensor.film()
    if film.class_name() != "HDRFilm":
        return f"film {film.class_name()}"
    if mi.has_flag(film.flags(), mi.FilmFlags.Special):
        return "a special film"
    m = _PIXEL_FORMAT.search(str(film))
    if m is None or m.group(1) not in _COPIED_FORMATS:
        return f"pixel format {m.group(1) if m else '?'}"
    if not film.rfilter().is_box_filter():
        return f"reconstruction filter {film.rfilter().class_name()}"
    if film.sample_border():
        return "sample_border"
    sampler = sensor.sampler()
    if spp:
        # the count the sampler makes of it (ldsampler and orthogonal round 1 up to 4), on a copy
        sampler = sampler.clone()
        sampler.set_sample_count(spp)
    count = int(sampler.sample_count())
    if count != 1:
        return f"{count} samples per pixel"
    return None


def _plus_zero(v):
    # 0 + v in the block's accumulation turns -0 into +0; Dr.Jit folds an explicit v + 0.0 into v.
    return dr.select(v == 0.0, 0.0, v)


def render(integrator: Any, scene: Any, sensor: Any, seed: Any = 0, spp: int = 0,
           evaluate: bool = True) -> Any:
    """The developed image (height, width, channels) of one sample per pixel, the film's storage set.

    Mirrors Mitsuba's ``SamplingIntegrator::render`` and ``render_sample`` for this case, step
    by step: pixel (x, y) of the crop window takes sample position (x, y) + sampler.next_2d(),
    mapped to [0, 1]^2 over the crop window; an aperture sample only for sensors that need one;
    the time from the shutter; ``sample()`` with the sensor's medium; the value ray_weight * L.
    Call it only where :func:`unsupported` gives None.
    """
    film = sensor.film()
    sampler = sensor.sampler()
    if spp:
        sampler.set_sample_count(int(spp))
    alpha = mi.has_flag(film.flags(), mi.FilmFlags.Alpha)
    channels = film.prepare(integrator.aov_names())
    size, crop = film.crop_size(), film.crop_offset()
    w, h = int(size[0]), int(size[1])
    n = w * h
    # as Mitsuba's pass: the render's kernels apart from the scene's set-up (for timings)
    dr.sync_thread()
    sampler.set_samples_per_wavefront(1)
    sampler.seed(seed, n)

    idx = dr.arange(mi.UInt32, n)
    y = idx // w
    x = idx - y * w
    pos = mi.Vector2f(mi.Vector2i(mi.Int32(x), mi.Int32(y)) + mi.ScalarVector2i(int(crop[0]), int(crop[1])))
    scale = mi.ScalarVector2f(1.0) / mi.ScalarVector2f(w, h)
    offset = -mi.ScalarVector2f(float(crop[0]), float(crop[1])) * scale
    sample_pos = pos + sampler.next_2d()
    adjusted_pos = dr.fma(sample_pos, scale, offset)
    aperture_sample = sampler.next_2d() if sensor.needs_aperture_sample() else mi.Point2f(0.5)
    time = mi.Float(sensor.shutter_open())
    if sensor.shutter_open_time() > 0.0:
        time += sampler.next_1d() * sensor.shutter_open_time()
    ray, ray_weight = sensor.sample_ray_differential(time, mi.Float(0.0), adjusted_pos, aperture_sample)
    if ray.has_differentials:
        ray.scale_differential(1.0)   # Mitsuba's 1/sqrt(spp)
    spec, valid, aovs = integrator.sample(scene, sampler, ray, sensor.get_medium(), True)
    rgb = mi.Color3f(ray_weight * spec)

    colour = [rgb[0], rgb[1], rgb[2]]
    if alpha:
        colour.append(dr.select(valid, mi.Float(1.0), mi.Float(0.0)))
    stored = colour + [mi.Float(1.0)] + [mi.Float(a) for a in aovs]
    if len(stored) != channels:
        raise RuntimeError(f"phong_local: sample() gave {len(stored)} film channels, the film has {channels}")
    developed = colour + stored[len(colour) + 1:]

    # One scatter per buffer, of all its channels at once (the channels of a pixel are contiguous):
    # Dr.Jit launches a kernel before a second scatter into a buffer that still has one pending.
    if dr.grad_enabled(stored):
        # Differentiating: Mitsuba's own 0 + v (an add into a cleared buffer), whose derivative is v's
        # also where v = 0 (the select of _plus_zero has none there); it costs the buffers' clearing.
        data = dr.zeros(mi.Float, n * channels)
        dr.scatter_add(data, mi.ArrayXf(stored), idx)
        image = dr.zeros(mi.Float, n * len(developed))
        dr.scatter_add(image, mi.ArrayXf(developed), idx)
    else:
        data = dr.empty(mi.Float, n * channels)
        dr.scatter(data, mi.ArrayXf([_plus_zero(v) for v in stored]), idx)
        image = dr.empty(mi.Float, n * len(developed))
        dr.scatter(image, mi.ArrayXf([_plus_zero(v) for v in developed]), idx)

    block = mi.ImageBlock(mi.TensorXf(data, (h, w, channels)), mi.ScalarPoint2i(int(crop[0]), int(crop[1])),
                          film.rfilter())
    film.put_block(block)
    result = mi.TensorXf(image, (h, w, len(developed)))
    # The render kernel is launched here even with evaluate=False, as in Mitsuba's pass (its develop()
    # gathers from the block, which launches the kernel that fills it): an image left to evaluate later
    # would outlive a scene that the caller drops (mi.render(mi.load_dict(...))) and read freed memory.
    dr.eval(result)
    if evaluate:
        dr.sync_thread()
    return result
