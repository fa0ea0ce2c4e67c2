"""Frame specs and output paths in usdrecord's form (scenecompiler/runs/frames.py), against usdrecord's rules
(UsdAppUtils.framesArgs: FrameSpec grammar, '#' placeholder width and decimals)."""
from __future__ import annotations

import warnings

import pytest

from scenecompiler.util.errors import SceneError
from scenecompiler.runs.frames import (check_frames, frame_format, frame_label, frame_path, frame_paths, parse_frame_spec)


@pytest.mark.parametrize("spec, frames", [
    ("1:35", [float(i) for i in range(1, 36)]),
    ("1:35x2", [float(i) for i in range(1, 36, 2)]),
    ("1:10x2", [1.0, 3.0, 5.0, 7.0, 9.0]),            # the end need not be reached
    ("1,5,9", [1.0, 5.0, 9.0]),
    ("7", [7.0]),
    ("105:101", [105.0, 104.0, 103.0, 102.0, 101.0]),  # end < start: stride -1
    ("101:104x0.5", [101.0 + 0.5 * k for k in range(7)]),
    ("1:3,2,10", [1.0, 2.0, 3.0, 10.0]),              # a frame given twice is rendered once
    ("-3:-1", [-3.0, -2.0, -1.0]),
])
def test_frame_specs(spec, frames):
    assert list(parse_frame_spec(spec).frames) == frames


def test_precision_is_the_strides_decimals():
    assert parse_frame_spec("1:2x0.25").precision == 2
    assert parse_frame_spec("1:35x2").precision == 0


def test_all_is_the_stage_range():
    assert list(parse_frame_spec("all", (1.0, 4.0)).frames) == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(SceneError, match="--frames all needs the stage's time-code range"):
        parse_frame_spec("all", None, file="x.usda")


@pytest.mark.parametrize("spec, message", [
    ("1:", "invalid FrameSpec"), ("a:b", "invalid FrameSpec"), ("1:2:3", "invalid FrameSpec"),
    ("1:5x", "invalid FrameSpec"), ("", "empty"), ("1:5x0", "stride cannot be zero"),
    ("5:1x2", "positive stride cannot go from 5 to 1"), ("1:5x-1", "negative stride"), ("nan", "invalid"),
    ("1:1e9", "at most"),
])
def test_bad_specs(spec, message):
    with pytest.raises(SceneError, match=message):
        parse_frame_spec(spec)


def test_out_of_range_names_the_frame():
    with pytest.raises(SceneError, match=r"frame 36 is outside the stage's time-code range 1:35"):
        check_frames([1.0, 36.0, 40.0], (1.0, 35.0), "anim.usda")
    check_frames([1.0, 35.0], (1.0, 35.0), "anim.usda")  # inclusive


def test_no_range_warns_once_per_call():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        check_frames([1.0, 2.0, 3.0], None, "still.usda")
    assert len(w) == 1 and "authors no time-code range" in str(w[0].message)


def test_padding_as_usdrecord():
    # usdrecord: '{frame:0<width of the whole placeholder>.<hashes after the dot>f}'
    assert frame_format("out.####.exr") == "out.{frame:04.0f}.exr"
    assert frame_path("out.####.exr", 1) == "out.0001.exr"
    assert frame_path("out.#.exr", 12) == "out.12.exr"              # a minimum width, never truncated
    assert frame_path("out.###.##.exr", 1.5) == "out.001.50.exr"    # width 6 with the dot, 2 decimals
    assert frame_path("out.####.exr", -1) == "out.-001.exr"
    assert frame_path("out.####.exr", 2.5) == "out.0002.exr"        # Python's round-half-even, as usdrecord
    assert frame_format("a{b}.##.png") == "a{{b}}.{frame:02.0f}.png"


@pytest.mark.parametrize("pattern", ["out.exr", "out.##.#.#.exr", "o#ut.##.exr"])
def test_placeholder_required(pattern):
    with pytest.raises(SceneError, match="exactly one frame placeholder"):
        frame_paths(pattern, parse_frame_spec("1:2"))


def test_placeholder_decimals_and_collisions():
    with pytest.raises(SceneError, match="needs 1 decimal"):
        frame_paths("out.####.exr", parse_frame_spec("1:2x0.5"))
    assert frame_paths("out.####.#.exr", parse_frame_spec("1:2x0.5")) == ["out.0001.0.exr", "out.0001.5.exr",
                                                                          "out.0002.0.exr"]
    with pytest.raises(SceneError, match="frames 1.2 and 1.4 would both be written to out.0001.exr"):
        frame_paths("out.####.exr", parse_frame_spec("1.2,1.4"))


def test_labels():
    assert frame_label(1) == "0001"
    assert frame_label(35.0) == "0035"
    assert frame_label(1.5) == "0001.50"
    assert frame_label(1.5, 1) == "0001.5"
