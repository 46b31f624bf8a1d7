"""Trajectory and drift figures: plotted data, planes, and atomic PNG files."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from vo.data.kitti import KittiSource
from vo.data.tum import TumSource
from vo.data.video import ImageFolderSource, VideoSource
from vo.errors import ConfigError, DataError
from vo.evaluation.figures import (
    KMH_PER_MS,
    PLANES,
    drift_plot_status,
    plot_drift,
    plot_trajectory,
    read_plane,
    save_drift_plots,
    save_figure,
    write_plane,
)
from vo.geometry.posefile import write_kitti_poses
from vo.metrics.baseline import constant_velocity_trajectory
from vo.metrics.kitti import kitti_drift
from vo.results.plots import error_plot_name, trajectory_figures
from vo.results.runs import Run


@pytest.fixture(scope="module")
def drive() -> tuple[np.ndarray, np.ndarray]:
    """A 1.3 km turning drive and an estimate with 2 % scale error and a slow yaw drift."""
    gt = constant_velocity_trajectory(np.array([0.0, 0.0, 1.3, 0.0, 0.004, 0.0]), 1000)
    est = constant_velocity_trajectory(np.array([0.0, 0.0, 1.326, 0.0, 0.0042, 0.0]), 1000)
    return gt, est


def test_top_view_plots_the_chosen_plane(drive) -> None:
    gt, est = drive
    figure = plot_trajectory(gt, {"ours": est}, plane="xz", title="00")
    axes = figure.axes[0]
    truth, ours = axes.lines[0], axes.lines[1]
    np.testing.assert_array_equal(truth.get_xdata(), gt[:, 0, 3])
    np.testing.assert_array_equal(truth.get_ydata(), gt[:, 2, 3])
    np.testing.assert_array_equal(ours.get_ydata(), est[:, 2, 3])
    assert ours.get_label() == "ours"
    assert (axes.get_xlabel(), axes.get_ylabel(), axes.get_title()) == ("x [m]", "z [m]", "00")
    tum = plot_trajectory(gt[:, :3, 3], est[:, :3, 3], plane="xy").axes[0]
    np.testing.assert_array_equal(tum.lines[1].get_ydata(), est[:, 1, 3])
    with pytest.raises(ValueError, match="unknown plane 'top'"):
        plot_trajectory(gt, est, plane="top")


def test_drift_plots_show_the_bins(drive) -> None:
    gt, est = drive
    drift = kitti_drift(gt, est)
    length_axes = plot_drift({"ours": drift}, against="length").axes
    assert len(length_axes) == 2
    np.testing.assert_array_equal(length_axes[0].lines[0].get_xdata(), drift.by_length.centres)
    np.testing.assert_array_equal(length_axes[0].lines[0].get_ydata(), drift.by_length.t_rel)
    np.testing.assert_array_equal(length_axes[1].lines[0].get_ydata(), drift.by_length.r_rel)
    assert length_axes[1].get_ylabel() == "rotation error [deg/100 m]"
    speed = plot_drift(drift, against="speed").axes[0].lines[0]
    keep = np.isfinite(drift.by_speed.t_rel)
    assert 0 < keep.sum() < keep.size  # one speed only: most bins are empty and left out
    np.testing.assert_array_equal(speed.get_xdata(), drift.by_speed.centres[keep] * KMH_PER_MS)
    with pytest.raises(ValueError, match="unknown x axis 'time'"):
        plot_drift(drift, against="time")


def test_save_figure_writes_a_png_atomically_and_keeps_earlier_results(drive, tmp_path) -> None:
    gt, est = drive
    path = tmp_path / "plots" / "00.png"
    figure = plot_trajectory(gt, est)
    assert save_figure(figure, path, dpi=50) == path
    image = imread(path)
    assert image.shape == (300, 300, 4)  # 6 x 6 inches at 50 dpi
    assert [p.name for p in path.parent.iterdir()] == ["00.png"]  # no temporary file left
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        save_figure(figure, path, dpi=50)
    save_figure(figure, path, overwrite=True, dpi=40)
    assert imread(path).shape == (240, 240, 4)
    with pytest.raises(ValueError, match=r"expected a \.png file name"):
        save_figure(figure, tmp_path / "00.jpg")


def test_without_ground_truth_the_start_is_the_estimates() -> None:
    # A user's own video: only the estimate, started at its first pose.
    est = np.tile(np.eye(4), (5, 1, 1))
    est[:, 0, 3], est[:, 2, 3] = 2.0, np.arange(5.0)
    axes = plot_trajectory(None, {"estimate": est}, plane="xz").axes[0]
    labels = [line.get_label() for line in axes.get_lines()]
    assert labels == ["estimate", "start"]
    start = axes.get_lines()[1]
    assert (start.get_xdata()[0], start.get_ydata()[0]) == (2.0, 0.0)


def test_the_plane_is_the_sources_and_is_recorded_beside_the_trajectories(tmp_path) -> None:
    # Camera frames (KITTI, a user's own footage) have y down: the ground is x-z; TUM's
    # motion-capture frame has z up: x-y.
    sources = (KittiSource, TumSource, VideoSource, ImageFolderSource)
    assert [s.plot_plane for s in sources] == ["xz", "xy", "xz", "xz"]
    assert set(PLANES) == {"xy", "xz", "yz"}
    with pytest.raises(DataError, match=r"plot_plane.txt: missing: .* pass the plane"):
        read_plane(tmp_path)
    write_plane(tmp_path, "xy")
    assert read_plane(tmp_path) == "xy"
    (tmp_path / "plot_plane.txt").write_text("up\n")
    with pytest.raises(DataError, match=r"holds 'up'; expected one of xy, xz, yz"):
        read_plane(tmp_path)
    with pytest.raises(ValueError, match="unknown plane 'zz'"):
        write_plane(tmp_path, "zz")


def test_drift_plots_are_written_where_a_bin_has_three_segments(drive, tmp_path) -> None:
    gt, est = drive
    status = save_drift_plots(tmp_path, "00", kitti_drift(gt, est))
    assert status == {
        "length": "written: plots/00_drift_length.png",
        "speed": "written: plots/00_drift_speed.png",
    }
    assert imread(tmp_path / "plots" / "00_drift_length.png").shape[0] > 100
    short = kitti_drift(gt[:40], est[:40])  # 52 m: no 100 m segment
    assert drift_plot_status(short, "length") == (
        "skipped: no segment of 100 m or more (the path is shorter)"
    )


def _run_with_trajectories(folder, label, poses: dict[str, tuple[np.ndarray, np.ndarray]]) -> Run:
    """A run folder as vo.train leaves it: KITTI ``<seq>_gt.txt``, ``<seq>_est.txt``, plane."""
    trajectories = folder / "trajectories"
    trajectories.mkdir(parents=True)
    for seq, (gt, est) in poses.items():
        write_kitti_poses(trajectories / f"{seq}_gt.txt", gt)
        write_kitti_poses(trajectories / f"{seq}_est.txt", est)
    write_plane(trajectories, "xy")
    return Run(folder, [], {}, label=label)


def test_trajectory_figures_draw_every_run_over_the_ground_truth(drive, tmp_path) -> None:
    gt, est = drive
    est = est.copy()
    est[:, 1, 3] = np.linspace(0.0, 5.0, len(est))  # climbs: y tells the planes apart
    a = _run_with_trajectories(tmp_path / "a", "variant=full", {"10": (gt, est), "9": (gt, gt)})
    b = _run_with_trajectories(tmp_path / "b", "variant=tracking", {"10": (gt, gt)})
    figures = trajectory_figures([a, b])
    assert list(figures) == ["9", "10"]  # natural order of the sequences
    lines = figures["10"].axes[0].lines
    assert [line.get_label() for line in lines] == [
        "ground truth",
        "variant=full",
        "variant=tracking",
        "start",
    ]
    # The plane recorded beside the trajectories (xy): the estimate's x and y (as written).
    np.testing.assert_allclose(lines[1].get_ydata(), est[:, 1, 3], rtol=1e-6, atol=1e-9)
    assert [line.get_label() for line in figures["9"].axes[0].lines][1:-1] == ["variant=full"]
    xz = trajectory_figures([a], plane="xz")["10"].axes[0].lines[1]
    np.testing.assert_allclose(xz.get_ydata(), est[:, 2, 3], rtol=1e-6, atol=1e-9)
    with pytest.raises(ConfigError, match="plane='top'"):
        trajectory_figures([a], plane="top")
    (tmp_path / "a" / "trajectories" / "9_est.txt").unlink()
    with pytest.raises(DataError, match=r"9_gt\.txt has no estimate"):
        trajectory_figures([a])


def test_error_plot_is_against_the_sequence_length_when_the_runs_differ_in_it(tmp_path) -> None:
    runs = [Run(tmp_path, [], {}, {"data": {"seq_len": n}}) for n in (5, 7)]
    assert error_plot_name(runs) == "error_vs_seq_len.png"
    assert error_plot_name([runs[0], Run(tmp_path, [], {})]) == "error_by_run.png"
    assert error_plot_name(runs[:1] * 2) == "error_by_run.png"


def test_the_attention_map_keeps_each_frame_of_its_first_window_and_flags_hard_steps() -> None:
    from vo.data.hardframes import HardFrames
    from vo.evaluation.hard_steps import sequence_steps
    from vo.training.module import attention_map

    nan = np.nan
    # Two windows of T = 3 (frames 0-2 and 2-4) and a last one shifted back (frames 3-5):
    # frame 4 keeps the second window's step; frame 5 comes from the third.
    first = (
        np.array([0, 1, 2]),
        np.array([[1.0, 0.0], [0.4, 0.6]]),
        np.array([[True, False], [True, True]]),
    )
    second = (
        np.array([2, 3, 4]),
        np.array([[1.0, 0.0], [0.3, 0.7]]),
        np.array([[True, False], [True, True]]),
    )
    third = (
        np.array([3, 4, 5]),
        np.array([[0.9, 0.1], [0.2, 0.8]]),
        np.array([[True, True], [True, True]]),
    )
    kind = np.array([0, 0, 0, 3, 0, 0])  # an exposure failure at frame 3
    steps = sequence_steps(HardFrames(kind, kind * 0.25), 6, seq_len=3, stride=1)
    frames, weights, hard = attention_map([third, first, second], steps, stride=1)
    assert frames.tolist() == [1, 2, 3, 4, 5]
    np.testing.assert_array_equal(
        weights, [[1.0, nan], [0.4, 0.6], [1.0, nan], [0.3, 0.7], [0.2, 0.8]]
    )
    # The hard image at frame 3 spoils the pairs (2, 3) and (3, 4).
    assert hard.tolist() == [False, False, True, True, False]


def test_the_attention_heat_map_draws_the_weights_and_marks_the_hard_steps() -> None:
    from vo.evaluation.figures import plot_attention

    weights = np.array([[1.0, np.nan], [0.25, 0.75], [0.5, 0.5]])
    figure = plot_attention(weights, np.array([4, 5, 6]), np.array([False, True, False]))
    axes = figure.axes[0]
    (image,) = axes.get_images()
    shown = image.get_array()
    np.testing.assert_array_equal(shown.filled(-1), [[1.0, 0.25, 0.5], [-1, 0.75, 0.5]])
    (marks,) = [line for line in axes.get_lines() if line.get_label() == "hard step"]
    assert marks.get_xdata().tolist() == [1]
    with pytest.raises(ValueError, match="expected one flag per step"):
        plot_attention(weights, np.array([4, 5, 6]), np.array([True]))
