"""scripts/device_wheels.py's cut of the Mitsuba wheel, on a small wheel made here (no download): the
variants the bench does not use and the spectral table are left out, everything else is kept
byte for byte, and RECORD lists exactly the files kept with their sha256 and size."""
from __future__ import annotations

import base64
import hashlib
import importlib.util
import os
import zipfile
from helpers.paths import ROOT  # noqa: E402



def _script():
    spec = importlib.util.spec_from_file_location("device_wheels", os.path.join(ROOT, "scripts", "device_wheels.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_mitsuba_cut_keeps_the_bench_variants_and_a_true_record(tmp_path):
    dw = _script()
    ext = ".cpython-312-x86_64-linux-gnu.so"
    files = {f"mitsuba/{v}{ext}": v.encode() * 50 for v in
             ("scalar_rgb", "scalar_spectral", "llvm_ad_rgb", "llvm_ad_mono_polarized", "cuda_ad_rgb",
              "cuda_ad_spectral", "mitsuba_ext", "mitsuba_alias")}
    files.update({"mitsuba/__init__.py": b"# init", "mitsuba/libmitsuba.so": b"\x7fELF" * 100,
                  "mitsuba/data/srgb.coeff": b"\0" * 4000, "mitsuba/plugins/bitmap.so": b"plugin",
                  "mitsuba/python/llvm_ad_spectral/notes.py": b"# not an extension module"})
    src, dst = tmp_path / "mitsuba-9-cp312.whl", tmp_path / "cut.whl"
    with zipfile.ZipFile(src, "w") as z:
        for n, data in files.items():
            z.writestr(n, data)
        z.writestr("mitsuba-9.dist-info/RECORD", "\n".join(f"{n},," for n in files) + "\n")
    before, after = dw.slim_mitsuba(str(src), str(dst))
    assert after < before
    with zipfile.ZipFile(dst) as z:
        names = set(z.namelist())
        dropped = {f"mitsuba/{v}{ext}" for v in ("scalar_spectral", "llvm_ad_mono_polarized", "cuda_ad_spectral")}
        dropped.add("mitsuba/data/srgb.coeff")
        assert names == (set(files) - dropped) | {"mitsuba-9.dist-info/RECORD"}
        for n in names - {"mitsuba-9.dist-info/RECORD"}:
            assert z.read(n) == files[n]
        rows = z.read("mitsuba-9.dist-info/RECORD").decode().split()
    listed = {}
    for row in rows:
        n, h, size = row.split(",")
        listed[n] = (h, size)
    assert set(listed) == names
    for n in names - {"mitsuba-9.dist-info/RECORD"}:
        digest = base64.urlsafe_b64encode(hashlib.sha256(files[n]).digest()).rstrip(b"=").decode()
        assert listed[n] == (f"sha256={digest}", str(len(files[n])))
