"""``scenecompiler bench``: error against time for integrators, samplers, spp and variants, in one run.

For every scene it renders, after a warm-up and with ``dr.sync_thread()``, a
sweep of samples per pixel with

==================  ============================================================================
``phong_local``     our classic integrator on the *classic equivalent* of the scene (below):
                    a deterministic sum over the lights, no sampling noise
``direct``          Mitsuba's ``direct`` with our ``phong`` BSDF and ``phong_*`` emitters
                    (physical mode, docs/model.md §3)
``path``            Mitsuba's ``path``, ``max_depth = 2`` (direct lighting only, so it estimates
                    the same image as ``direct`` and the float64 reference: see "choices")
``direct_builtin``  ``direct`` with Mitsuba's own ``diffuse`` (ks = 0) / ``roughplastic`` (ks > 0)
                    BSDFs and ``point`` / ``spot`` / ``directional`` emitters: the baseline
``path_builtin``    ``path`` (``max_depth = 2``) on the same built-in scene
==================  ============================================================================

in every variant that works here (``cuda_ad_rgb``, ``llvm_ad_rgb``, ``scalar_rgb``),
with two samplers:

- ``stratified`` without jitter (the project's default for square spp, see
  :func:`scenecompiler.mitsuba.sensor.sampler_dict`): the camera samples are
  the stratum centres, so the error is measured against the float64
  reference (:func:`scenecompiler.reference.reference_image`) at exactly
  those points.  Mitsuba's stratified sampler puts *every* dimension on
  stratum centres, the light choice of ``direct``/``path`` included: with
  ``spp = N^2`` the light index is ``floor(count * (i + 0.5) / N)``, so at
  1, 4 and 16 spp only 1, 2 and 4 of 8 lights are ever chosen (a biased
  image) and from 64 spp on each light gets exactly spp/8 samples per pixel
  (the error then shrinks much faster than 1/sqrt(spp)).
- ``independent`` (Mitsuba's default sampler): plain Monte Carlo,
  RMSE ~ 1/sqrt(spp).  The camera samples are random, so the reference at
  the same samples is rendered by Mitsuba itself (``per_light`` below).
  ``phong_local`` is benched with the stratified sampler only: it draws no
  sample besides the camera's, so its cost does not depend on the sampler.

References (``reference_kind`` in bench.json):

- ``float64``: the float64 model, docs/model.md §3 direct lighting, at the
  stratum centres (stratified sampler; our BSDF, and the built-in scene
  when it has the model's BRDF and emitters: ``diffuse`` and point or
  directional lights only).
- ``float64_classic``: the float64 classic model of the classic equivalent
  (``phong_local`` when the equivalent differs from docs/model.md §3, see below).
- ``per_light``: the sum over lights of one-light ``direct`` renders of the
  same scene (ours, or the built-in one) with the same sampler, seed and
  spp.  A point, spot or directional light on its own has no sampling
  noise (no light choice, nothing to sample on the light; BSDF samples
  cannot hit a delta light), so the sum is the exact direct lighting at the
  same camera samples, in Mitsuba's float32.  Used for the independent
  sampler, and for built-in scenes whose BRDF or spot profile is not the
  model's (``roughplastic`` is not modified Phong; Mitsuba's ``spot`` has a
  smooth falloff band).  bench.json's ``per_light_vs_float64_max_abs``
  checks it against the float64 model at 1 spp.

Classic equivalent (:func:`classic_equivalent`): kd := kd/pi,
ks := ks (n + 2) / (2 pi), lobe phong, attenuation inverse_square (point,
spot), no ambient (A = 0, Ca = 0, Cd = Cs = C), shadows on, clamp off, the
local viewer for perspective cameras (E = wo).  Then docs/model.md §2's diffuse
term is docs/model.md §3's kd/pi (N.L) C/d^2, term by term; the classic
*specular* term C ks S has no (N.L) factor while the physical f (N.L) has,
so with ks > 0 the two images differ on highlights
(``equivalence_max_abs`` in bench.json, the 1 spp float64 difference).
``phong_local`` is then measured against its own float64 classic
reference: each configuration against the exact image it computes, all
at the same camera samples, so "time to RMSE 1e-3" compares like with like.

Other choices: the physical scene drops the DomeLight ambient (docs/model.md §3's
reference has no environment integration); ``path`` uses ``max_depth = 2``
so that path = direct lighting and the same references apply (full global
illumination would need a converged path-traced reference per spp point);
``roughplastic`` takes ``diffuse_reflectance = kd``, Beckmann roughness
``alpha = sqrt(2 / (n + 2))`` (the Phong/Beckmann correspondence of Walter et
al. 2007) and the interior IOR whose normal-incidence Fresnel reflectance is
mean(ks).

Timing: scene load (``compile``) apart from rendering; the first render
(tracing and JIT compilation) is reported as ``first_render`` and not
counted; ``render`` is the median of ``repeats`` renders with the same seed
(the same kernel; one render when the first took over 0.5 s), each waited
for with ``dr.sync_thread()``.  Big sweeps render in passes of at most
:data:`MAX_WAVEFRONT` camera samples (Mitsuba's ``samples_per_pass``).  Efficiency =
1 / (MSE * render seconds).  Time to RMSE 1e-3: log-log interpolation
between the sweep points around 1e-3, or, when the sweep ends above it, the
last point extrapolated with RMSE ~ 1/sqrt(time) (Monte Carlo).  Small
images are dominated by the per-render launch cost, so the headlines also
give a big-image estimate: the spp each integrator needs for RMSE 1e-3 (from
the sweep, in spp: per-pixel noise does not depend on the image size) times
its per-spp cost measured on the reference-cost image (1 megapixel by
default), against ``phong_local``'s measured 1 spp render there.

Reference cost: a ``reference_cost_width``-square 1 spp float64 reference
(classic equivalent, and physical) against the 1 spp renders of the same
image; best of several runs for both (the machine may be shared).
"""

#: The method as the report shows it (this module's docstring).
METHOD: str = __doc__
