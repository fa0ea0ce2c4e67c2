"""The hard-case suite: small USD scenes at the numerical edges of the model (docs/model.md §7).

Run ``python scenes_usd/hard/make_hard_scenes.py`` (or ``python -m scenecompiler.hardcases.generate``) to
(re)write ``scenes_usd/hard/*.usda``;
``tests/validation/test_hard_cases.py`` checks that the committed files are what this script writes, renders
every case with ``phong_local`` and compares it, pixel by pixel at Mitsuba's own hit points (the AOV
path), with the float64 reference (``scenecompiler.reference.shade_points``).

Each case states the property it checks (the USD layer's ``doc``, also in ``customLayerData``
``hard:property``), its tolerance and why (``hard:tolerance``), and the plugin guard it exercises
(``hard:guard``).  :data:`CASES` is the single source of all three; the tolerance rule is in
:mod:`.spec`.
"""
from __future__ import annotations

import math

from .spec import EXACT, SENS, Case, Tol
from .usda_text import (QUAD, _f, _norm, distant, dome, looks, material, mesh, ortho_camera, persp_camera,
                        plane, point, quad, spot)

SPEC = dict(kd=(0.3, 0.3, 0.3), ks=(0.6, 0.5, 0.4))
AMB = (0.2, 0.2, 0.2)
CASES: list[Case] = []


def case(*a, **k) -> None:
    CASES.append(Case(*a, **k))


E7 = 1e-7
# -- grazing light: a directional light whose L.N is exactly 0, +-1e-7, 1 ---------------------
for tag, lz, what in (("0", 0.0, "L.N = 0 exactly: unlit (one-sided rule L.N <= 0): only ka*A"),
                      ("p1e-7", E7, "L.N = +1e-7: lit (diffuse ~1e-7, Phong lobe of the grazing mirror)"),
                      ("m1e-7", -E7, "L.N = -1e-7: unlit, only ka*A (the sign survives float32)")):
    case(f"light_grazing_LN_{tag}", what,
         distant((-1.0, 0.0, -lz)) + plane() + dome(0.1) + looks(material(ka=AMB, n=10, **SPEC)),
         guard="-")
case("light_LN_1", "L = N = E exactly (light, view and normal along +Z): R.E = 1, S = 1, I = ka*A + kd + ks",
     distant((0, 0, -1)) + plane() + dome(0.1) + looks(material(ka=AMB, n=50, **SPEC)), local=False, clamp=False,
     extra={"all": (0.02 + 0.9, 0.02 + 0.8, 0.02 + 0.7)})

# -- grazing view: shading normals (authored) with N.E = 0, +-1e-7, 1 under an infinite viewer ------
for tag, nz, two, what in (
        ("0", 0.0, True, "N.E = 0 exactly (N = +X, E = +Z): no two-sided flip at 0; L along N: L.N = 1, R.E = 0"),
        ("p1e-7", E7, True, "N.E = +1e-7: no flip; R.E ~ 2e-7 so S = (2e-7)^2 ~ 0"),
        ("m1e-7_two_sided", -E7, True, "N.E = -1e-7 two-sided: N flipped, the light (along +X) is now behind: "
                                       "only ka*A"),
        ("m1e-7_one_sided", -E7, False, "N.E = -1e-7 one-sided: no flip, lit head-on (L.N = 1)")):
    case(f"view_grazing_NE_{tag}", what,
         distant((-1.0, 0.0, 0.0)) + quad(normals=[(1.0, 0.0, nz)]) + dome(0.1)
         + looks(material(ka=AMB, n=2, **SPEC)), local=False, two_sided=two)
case("view_NE_1", "N.E = 1 exactly at every pixel (infinite viewer, N = E = +Z), light grazing at L.N = 1e-7",
     distant((-1.0, 0.0, -E7)) + quad(normals=[(0, 0, 1)]) + looks(material(n=3, **SPEC)), local=False)

# -- exponents: the highlight R = E exactly at the centre pixel, the grid scaled to the lobe width ----
for n in (0.0, 1e-3, 0.5, 1.0, 500.0, 1e4, 1e6, 1e9):
    half = min(1.5, 3.0 / math.sqrt(max(n, 1.0)))
    if n >= 1e4:
        why = (f"n = {n:g}: x^n amplifies the relative error of x by n; spread ~ n * 2^-20 * ks"
               + (" = ks: float32 cannot resolve this lobe, only range and finiteness are checked" if n >= 1e6 else ""))
        tol = Tol(sens=True, why=why)
    elif n == 0:
        tol = Tol(sens=True, why="n = 0: S = 1 wherever lit (x^0 = 1, 0^0 = 1): only L.N matters")
    elif n < 1:
        tol = Tol(sens=True, why=f"n = {n:g}: x^n is n-Hoelder at x = 0 (slope unbounded): the spread covers it")
    else:
        tol = SENS
    case(f"exponent_{n:g}".replace("+0", "").replace("+", ""), f"Phong S = max(0, R.E)^n for n = {n:g} (0^0 = 1; S = 1 at the centre where R = E)",
         point((0, 0, 1)) + plane() + looks(material(n=n, **SPEC)), tol=tol, half=half, res=7, clamp=False,
         guard="R.E clipped to [0, 1] before the power" if n >= 1e6 else "-",
         extra={"centre": (0.9, 0.8, 0.7)})

# R.E and N.H rounding above 1: everything along normalize(1, 1, 1) in float32
D111 = _norm((1.0, 1.0, 1.0))
TILT = [(-3, 0, 3), (3, -3, 0), (0, 3, -3)]  # a big triangle through the origin (its normal is authored)
#: directions v(k) = normalize(1, 0.3 + 0.037 k, 1 + 0.011 k) for which the float32 R.E (k = 15) and
#: N.H (k = 28) of L = N = E = v round above 1 in llvm_ad_rgb and scalar_rgb alike (found by search;
#: the test re-checks it with harness.probe_cosines)
GLANCE = {"phong": _norm((1.0, 0.3 + 0.037 * 15, 1.0 + 0.011 * 15)), "blinn": _norm((1.0, 0.3 + 0.037 * 28,
                                                                                    1.0 + 0.011 * 28))}
for lobe in ("phong", "blinn"):
    D111 = GLANCE[lobe]
    what = "R.E" if lobe == "phong" else "N.H"
    case(f"{what.replace('.', '')}_rounds_above_1_n1e9_{lobe}",
         f"{what} = 1 mathematically but rounds above 1 in float32 (L = N = E, a tilted direction); "
         f"n = 1e9, clamp off: S = 1, never inf",
         distant(tuple(-x for x in D111)) + mesh("Tilted", TILT, [3], [0, 1, 2], [D111])
         + looks(material(n=1e9, lobe=lobe, **SPEC)),
         camera=ortho_camera(0.2, view=tuple(-x for x in D111), pos=tuple(2 * x for x in D111)), res=1,
         local=False, clamp=False, guard=f"{what} clipped to [0, 1] before the power",
         extra={"all": (0.9, 0.8, 0.7)})

D111 = _norm((1.0, 1.0, 1.0))
# -- the light at the shading point (d = 0), on the surface, d = r ----------------------------------
MAT_D = looks(material(kd=(0.5, 0.25, 0.0), ka=(0.5, 0.5, 0.5)))
CA = (0.1, 0.2, 0.3)
case("d0_inverse_square_clamp", "light at the centre hit (d = 0): L := N, att = 1/1e-24 -> I clipped to 1 where "
     "kd > 0; elsewhere the light lies on the surface (L.N = 0): only att*ka*Ca",
     point((0, 0, 0), att="inverse_square", ambient=CA)
     + plane() + MAT_D, guard="d < 1e-12: L := N, d_eff = 1e-12", extra={"centre": (1.0, 1.0, 1.0)})
case("d0_inverse_square_noclamp", "d = 0, clamp off: I = 1e24 * (ka*Ca + kd*C), finite",
     point((0, 0, 0), att="inverse_square", ambient=CA) + plane() + MAT_D, clamp=False,
     guard="d < 1e-12: L := N, d_eff = 1e-12",
     extra={"centre": tuple(1e24 * (0.5 * c + k) for c, k in zip(CA, (0.5, 0.25, 0.0)))})
case("d0_gl_kc0", "d = 0 with gl (kc, kl, kq) = (0, 1, 0): the zero denominator uses d_eff: att = 1e12",
     point((0, 0, 0), att="gl", gl=(0, 1, 0), ambient=CA) + plane() + MAT_D, clamp=False,
     guard="gl denominator 0 -> d_eff = 1e-12",
     extra={"centre": tuple(1e12 * (0.5 * c + k) for c, k in zip(CA, (0.5, 0.25, 0.0)))})
case("d0_none", "d = 0 without attenuation: lit head-on (L := N): I = ka*Ca + kd*C at the centre; "
     "L.N = 0 exactly elsewhere",
     point((0, 0, 0), ambient=CA) + plane() + MAT_D, guard="d < 1e-12: L := N",
     extra={"centre": (0.55, 0.35, 0.15)})
case("d0_spot_down", "d = 0 for a spot aimed down (-Z): -L.A_s = -N.A_s = 1 with L := N: inside the cone",
     spot((0, 0, 0), (0, 0, -1), 30, focus=5, att="inverse_square", ambient=CA) + plane() + MAT_D,
     guard="d < 1e-12: L := N, d_eff", extra={"centre": (1.0, 1.0, 1.0)})
case("d0_spot_up", "d = 0 for a spot aimed up (+Z): -N.A_s = -1: outside the cone, I = ka*A only",
     spot((0, 0, 0), (0, 0, 1), 30, att="inverse_square", ambient=CA) + plane() + dome(0.1) + MAT_D,
     guard="d < 1e-12: L := N", extra={"centre": (0.05, 0.05, 0.05)})
case("light_on_surface", "light in the plane away from every hit: L.N = 0 exactly: only att*ka*Ca (linear, r = 3)",
     point((0.3, 0.3, 0), att="linear", r=3.0, ambient=CA) + plane() + MAT_D)
case("light_tiny_height", "light 1e-10 above the centre hit (d >= 1e-12, a real distance): L = N, att = 1e20",
     point((0, 0, 1e-10), att="inverse_square") + plane() + MAT_D, clamp=False,
     extra={"centre": (0.5e20, 0.25e20, 0.0)})
for mode in ("linear", "quadratic", "smooth"):
    case(f"d_eq_r_{mode}", f"{mode}: d = r exactly at the centre (light 0.5 above, r = 0.5): att = 0; beyond: 0",
         point((0, 0, 0.5), att=mode, r=0.5, ambient=CA) + plane() + MAT_D, extra={"centre": (0.0, 0.0, 0.0)})
case("d_just_past_r", "linear, r = 0.5 - 2^-24: the centre (d = 0.5) is just past r: att = 0",
     point((0, 0, 0.5), att="linear", r=0.5 - 2.0 ** -24) + plane() + MAT_D, extra={"centre": (0.0, 0.0, 0.0)})
case("d_just_inside_r", "linear, r = 0.5 + 2^-22: the centre (d = 0.5) is just inside r: att = 1 - d/r ~ 2^-23, "
     "tiny and positive",
     point((0, 0, 0.5), att="linear", r=0.5 + 2.0 ** -22) + plane() + MAT_D,
     tol=Tol(rtol=2.0 ** -16, atol=2.0 ** -22, why="att = 1 - d/r cancels: absolute error ~ 2^-24"))
case("r_tiny_quadratic_d0", "r = 1e-40 (a float32 denormal), light at the centre hit: att(0) = 1 (1/r = 1e40 "
     "overflows float32; 0 * inf must not be NaN); elsewhere att = 0",
     point((0, 0, 0), att="quadratic", r=1e-40) + plane() + MAT_D, guard="(d * min(1/r, FLT_MAX))^2",
     extra={"centre": (0.5, 0.25, 0.0)})
case("r_tiny_gaussian", "r = 1e-40, light 1 above: gaussian att = exp(-1e80) = 0, no NaN",
     point((0, 0, 1), att="gaussian", r=1e-40) + plane() + MAT_D, guard="(d * min(1/r, FLT_MAX))^2",
     extra={"centre": (0.0, 0.0, 0.0)})
case("r_huge_smooth", "r = 1e30: smooth att = (1 - d^2/r^2)^2 = 1 (1/r^2 underflows to 0 in float32: harmless)",
     point((0, 0, 1), att="smooth", r=1e30) + plane() + MAT_D, extra={"centre": (0.5, 0.25, 0.0)})
case("gl_kc0_inverse_square", "gl (0, 0, 1) = 1/d^2 at d = 1: att = 1 at the centre, no division problem",
     point((0, 0, 1), att="gl", gl=(0, 0, 1)) + plane() + MAT_D, clamp=False, extra={"centre": (0.5, 0.25, 0.0)})

# -- spot lights ----------------------------------------------------------------------------------
MAT_S = looks(material(kd=(0.8, 0.8, 0.8), ka=(0.5, 0.5, 0.5)))
case("spot_at_cutoff_cosine", "cutoff 90 along +X from (0, 0, 1): the centre column has -L.A_s = cos 90 = 0 "
     "exactly: lit (the cutoff cosine itself is inside); x < 0: dark",
     spot((0, 0, 1), (1, 0, 0), 90) + plane() + MAT_S, extra={"centre": (0.8, 0.8, 0.8)})
case("spot_cutoff_0", "cutoff 0: only the axis is lit: the centre hit (-L.A_s = 1 exactly) gets kd*C",
     spot((0, 0, 1), (0, 0, -1), 0) + plane() + MAT_S, guard="cutoff 0 accepted", extra={"centre": (0.8, 0.8, 0.8)})
case("spot_cutoff_0_soft", "cutoff 0 with softness 0.5: theta_0 = theta_c = 0: the hard rule, not 0/0 = NaN",
     spot((0, 0, 1), (0, 0, -1), 0, softness=0.5) + plane() + MAT_S, guard="theta_0 == theta_c -> hard edge",
     extra={"centre": (0.8, 0.8, 0.8)})
case("spot_cutoff_180", "cutoff 180 with focus 4 (axis (0.8, 0, -0.6)): no cone, the focus still applies "
     "(UsdLux, docs/model.md §2): spot = |c|^4 = 0.6^4 at the centre, and |c|^4 behind the light too",
     spot((0, 0, 1), (0.8, 0, -0.6), 180, focus=4) + plane() + MAT_S,
     extra={"centre": (0.8 * 0.6 ** 4, 0.8 * 0.6 ** 4, 0.8 * 0.6 ** 4)})
case("spot_exponent_0", "exponent 0: spot = 1 inside the 40-degree cone, 0 outside",
     spot((0, 0, 1), (0, 0, -1), 40, focus=0) + plane() + MAT_S, tol=SENS)
case("spot_exponent_1e6", "exponent 1e6: (-L.A_s)^1e6 = 1 on the axis, 0 elsewhere; spread ~ 1e6 * 2^-20",
     spot((0, 0, 1), (0, 0, -1), 60, focus=1e6) + plane() + MAT_S, half=0.004, res=7,
     tol=Tol(sens=True, why="alpha = 1e6 amplifies the error of -L.A_s: spread ~ alpha * 2^-20"),
     guard="-L.A_s clipped to [0, 1]", extra={"centre": (0.8, 0.8, 0.8)})
#: a spot at v aimed at the origin, v = normalize(1, 0.2 + 0.0173 k, 0.5 + 0.0131 k) with k = 5: its float32
#: -L.A_s at the origin rounds above 1 in llvm_ad_rgb and scalar_rgb (found by search, re-checked by the test)
SPOTDIR = _norm((1.0, 0.2 + 0.0173 * 5, 0.5 + 0.0131 * 5))
case("spot_cos_rounds_above_1_e1e9", "spot seen on its own axis: -L.A_s = 1 but rounds above 1 in float32; "
     "exponent 1e9, clamp off: spot = 1, I = kd*C*L.N, never inf",
     spot(SPOTDIR, tuple(-x for x in SPOTDIR), 30, focus=1e9) + plane() + MAT_S,
     clamp=False, res=1, half=0.01, guard="-L.A_s clipped to [0, 1]",
     extra={"centre": tuple([0.8 * SPOTDIR[2]] * 3)})
case("spot_softness_0", "softness 0: the hard 45-degree edge", spot((0, 0, 1), (0, 0, -1), 45, focus=2) + plane()
     + MAT_S, res=9, tol=SENS)
case("spot_softness_1", "softness 1: smoothstep over the whole cone (theta_0 = 0)",
     spot((0, 0, 1), (0, 0, -1), 45, focus=2, softness=1.0) + plane() + MAT_S, res=9, tol=SENS)

# -- normals, degenerate triangles, back faces, inside a closed object -------------------------------
MAT_N = looks(material(kd=(0.6, 0.5, 0.4), ka=(0.5, 0.5, 0.5), ks=(0.3, 0.3, 0.3), n=8))
LIT = point((0.4, 0.2, 1.0)) + dome(0.1)
case("normals_zero_length", "authored vertex normals of length 0 at two corners: the reader substitutes the "
     "geometric normal; no NaN", LIT + quad(normals=[(0, 0, 1), (0, 0, 0), (0, 0, 1), (0, 0, 0)], interp="vertex")
     + MAT_N, tol=SENS)
case("normals_non_unit", "authored normals of length 5 and 1e-20: normalised by the reader (5 -> 1, tiny ones too)",
     LIT + quad(normals=[(0, 0, 5), (0, 0, 1e-20), (0, 0, 5), (0, 0, 1e-20)], interp="vertex") + MAT_N, tol=SENS)
case("normals_flipped_one_sided", "authored normals -Z on a face seen from +Z, one-sided: L.N < 0: only ka*A",
     LIT + quad(normals=[(0, 0, -1)]) + MAT_N)
case("normals_flipped_two_sided", "authored normals -Z, two-sided: N.E < 0 flips N back: lit as a front face",
     LIT + quad(normals=[(0, 0, -1)]) + MAT_N, two_sided=True, tol=SENS)
DEGEN_PTS = QUAD + [(0.3, 0.3, 0), (0.3, 0.3, 0), (0.3, 0.3, 0), (-1, -1, 0), (0, 0, 0), (1, 1, 0), (2, 2, 0)]
case("degenerate_triangles", "zero-area triangles (a repeated vertex, collinear vertices, a vertex used only by "
     "them) in a smooth mesh: never hit, no NaN normals, the rest shades normally",
     LIT + mesh("Floor", DEGEN_PTS, [4, 3, 3, 3], [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 4, 10, 5], scheme="catmullClark")
     + MAT_N, tol=SENS)
case("back_face_one_sided", "a clockwise quad (geometric normal -Z) seen from +Z, one-sided: only ka*A",
     LIT + quad(ccw=False) + MAT_N)
case("back_face_two_sided", "the clockwise quad, two-sided: flipped to face the viewer: lit",
     LIT + quad(ccw=False) + MAT_N, two_sided=True, tol=SENS)
SPHERE_IN = '''    def Sphere "Room" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        double radius = 3
        rel material:binding = </World/Looks/M>
    }
'''
for two in (False, True):
    case(f"camera_inside_sphere_{'two' if two else 'one'}_sided",
         "camera and light inside a closed sphere (normals point away): " +
         ("two-sided: flipped, lit" if two else "one-sided: L.N < 0 everywhere: only ka*A"),
         point((0.5, 0.5, 0.5)) + dome(0.1) + SPHERE_IN + MAT_N, camera=persp_camera((0, 0, 0), (0.2, 0.1, -1)),
         res=7, two_sided=two, tol=SENS)

# -- scales, intensities, clamping --------------------------------------------------------------
MAT_C = looks(material(kd=(0.5, 0.4, 0.3), ks=(0.3, 0.3, 0.3), n=20))
for mpu in (1e-6, 1e6):
    # intensity * 1/d^2 in metres: C = mpu^2 keeps I of order 1
    case(f"scale_mpu_{mpu:g}".replace("-0", "-").replace("+0", ""), f"metersPerUnit = {mpu:g}: lengths {mpu:g} m, inverse_square with C = mpu^2: "
         f"the same image as at 1 m", point((0.4, 0.2, 1.0), att="inverse_square", intensity=mpu * mpu) + plane()
         + MAT_C, mpu=mpu, res=7, tol=SENS)
    s = _f(mpu)
    body = (point((0.4 * mpu, 0.2 * mpu, mpu), att="inverse_square", intensity=mpu * mpu)
            + f'''    def Xform "Scaled"
    {{
        double3 xformOp:scale = ({s}, {s}, {s})
        uniform token[] xformOpOrder = ["xformOp:scale"]
{plane()}    }}
''' + MAT_C)
    case(f"scale_geometry_{mpu:g}".replace("-0", "-").replace("+0", ""), f"geometry scaled by {mpu:g} (xformOp:scale), camera and light placed at that "
         f"scale: the same image", body.replace("</World/Looks/M>", "</World/Looks/M>"),
         camera=ortho_camera(1.5 * mpu, height=2.0 * mpu, clip=(0.001 * mpu, 1000 * mpu)), res=7, tol=SENS)
case("intensity_1e-30", "intensity 1e-30, clamp off: I ~ 1e-30 (float32 normal range), relative accuracy kept",
     point((0.4, 0.2, 1.0), intensity=1e-30) + plane() + MAT_C, clamp=False, res=7,
     tol=Tol(sens=True, atol=0.0, why="relative only (values ~1e-30): 2^-16 plus the spread"))
case("intensity_1e30_clamp", "intensity 1e30, clamp on: every lit channel is exactly 1",
     point((0.4, 0.2, 1.0), intensity=1e30) + plane() + MAT_C, res=7)
case("intensity_1e30_noclamp", "intensity 1e30, clamp off: I ~ 1e30, finite, relative accuracy kept",
     point((0.4, 0.2, 1.0), intensity=1e30) + plane() + MAT_C, clamp=False, res=7, tol=SENS)
case("intensity_1e30_d0_overflow", "intensity 1e30 at d = 0 with inverse_square, clamp off: 1e30*1e24 overflows "
     "float32: I = float32 max, not inf",
     point((0, 0, 0), att="inverse_square", intensity=1e30) + plane() + MAT_C, clamp=False,
     guard="I clipped to [0, float32 max], NaN -> 0", extra={"centre": (3.4028234663852886e38,) * 2 + (3.4028234663852886e38,)})
MAT_BIG = looks(material(kd=(0.9, 0.8, 0.7), ka=(0.9, 0.9, 0.9), ks=(0.9, 0.9, 0.9), n=5))
for clamp in (True, False):
    case(f"coefficients_over_1_{'clamp' if clamp else 'noclamp'}",
         "ka + kd + ks > 1 (0.9 each) with A = 0.5: " + ("clipped to 1" if clamp else "unclamped: up to ~2.6"),
         point((0, 0, 1)) + dome(0.5) + plane() + MAT_BIG, clamp=clamp, res=7, local=False,
         extra={"centre": (1.0, 1.0, 1.0)} if clamp else {"centre": (0.45 + 0.9 + 0.9, 0.45 + 0.8 + 0.9,
                                                                       0.45 + 0.7 + 0.9)})
