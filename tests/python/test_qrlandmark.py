"""The Python module against the same figures as the C++ tests: rendered landmarks located within
tolerance (also from strided and BGR arrays), payload round trips, malformed payloads raising with the
field named, the pose from corners, the map grid, the generator, calibration and video input."""
import glob
import math
import os
import subprocess

import numpy as np
import pytest

import qrlandmark as q

OBJECT = ("Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen "
          "cold    ,white   ,tall    000")
SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data")


def rotation_error_deg(a, b):
    c = (np.trace(a @ b.T) - 1) / 2
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


@pytest.fixture(scope="module")
def view():
    pose = q.view_pose(1.5, yaw_deg=25, pitch_deg=5)
    image, truth = q.render(OBJECT, pose)
    return image, truth


def check_located(found, truth, corner_tol=0.1):
    assert len(found) == 1
    lm = found[0]
    assert lm["stage"] == "decoded", lm["read_error"]
    assert lm["payload"] == OBJECT
    assert lm["corners_px"].shape == (4, 2)
    assert np.linalg.norm(lm["corners_px"] - truth["corners_px"], axis=1).max() < corner_tol
    assert lm["R"].shape == (3, 3) and lm["t"].shape == (3,) and lm["covariance"].shape == (6, 6)
    assert np.linalg.norm(lm["t"] - truth["t"]) < 0.005
    assert rotation_error_deg(lm["R"], truth["R"]) < 0.5
    assert np.all(np.linalg.eigvalsh(lm["covariance"]) > 0)


def test_rendered_landmark_is_located_within_tolerance(view):
    image, truth = view
    assert image.dtype == np.uint8 and image.shape == (480, 640)
    assert truth["in_view"]
    found = q.locate(image)
    check_located(found, truth)
    assert found[0]["fields"]["name"] == "fridge"


def test_strided_view_is_located_like_the_contiguous_image(view):
    image, truth = view
    big = np.full((image.shape[0] + 30, image.shape[1] + 50), 77, np.uint8)
    big[10:10 + image.shape[0], 20:20 + image.shape[1]] = image
    strided = big[10:10 + image.shape[0], 20:20 + image.shape[1]]
    assert not strided.flags["C_CONTIGUOUS"]
    found = q.locate(strided)
    check_located(found, truth)
    np.testing.assert_allclose(found[0]["corners_px"], q.locate(image)[0]["corners_px"], atol=1e-12)


def test_bgr_and_reversed_channel_views(view):
    image, truth = view
    bgr = np.repeat(image[:, :, None], 3, axis=2)
    check_located(q.locate(bgr), truth)
    rgb_view = bgr[:, :, ::-1]  # negative channel stride: copied, then located
    assert rgb_view.strides[2] < 0
    check_located(q.locate(rgb_view), truth)
    every_other = np.ascontiguousarray(np.repeat(image, 2, axis=1))[:, ::2]  # column stride 2: copied
    check_located(q.locate(every_other), truth)


def test_bad_images_raise():
    with pytest.raises(q.Error, match="uint8"):
        q.locate(np.zeros((48, 64), np.float32))
    with pytest.raises(q.Error, match="shape"):
        q.locate(np.zeros((48, 64, 2), np.uint8))
    with pytest.raises(q.Error, match="empty"):
        q.locate(np.zeros((0, 64), np.uint8))
    assert q.locate(np.full((480, 640), 128, np.uint8)) == []


def test_payload_round_trip():
    fields = q.parse(OBJECT)
    assert fields["kind"] == "object" and fields["name"] == "fridge" and fields["room"] == "kitchen"
    assert q.encode(fields)["text"] == OBJECT
    nav = "xy:0500,0400w10000 0000 0500 0000d10250 0000 0090 0001000"
    parsed = q.parse(nav)
    assert parsed["kind"] == "navigation" and len(parsed["items"]) == 2
    assert q.encode(parsed)["text"] == nav
    long_name = dict(fields, name="refrigerator")
    enc = q.encode(long_name)
    assert "refrgrtr" in enc["text"] and any("abbreviated" in w for w in enc["warnings"])


def test_malformed_payload_raises_with_the_field():
    bad = OBJECT.replace("fridge  ", "fri!ge  ")
    with pytest.raises(q.Error) as e:
        q.parse(bad)
    assert e.value.field == "name" and e.value.offset == 14
    assert "'name'" in str(e.value)
    assert isinstance(e.value, ValueError)
    with pytest.raises(q.Error) as e:
        q.parse(OBJECT.replace("060*070", "060x070"))
    assert e.value.field.startswith("size")
    with pytest.raises(q.Error) as e:
        q.encode(dict(q.parse(OBJECT), id=1000))
    assert e.value.field == "id" and "id" in str(e.value)


def test_pose_from_truth_corners(view):
    _, truth = view
    est = q.estimate_pose(truth["corners_px"])
    assert est["ok"], est["failure"]
    assert np.linalg.norm(est["t"] - truth["t"]) < 1e-6
    assert rotation_error_deg(est["R"], truth["R"]) < 1e-4
    assert est["reprojection_error_px"] < 1e-6
    with pytest.raises(q.Error, match="4 rows"):
        q.estimate_pose(truth["corners_px"][:3])


def test_grid_from_a_navigation_payload(tmp_path):
    nav = "xy:0500,0400w10000 0000 0500 0000d10250 0000 0090 0001b10100 0200 0050 0030000"
    r = q.build_grid(nav, resolution=0.05)
    g = r["grid"]
    cells = g.cells
    # 5 m x 4 m at 5 cm; the south wall (10 cm thick, square caps) reaches 5 cm beyond the room on the
    # west, east and south sides; plus one border cell all round
    assert cells.shape == (g.height, g.width) == (80 + 1 + 2, 100 + 2 + 2)
    counts = g.counts()
    assert counts["free"] + counts["occupied"] + counts["unknown"] == g.width * g.height
    assert (cells == 3).any() and (cells == 4).any() and (cells == 2).any()
    # the object b1 (centre 1 m, 2 m): its cell is an object cell
    ix = int((1.0 - g.origin[0]) / g.resolution)
    iy = int((2.0 - g.origin[1]) / g.resolution)
    assert cells[iy, ix] == 4
    files = g.write(tmp_path / "room")
    assert open(files["pgm"], "rb").read(2) == b"P5"
    assert "resolution: 0.05" in open(files["yaml"]).read()
    with pytest.raises(q.Error, match="navigation"):
        q.build_grid(OBJECT)


def test_generate_writes_each_format(tmp_path):
    q.generate(OBJECT, tmp_path / "m.svg")
    q.generate(q.parse(OBJECT), tmp_path / "m.png", dpi=100)
    q.generate(OBJECT, tmp_path / "m.pdf", paper="A3")
    assert open(tmp_path / "m.svg").read(200).find("<svg") >= 0
    assert open(tmp_path / "m.png", "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    assert open(tmp_path / "m.pdf", "rb").read(5) == b"%PDF-"
    with pytest.raises(q.Error, match="extension"):
        q.generate(OBJECT, tmp_path / "m.txt")
    assert not (tmp_path / "m.txt").exists()


@pytest.mark.skipif(not glob.glob(os.path.join(SHARED, "chessboard-7x7", "*.jpg")),
                    reason="shared chessboard data set not present")
def test_intrinsics_reach_the_reference():
    files = sorted(glob.glob(os.path.join(SHARED, "chessboard-7x7", "*.jpg")))
    r = q.calibrate_intrinsics(files, cols=7, rows=7, square=0.0195)
    assert r["ok"], r["failure"]
    assert r["used_views"] == 18
    assert abs(r["rms_px"] - 0.565) < 0.0565  # the data set's reference, as tests/calib
    assert abs(r["camera"].K[0, 0] - 875.7) < 0.02 * 875.7


def test_calibration_names_an_unreadable_file(tmp_path):
    with pytest.raises(q.Error, match="nothere.jpg"):
        q.calibrate_intrinsics([str(tmp_path / "nothere.jpg")] * 3)


def test_video_with_the_temporal_filter(tmp_path):
    cli = os.environ.get("QRL_CLI")
    if not cli:
        pytest.skip("QRL_CLI (the qrlandmark command) not set")
    subprocess.run([cli, "eval", "video", "--seconds", "2", "--no-decode", "-o", str(tmp_path)], check=True,
                   capture_output=True)
    frames = list(q.Video(str(tmp_path / "sequence.avi"), temporal=True, decode=False))
    assert len(frames) == 60
    for f in frames:
        assert f["image"].shape[:2] == (480, 640)
        assert len(f["landmarks"]) == 1 and f["temporal"] is not None
    assert frames[0]["temporal"]["new_track"]
    assert frames[-1]["temporal"]["track_frames"] >= 30
    # the static first second: the filtered pose is within 1 cm of the detector's
    last = frames[29]
    assert np.linalg.norm(last["temporal"]["t"] - last["landmarks"][0]["t"]) < 0.01
    with pytest.raises(q.Error, match="no such file"):
        q.Video(str(tmp_path / "missing.avi"))


def test_docstrings_make_help_useful():
    for f in (q.parse, q.encode, q.generate, q.render, q.locate, q.estimate_pose, q.calibrate_intrinsics,
              q.build_grid, q.view_pose, q.Video, q.Camera):
        assert f.__doc__ and len(f.__doc__) > 40, f
    assert "corners_px" in q.locate.__doc__
